// The liquid of a drying network carried over to the network rebuilt from moved particles.
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <queue>

#include <fmt/format.h>

#include "poredry/coupling.hpp"
#include "poredry/error.hpp"
#include "poredry/numerics.hpp"

namespace poredry {
namespace {


// Pore-to-pore links that carry liquid and gas (the drying's rule: open area, finite entry pressure).
struct Links {
  std::vector<std::int64_t> start, adj;
  std::vector<double> pe;
  std::vector<double> surface_pe;  // inf unless the pore opens on the top
  explicit Links(const Network& net) {
    const std::size_t np = net.n_pores();
    std::vector<std::int64_t> deg(np, 0);
    auto open = [&](std::size_t t) { return net.throat_area[t] > 0 && std::isfinite(net.throat_entry_pressure[t]); };
    for (std::size_t t = 0; t < net.n_throats(); ++t)
      if (open(t)) ++deg[net.throat_conns[t][0]], ++deg[net.throat_conns[t][1]];
    start.assign(np + 1, 0);
    for (std::size_t p = 0; p < np; ++p) start[p + 1] = start[p] + deg[p];
    adj.resize(start[np]);
    pe.resize(start[np]);
    std::vector<std::int64_t> at(start.begin(), start.end() - 1);
    for (std::size_t t = 0; t < net.n_throats(); ++t)
      if (open(t)) {
        auto [a, b] = net.throat_conns[t];
        adj[at[a]] = b, pe[at[a]++] = net.throat_entry_pressure[t];
        adj[at[b]] = a, pe[at[b]++] = net.throat_entry_pressure[t];
      }
    surface_pe.assign(np, HUGE_VAL);
    for (std::size_t p = 0; p < np; ++p)
      if (net.pore_surface[p] && net.pore_surface_area[p] > 0) surface_pe[p] = net.pore_surface_entry_pressure[p];
  }
};

// Connected components of the wet pores; -1 for dry ones.
std::vector<std::int64_t> components(const Links& l, const std::vector<std::uint8_t>& wet, std::int64_t& count) {
  const std::size_t n = wet.size();
  std::vector<std::int64_t> label(n, -1);
  count = 0;
  std::vector<std::int64_t> stack;
  for (std::size_t s = 0; s < n; ++s) {
    if (!wet[s] || label[s] >= 0) continue;
    label[s] = count;
    stack.assign(1, static_cast<std::int64_t>(s));
    while (!stack.empty()) {
      std::int64_t x = stack.back();
      stack.pop_back();
      for (std::int64_t e = l.start[x]; e < l.start[x + 1]; ++e)
        if (wet[l.adj[e]] && label[l.adj[e]] < 0) {
          label[l.adj[e]] = count;
          stack.push_back(l.adj[e]);
        }
    }
    ++count;
  }
  return label;
}

}  // namespace

LiquidTransfer transfer_liquid(const Network& old_net, const ParticleSet& old_ps, const std::vector<double>& old_liquid,
                               const Network& new_net, const ParticleSet& new_ps) {
  const std::size_t no = old_net.n_pores(), nn = new_net.n_pores();
  if (old_liquid.size() != no)
    throw Error(fmt::format("liquid transfer: {} liquid volumes for {} pores", old_liquid.size(), no));
  LiquidTransfer out;
  out.liquid.assign(nn, 0.0);

  // sources: the same cell, else the old cell around the new centre
  std::map<std::array<std::int64_t, 4>, std::int64_t> old_index;
  for (std::size_t p = 0; p < no; ++p) old_index[pore_key(old_net, p)] = static_cast<std::int64_t>(p);
  std::unique_ptr<PoreLocator> old_locator;
  std::vector<std::int64_t> src(nn, -1);
  for (std::size_t q = 0; q < nn; ++q) {
    auto it = old_index.find(pore_key(new_net, q));
    if (it != old_index.end()) {
      src[q] = it->second;
      ++out.kept;
      continue;
    }
    if (!old_locator) old_locator = std::make_unique<PoreLocator>(old_ps, old_net);
    src[q] = old_locator->locate(new_net.pore_centre[q]);
    ++out.located;
  }
  std::vector<std::uint8_t> old_wet(no), wet(nn, 0), used(no, 0);
  for (std::size_t p = 0; p < no; ++p) old_wet[p] = old_liquid[p] > 0;
  for (std::size_t q = 0; q < nn; ++q)
    if (src[q] >= 0 && old_wet[src[q]]) wet[q] = 1, used[src[q]] = 1;
  // a wet old pore that no new pore took its state from: its liquid goes to the new pore
  // around its centre (or, outside the new sample, leaves it)
  std::vector<std::pair<std::int64_t, std::int64_t>> orphan_links;  // (old pore, new pore)
  std::unique_ptr<PoreLocator> new_locator;
  std::vector<std::uint8_t> gone(no, 0);
  NeumaierSum expelled;
  for (std::size_t p = 0; p < no; ++p) {
    if (!old_wet[p] || used[p]) continue;
    if (!new_locator) new_locator = std::make_unique<PoreLocator>(new_ps, new_net);
    std::int64_t q = new_locator->locate(old_net.pore_centre[p]);
    if (q < 0) {
      gone[p] = 1;
      expelled.add(old_liquid[p]);
      continue;
    }
    wet[q] = 1;
    orphan_links.push_back({static_cast<std::int64_t>(p), q});
  }
  // a wet pore is full, except a kept pore that was partial: its saturation (a partial pore
  // is its cluster's entry pore until it is empty)
  std::vector<std::uint8_t> partial(nn, 0);
  for (std::size_t q = 0; q < nn; ++q) {
    if (!wet[q]) continue;
    out.liquid[q] = new_net.pore_volume[q];
    const std::int64_t p = src[q];
    if (p >= 0 && old_liquid[p] < old_net.pore_volume[p] && pore_key(new_net, q) == pore_key(old_net, p)) {
      out.liquid[q] = old_liquid[p] * (new_net.pore_volume[q] / old_net.pore_volume[p]);
      partial[q] = 1;
    }
  }

  // liquid bodies: old and new clusters linked through the sources
  const Links lo(old_net), ln(new_net);
  std::int64_t nco = 0, ncn = 0;
  const auto oc = components(lo, old_wet, nco);
  const auto nc = components(ln, wet, ncn);
  std::vector<std::int64_t> parent(static_cast<std::size_t>(nco + ncn));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::int64_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  auto unite = [&](std::int64_t a, std::int64_t b) { parent[find(a)] = find(b); };
  for (std::size_t q = 0; q < nn; ++q)
    if (wet[q] && src[q] >= 0 && old_wet[src[q]]) unite(oc[src[q]], nco + nc[q]);
  for (auto [p, q] : orphan_links) unite(oc[p], nco + nc[q]);
  std::vector<std::int64_t> body_of_root(parent.size(), -1);
  std::int64_t nbodies = 0;
  auto body = [&](std::int64_t node) {
    std::int64_t r = find(node);
    if (body_of_root[r] < 0) body_of_root[r] = nbodies++;
    return body_of_root[r];
  };
  std::vector<std::int64_t> new_body(nn, -1);
  for (std::size_t q = 0; q < nn; ++q)
    if (wet[q]) new_body[q] = body(nco + nc[q]);
  std::vector<NeumaierSum> old_mass(nbodies), new_mass(nbodies);
  for (std::size_t p = 0; p < no; ++p)
    if (old_wet[p] && !gone[p]) {
      std::int64_t b = body(oc[p]);
      if (b >= static_cast<std::int64_t>(old_mass.size())) old_mass.resize(b + 1), new_mass.resize(b + 1);
      old_mass[b].add(old_liquid[p]);
    }
  old_mass.resize(nbodies);
  new_mass.resize(nbodies);
  std::vector<std::vector<std::int64_t>> members(nbodies);
  for (std::size_t q = 0; q < nn; ++q)
    if (wet[q]) {
      new_mass[new_body[q]].add(out.liquid[q]);
      members[new_body[q]].push_back(static_cast<std::int64_t>(q));
    }
  out.bodies = nbodies;

  std::vector<double> threshold(nn, HUGE_VAL);
  std::vector<std::int64_t> mark(nn, 0);
  std::int64_t stamp = 0;
  std::vector<NeumaierSum> body_expelled(nbodies);
  // what a consolidated cluster could not drain (no gas access), by one of its bodies
  std::vector<NeumaierSum> merged_exchange(nbodies);
  // Drain `need` from the pores of one body in the order of invasion: a partial pore first
  // (it is its cluster's entry pore until empty), then the wet pore of least entry pressure to
  // gas, so that the one partial pore left is the one the drying drains next. A body with no
  // gas access has no meniscus to recede: its deficit is taken from outside (negative
  // expelled), which keeps the balance exact.
  auto drain = [&](const std::vector<std::int64_t>& pores, double need, NeumaierSum& exchanged) {
    using Entry = std::pair<double, std::int64_t>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap;
    ++stamp;
    for (std::int64_t q : pores) mark[q] = stamp;  // only these pores give liquid
    for (std::int64_t q : pores) {
      if (!wet[q]) continue;
      double t = ln.surface_pe[q];
      for (std::int64_t e = ln.start[q]; e < ln.start[q + 1]; ++e)
        if (!wet[ln.adj[e]]) t = std::min(t, ln.pe[e]);
      if (partial[q] && std::isfinite(t)) t = -HUGE_VAL;
      threshold[q] = t;
      if (std::isfinite(t) || t < 0) heap.emplace(t, q);
    }
    while (need > 0 && !heap.empty()) {
      auto [t, q] = heap.top();
      heap.pop();
      if (!wet[q] || t != threshold[q]) continue;
      const double take = std::min(out.liquid[q], need);
      need -= take;
      out.liquid[q] -= take;
      partial[q] = 1;
      if (need > 0 || out.liquid[q] <= 0) {
        out.liquid[q] = 0.0;
        wet[q] = 0;
        partial[q] = 0;
        for (std::int64_t e = ln.start[q]; e < ln.start[q + 1]; ++e) {
          std::int64_t r = ln.adj[e];
          if (wet[r] && mark[r] == stamp && ln.pe[e] < threshold[r]) {
            threshold[r] = ln.pe[e];
            heap.emplace(ln.pe[e], r);
          }
        }
      }
    }
    if (need > 0) exchanged.add(-need);
  };
  for (std::int64_t b = 0; b < nbodies; ++b) {
    double delta = old_mass[b].value() - new_mass[b].value();
    if (delta < 0) {
      drain(members[b], -delta, body_expelled[b]);
    } else if (delta > 0) {
      // fill whole gas pores next to the body, the narrowest throat first (imbibition), then
      // drain the overshoot in invasion order (the partial pore must touch gas)
      using Entry = std::pair<double, std::int64_t>;
      std::priority_queue<Entry> heap;
      auto push_gas_neighbours = [&](std::int64_t q) {
        for (std::int64_t e = ln.start[q]; e < ln.start[q + 1]; ++e)
          if (!wet[ln.adj[e]]) heap.emplace(ln.pe[e], ln.adj[e]);
      };
      for (std::int64_t q : members[b]) push_gas_neighbours(q);
      double left = delta;
      while (left > 0 && !heap.empty()) {
        auto [pe, r] = heap.top();
        heap.pop();
        if (wet[r]) continue;
        out.liquid[r] = new_net.pore_volume[r];
        wet[r] = 1;
        partial[r] = 0;
        new_body[r] = b;
        members[b].push_back(r);
        left -= out.liquid[r];
        if (left > 0) push_gas_neighbours(r);
      }
      if (left > 0) body_expelled[b].add(left);  // saturated and pressed: out through the top
      else if (left < 0) drain(members[b], -left, body_expelled[b]);
    }
  }
  // Bodies that the filling joined may hold several partial pores in one cluster: fill them
  // and drain what they lacked in invasion order, which leaves one. Bodies so joined balance
  // as one (group).
  std::vector<std::int64_t> group(nbodies);
  std::iota(group.begin(), group.end(), 0);
  auto gfind = [&](std::int64_t a) {
    while (group[a] != a) a = group[a] = group[group[a]];
    return a;
  };
  {
    std::int64_t nfinal = 0;
    const auto fc = components(ln, wet, nfinal);
    std::vector<std::int64_t> first(nfinal, -1);
    for (std::size_t q = 0; q < nn; ++q) {
      if (!wet[q] || new_body[q] < 0) continue;
      if (first[fc[q]] < 0) first[fc[q]] = new_body[q];
      group[gfind(new_body[q])] = gfind(first[fc[q]]);
    }
    std::vector<std::vector<std::int64_t>> cluster(nfinal);
    std::vector<int> partials(nfinal, 0);
    for (std::size_t q = 0; q < nn; ++q)
      if (wet[q]) {
        cluster[fc[q]].push_back(static_cast<std::int64_t>(q));
        partials[fc[q]] += out.liquid[q] < new_net.pore_volume[q];
      }
    for (std::int64_t c = 0; c < nfinal; ++c) {
      if (partials[c] < 2) continue;
      NeumaierSum lack;
      for (std::int64_t q : cluster[c])
        if (out.liquid[q] < new_net.pore_volume[q]) {
          lack.add(new_net.pore_volume[q] - out.liquid[q]);
          out.liquid[q] = new_net.pore_volume[q];
          partial[q] = 0;
        }
      drain(cluster[c], lack.value(), merged_exchange[first[c]]);
    }
  }
  // the balance of every body (bodies that the filling joined into one cluster count as one),
  // from the final volumes; relative to its mass, or to its largest pore where that is more
  // (a nearly empty body's last partial pore carries the round-off of whole pore volumes)
  std::vector<NeumaierSum> m0(nbodies), m1(nbodies), ex(nbodies);
  std::vector<double> scale(nbodies, 0.0);
  for (std::int64_t b = 0; b < nbodies; ++b) {
    m0[gfind(b)].add(old_mass[b].value());
    ex[gfind(b)].add(body_expelled[b].value());
    ex[gfind(b)].add(merged_exchange[b].value());
    expelled.add(body_expelled[b].value());
    expelled.add(merged_exchange[b].value());
  }
  for (std::size_t q = 0; q < nn; ++q)
    if (new_body[q] >= 0) {
      const std::int64_t g = gfind(new_body[q]);
      m1[g].add(out.liquid[q]);
      scale[g] = std::max(scale[g], new_net.pore_volume[q]);
    }
  for (std::int64_t g = 0; g < nbodies; ++g) {
    if (gfind(g) != g) continue;
    const double ref = std::max(m0[g].value(), scale[g]);
    if (ref > 0)
      out.max_body_error =
          std::max(out.max_body_error, std::abs(m0[g].value() - m1[g].value() - ex[g].value()) / ref);
  }
  out.expelled_m3 = expelled.value();
  return out;
}

}  // namespace poredry
