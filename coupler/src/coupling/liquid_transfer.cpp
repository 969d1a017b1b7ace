// The liquid of a drying network carried over to the network rebuilt from moved particles
// (docs/theory.md §8.3), in named phases: where each new pore takes its state from, which new
// pores are wet, the liquid bodies that old and new clusters form, each body's volume
// balanced, and at most one partial pore per cluster.
#include <algorithm>
#include <cmath>
#include <map>
#include <queue>

#include <fmt/format.h>

#include "poredry/coupling.hpp"
#include "poredry/error.hpp"
#include "poredry/graph.hpp"
#include "poredry/numerics.hpp"

namespace poredry {
namespace {

class Transfer {
 public:
  Transfer(const Network& old_net, const ParticleSet& old_ps, const std::vector<double>& old_liquid,
           const Network& new_net, const ParticleSet& new_ps, const PoreLocator* old_locator,
           const PoreLocator* new_locator)
      : old_net_(old_net), old_ps_(old_ps), old_liquid_(old_liquid), new_net_(new_net), new_ps_(new_ps),
        old_locator_(old_locator), new_locator_(new_locator),
        no_(old_net.n_pores()), nn_(new_net.n_pores()), lo_(old_net), ln_(new_net) {
    surface_pe_.assign(nn_, HUGE_VAL);
    for (std::size_t q = 0; q < nn_; ++q)
      if (new_net.pore_surface[q] && new_net.pore_surface_area[q] > 0)
        surface_pe_[q] = new_net.pore_surface_entry_pressure[q];
  }

  LiquidTransfer run() {
    out_.liquid.assign(nn_, 0.0);
    find_sources();
    wet_new_pores();
    form_bodies();
    for (std::int64_t b = 0; b < nbodies_; ++b) balance_body(b);
    leave_one_partial_per_cluster();
    measure_balance();
    return std::move(out_);
  }

 private:
  double pe(std::int64_t e) const { return new_net_.throat_entry_pressure[ln_.throat[e]]; }

  // Each new pore takes the state of the old pore of the same cell (same sorted particle ids
  // and walls), else of the old pore around its centre.
  void find_sources() {
    std::map<std::array<std::int64_t, 4>, std::int64_t> old_index;
    for (std::size_t p = 0; p < no_; ++p) old_index[pore_key(old_net_, p)] = static_cast<std::int64_t>(p);
    std::unique_ptr<PoreLocator> made;
    const PoreLocator* old_locator = old_locator_;
    src_.assign(nn_, -1);
    for (std::size_t q = 0; q < nn_; ++q) {
      auto it = old_index.find(pore_key(new_net_, q));
      if (it != old_index.end()) {
        src_[q] = it->second;
        ++out_.kept;
        continue;
      }
      if (!old_locator) made = std::make_unique<PoreLocator>(old_ps_, old_net_), old_locator = made.get();
      src_[q] = old_locator->locate(new_net_.pore_centre[q]);
      ++out_.located;
    }
    out_.source = src_;
  }

  // A new pore is wet when its source was. A wet old pore that no new pore took its state
  // from gives its liquid to the new pore around its centre (or, outside the new sample, it
  // leaves). A wet pore is full, except a kept pore that was partial: its saturation.
  void wet_new_pores() {
    old_wet_.assign(no_, 0);
    wet_.assign(nn_, 0);
    std::vector<std::uint8_t> used(no_, 0);
    for (std::size_t p = 0; p < no_; ++p) old_wet_[p] = old_liquid_[p] > 0;
    for (std::size_t q = 0; q < nn_; ++q)
      if (src_[q] >= 0 && old_wet_[src_[q]]) wet_[q] = 1, used[src_[q]] = 1;
    std::unique_ptr<PoreLocator> made;
    const PoreLocator* new_locator = new_locator_;
    gone_.assign(no_, 0);
    for (std::size_t p = 0; p < no_; ++p) {
      if (!old_wet_[p] || used[p]) continue;
      if (!new_locator) made = std::make_unique<PoreLocator>(new_ps_, new_net_), new_locator = made.get();
      const std::int64_t q = new_locator->locate(old_net_.pore_centre[p]);
      if (q < 0) {
        gone_[p] = 1;
        expelled_.add(old_liquid_[p]);
        continue;
      }
      wet_[q] = 1;
      orphan_links_.push_back({static_cast<std::int64_t>(p), q});
    }
    partial_.assign(nn_, 0);
    for (std::size_t q = 0; q < nn_; ++q) {
      if (!wet_[q]) continue;
      out_.liquid[q] = new_net_.pore_volume[q];
      const std::int64_t p = src_[q];
      if (p >= 0 && old_liquid_[p] < old_net_.pore_volume[p] && pore_key(new_net_, q) == pore_key(old_net_, p)) {
        out_.liquid[q] = old_liquid_[p] * (new_net_.pore_volume[q] / old_net_.pore_volume[p]);
        partial_[q] = 1;
      }
    }
  }

  // Liquid bodies: the old and new clusters linked through the sources, each with its old
  // and new volume and its new pores.
  void form_bodies() {
    std::int64_t nco = 0, ncn = 0;
    const auto oc = graph::components(lo_, old_wet_, nco);
    const auto nc = graph::components(ln_, wet_, ncn);
    graph::UnionFind links(static_cast<std::size_t>(nco + ncn));
    for (std::size_t q = 0; q < nn_; ++q)
      if (wet_[q] && src_[q] >= 0 && old_wet_[src_[q]]) links.unite(oc[src_[q]], nco + nc[q]);
    for (auto [p, q] : orphan_links_) links.unite(oc[p], nco + nc[q]);
    std::vector<std::int64_t> body_of_root(links.size(), -1);
    auto body = [&](std::int64_t node) {
      const std::size_t r = links.find(node);
      if (body_of_root[r] < 0) body_of_root[r] = nbodies_++;
      return body_of_root[r];
    };
    new_body_.assign(nn_, -1);
    for (std::size_t q = 0; q < nn_; ++q)
      if (wet_[q]) new_body_[q] = body(nco + nc[q]);
    for (std::size_t p = 0; p < no_; ++p)
      if (old_wet_[p] && !gone_[p]) {
        const std::int64_t b = body(oc[p]);
        if (b >= static_cast<std::int64_t>(old_mass_.size())) old_mass_.resize(b + 1);
        old_mass_[b].add(old_liquid_[p]);
      }
    old_mass_.resize(nbodies_);
    std::vector<NeumaierSum> new_mass(nbodies_);
    members_.assign(nbodies_, {});
    for (std::size_t q = 0; q < nn_; ++q)
      if (wet_[q]) {
        new_mass[new_body_[q]].add(out_.liquid[q]);
        members_[new_body_[q]].push_back(static_cast<std::int64_t>(q));
      }
    delta_.resize(nbodies_);
    for (std::int64_t b = 0; b < nbodies_; ++b) delta_[b] = old_mass_[b].value() - new_mass[b].value();
    out_.bodies = nbodies_;
    body_expelled_.assign(nbodies_, {});
    merged_exchange_.assign(nbodies_, {});
    threshold_.assign(nn_, HUGE_VAL);
    mark_.assign(nn_, 0);
  }

  // Drains `need` from `pores` in the order of invasion: a partial pore first (it is its
  // cluster's entry pore until empty), then the wet pore of least entry pressure to gas, so
  // that the one partial pore left is the one the drying drains next. A body with no gas
  // access has no meniscus to recede: its deficit is taken from outside (negative expelled),
  // which keeps the balance exact.
  using Entry = std::pair<double, std::int64_t>;
  using MinHeap = std::priority_queue<Entry, std::vector<Entry>, std::greater<>>;
  void drain(const std::vector<std::int64_t>& pores, double need, NeumaierSum& exchanged) {
    MinHeap heap;
    ++stamp_;
    for (std::int64_t q : pores) mark_[q] = stamp_;  // only these pores give liquid
    for (std::int64_t q : pores) {
      if (!wet_[q]) continue;
      double t = surface_pe_[q];
      for (std::int64_t e = ln_.start[q]; e < ln_.start[q + 1]; ++e)
        if (!wet_[ln_.adj[e]]) t = std::min(t, pe(e));
      if (partial_[q] && std::isfinite(t)) t = -HUGE_VAL;
      threshold_[q] = t;
      if (std::isfinite(t) || t < 0) heap.emplace(t, q);
    }
    while (need > 0 && !heap.empty()) {
      auto [t, q] = heap.top();
      heap.pop();
      if (!wet_[q] || t != threshold_[q]) continue;
      const double take = std::min(out_.liquid[q], need);
      need -= take;
      out_.liquid[q] -= take;
      partial_[q] = 1;
      if (need > 0 || out_.liquid[q] <= 0) empty_while_draining(q, heap);
    }
    if (need > 0) exchanged.add(-need);
  }
  // q gave its last liquid: its wet neighbours among the draining pores gain a meniscus to it
  void empty_while_draining(std::int64_t q, MinHeap& heap) {
    out_.liquid[q] = 0.0;
    wet_[q] = 0;
    partial_[q] = 0;
    for (std::int64_t e = ln_.start[q]; e < ln_.start[q + 1]; ++e) {
      const std::int64_t r = ln_.adj[e];
      if (wet_[r] && mark_[r] == stamp_ && pe(e) < threshold_[r]) {
        threshold_[r] = pe(e);
        heap.emplace(pe(e), r);
      }
    }
  }

  // A body that lost volume drains it; one that gained fills whole gas pores next to it, the
  // narrowest throat first (imbibition), then drains the overshoot in invasion order; where
  // no gas pore is left (saturated and pressed) the excess leaves through the top.
  void balance_body(std::int64_t b) {
    const double delta = delta_[b];
    if (delta < 0) {
      drain(members_[b], -delta, body_expelled_[b]);
      return;
    }
    if (!(delta > 0)) return;
    std::priority_queue<Entry> heap;  // widest entry pressure first: the narrowest throat
    auto push_gas_neighbours = [&](std::int64_t q) {
      for (std::int64_t e = ln_.start[q]; e < ln_.start[q + 1]; ++e)
        if (!wet_[ln_.adj[e]]) heap.emplace(pe(e), ln_.adj[e]);
    };
    for (std::int64_t q : members_[b]) push_gas_neighbours(q);
    double left = delta;
    while (left > 0 && !heap.empty()) {
      auto [p_e, r] = heap.top();
      heap.pop();
      if (wet_[r]) continue;
      out_.liquid[r] = new_net_.pore_volume[r];
      wet_[r] = 1;
      partial_[r] = 0;
      new_body_[r] = b;
      members_[b].push_back(r);
      left -= out_.liquid[r];
      if (left > 0) push_gas_neighbours(r);
    }
    if (left > 0) body_expelled_[b].add(left);
    else if (left < 0) drain(members_[b], -left, body_expelled_[b]);
  }

  // Bodies that the filling joined may hold several partial pores in one cluster: fill them
  // and drain what they lacked in invasion order, which leaves one. Bodies so joined balance
  // as one (group).
  void leave_one_partial_per_cluster() {
    group_.reset(nbodies_);
    std::int64_t nfinal = 0;
    const auto fc = graph::components(ln_, wet_, nfinal);
    std::vector<std::int64_t> first(nfinal, -1);
    for (std::size_t q = 0; q < nn_; ++q) {
      if (!wet_[q] || new_body_[q] < 0) continue;
      if (first[fc[q]] < 0) first[fc[q]] = new_body_[q];
      group_.attach(group_.find(new_body_[q]), group_.find(first[fc[q]]));
    }
    std::vector<std::vector<std::int64_t>> cluster(nfinal);
    std::vector<int> partials(nfinal, 0);
    for (std::size_t q = 0; q < nn_; ++q)
      if (wet_[q]) {
        cluster[fc[q]].push_back(static_cast<std::int64_t>(q));
        partials[fc[q]] += out_.liquid[q] < new_net_.pore_volume[q];
      }
    for (std::int64_t c = 0; c < nfinal; ++c) {
      if (partials[c] < 2) continue;
      NeumaierSum lack;
      for (std::int64_t q : cluster[c])
        if (out_.liquid[q] < new_net_.pore_volume[q]) {
          lack.add(new_net_.pore_volume[q] - out_.liquid[q]);
          out_.liquid[q] = new_net_.pore_volume[q];
          partial_[q] = 0;
        }
      drain(cluster[c], lack.value(), merged_exchange_[first[c]]);
    }
  }

  // The balance of every body (bodies joined into one cluster count as one), from the final
  // volumes; relative to its mass, or to its largest pore where that is more (a nearly empty
  // body's last partial pore carries the round-off of whole pore volumes).
  void measure_balance() {
    std::vector<NeumaierSum> m0(nbodies_), m1(nbodies_), ex(nbodies_);
    std::vector<double> scale(nbodies_, 0.0);
    for (std::int64_t b = 0; b < nbodies_; ++b) {
      const std::size_t g = group_.find(b);
      m0[g].add(old_mass_[b].value());
      ex[g].add(body_expelled_[b].value());
      ex[g].add(merged_exchange_[b].value());
      expelled_.add(body_expelled_[b].value());
      expelled_.add(merged_exchange_[b].value());
    }
    for (std::size_t q = 0; q < nn_; ++q)
      if (new_body_[q] >= 0) {
        const std::size_t g = group_.find(new_body_[q]);
        m1[g].add(out_.liquid[q]);
        scale[g] = std::max(scale[g], new_net_.pore_volume[q]);
      }
    for (std::int64_t g = 0; g < nbodies_; ++g) {
      if (group_.find(g) != static_cast<std::size_t>(g)) continue;
      const double ref = std::max(m0[g].value(), scale[g]);
      if (ref > 0)
        out_.max_body_error =
            std::max(out_.max_body_error, std::abs(m0[g].value() - m1[g].value() - ex[g].value()) / ref);
    }
    out_.expelled_m3 = expelled_.value();
  }

  const Network& old_net_;
  const ParticleSet& old_ps_;
  const std::vector<double>& old_liquid_;
  const Network& new_net_;
  const ParticleSet& new_ps_;
  const PoreLocator *old_locator_, *new_locator_;  // given, or null: made when needed
  const std::size_t no_, nn_;
  const graph::PoreGraph lo_, ln_;
  std::vector<double> surface_pe_;  // new pores: the open face's entry pressure, inf where none
  LiquidTransfer out_;
  std::vector<std::int64_t> src_;                                  // per new pore: its source, -1 none
  std::vector<std::uint8_t> old_wet_, wet_, gone_, partial_;
  std::vector<std::pair<std::int64_t, std::int64_t>> orphan_links_;  // (old pore, new pore)
  NeumaierSum expelled_;
  std::int64_t nbodies_ = 0;
  std::vector<std::int64_t> new_body_;
  std::vector<NeumaierSum> old_mass_;
  std::vector<double> delta_;  // per body: old volume less the new pores' volume, m^3
  std::vector<std::vector<std::int64_t>> members_;
  std::vector<NeumaierSum> body_expelled_, merged_exchange_;
  std::vector<double> threshold_;
  std::vector<std::int64_t> mark_;
  std::int64_t stamp_ = 0;
  graph::UnionFind group_;
};

}  // namespace

DryingState carried_drying_state(const Drying& old, const Drying& rebuilt, const LiquidTransfer& tr) {
  const DryingState before = old.state();
  DryingState st = rebuilt.state();
  st.time_s = before.time_s;
  st.evaporated_kg = before.evaporated_kg;
  st.evaporated_compensation_kg = before.evaporated_compensation_kg;
  st.liquid_volume = tr.liquid;
  double total = 0;
  for (std::size_t p = 0; p < tr.liquid.size(); ++p) {
    st.gas[p] = tr.liquid[p] > 0 ? 0 : 1;
    total += tr.liquid[p];
  }
  st.liquid_total_m3 = total;
  st.jumps_since_solve = 1 << 30;  // the new gas region is solved before the next jump
  st.far_field_share = before.far_field_share;  // (compensated mode) the best estimate so far
  st.far_field_measures = before.far_field_measures;
  st.changed.clear();
  return st;
}

EliminationOrder carried_order(const Drying& old, const LiquidTransfer& tr) {
  EliminationOrder order = old.elimination_order();
  if (order.pore_rank.empty()) return order;
  std::vector<std::int64_t> rank(tr.source.size(), -1);
  for (std::size_t q = 0; q < rank.size(); ++q)
    if (tr.source[q] >= 0) rank[q] = order.pore_rank[tr.source[q]];
  order.pore_rank = std::move(rank);
  return order;
}

LiquidTransfer transfer_liquid(const Network& old_net, const ParticleSet& old_ps, const std::vector<double>& old_liquid,
                               const Network& new_net, const ParticleSet& new_ps, const PoreLocator* old_locator,
                               const PoreLocator* new_locator) {
  if (old_liquid.size() != old_net.n_pores())
    throw Error(fmt::format("liquid transfer: {} liquid volumes for {} pores", old_liquid.size(), old_net.n_pores()));
  return Transfer(old_net, old_ps, old_liquid, new_net, new_ps, old_locator, new_locator).run();
}

}  // namespace poredry
