#include "interface.hpp"

namespace poredry::drying {

void Interface::configure(bool incremental, bool per_pore) {
  incremental_ = incremental;
  if (per_pore) pore_rate_.assign(np_, 0.0);
  if (incremental) touched_mark_.assign(np_, 0);
}

void Interface::rebuild(const Clusters& clusters) {
  list_.clear();
  edges_.clear();
  for (std::int64_t q : touched_) touched_mark_[q] = 0;
  touched_.clear();
  rates_due_ = true;
  in_interface_.assign(np_, 0);
  for (std::int64_t p = 0; p < np_; ++p) {
    if (clusters.label(p) < 0) continue;
    bool touches = graph_.bulk[p] > 0;
    for (std::int64_t e = graph_.start[p]; e < graph_.start[p + 1]; ++e) touches = touches || gas_[graph_.adj[e]];
    if (touches) add(p);
  }
}

void Interface::add(std::int64_t p) {
  if (in_interface_[p]) return;
  in_interface_[p] = 1;
  list_.push_back(p);
  if (incremental_) {
    pore_rate_[p] = 0.0;  // no flux counted for it yet
    touch(p);
  }
  for (std::int64_t e = graph_.start[p]; e < graph_.start[p + 1]; ++e)
    if (gas_[graph_.adj[e]]) edges_.push_back({p, graph_.adj[e], graph_.from_wet(e)});
}

void Interface::link_to(std::int64_t k, const Clusters& clusters) {
  for (std::int64_t e = graph_.start[k]; e < graph_.start[k + 1]; ++e) {
    const std::int64_t q = graph_.adj[e];
    if (q >= np_ || !in_interface_[q] || clusters.label(q) < 0) continue;
    for (std::int64_t f = graph_.start[q]; f < graph_.start[q + 1]; ++f)
      if (graph_.adj[f] == k) edges_.push_back({q, k, graph_.from_wet(f)});
    touch(q);
  }
}

void Interface::remove(std::int64_t p, std::int64_t c) {
  if (incremental_ && in_interface_[p]) {
    rate_[c] -= pore_rate_[p];
    positive_[c] -= pore_rate_[p] > 0;
    pore_rate_[p] = 0.0;
  }
  in_interface_[p] = 0;
}

void Interface::split(std::int64_t c, std::int64_t nc, const std::vector<std::int64_t>& members, std::size_t ids) {
  if (!incremental_) return;
  double moved = 0;
  std::int64_t count = 0;
  for (auto q : members)
    if (in_interface_[q]) moved += pore_rate_[q], count += pore_rate_[q] > 0;
  if (rate_.size() < ids) rate_.resize(ids, 0.0);
  if (positive_.size() < ids) positive_.resize(ids, 0);
  rate_[nc] = moved;
  positive_[nc] = count;
  rate_[c] -= moved;
  positive_[c] -= count;
}

double Interface::flux(std::int64_t p) const {
  double f = graph_.bulk_from_wet(p) * (u_bulk_ - u_[p]);
  for (std::int64_t e = graph_.start[p]; e < graph_.start[p + 1]; ++e)
    if (gas_[graph_.adj[e]]) f += graph_.from_wet(e) * (u_[graph_.adj[e]] - u_[p]);
  return f;
}

double Interface::total_rate(const Clusters& clusters) const {
  double sum = 0;
  for (std::int64_t p : list_)
    if (clusters.label(p) >= 0 && in_interface_[p]) sum += flux(p);
  return sum;
}

// The live-cluster and interface lists are compacted as pores empty and clusters die.
void Interface::cluster_rates(Clusters& clusters, DrainMarks& marks) {
  if (!marks.lazy || rates_due_) clusters.compact_alive();  // lazy: the live clusters only after a sweep
  if (rate_.size() < clusters.ids()) rate_.resize(clusters.ids(), 0.0);
  if (!incremental_ || rates_due_) {
    sweep(clusters, marks);
    return;
  }
  swept_ = false;
  for (std::int64_t q : touched_) {
    touched_mark_[q] = 0;
    if (clusters.label(q) < 0 || !in_interface_[q]) continue;  // emptied since: its flux left with it
    const double f = flux(q);
    const std::int64_t c = clusters.label(q);
    rate_[c] += f - pore_rate_[q];
    positive_[c] += (f > 0) - (pore_rate_[q] > 0);
    pore_rate_[q] = f;
    marks.mark(c, clusters.ids());
  }
  touched_.clear();
  // a count changes only where a rate does: with lazy draining those clusters are marked
  for (std::int64_t c : marks.lazy ? marks.marked : clusters.alive())
    if (positive_[c] == 0) rate_[c] = 0.0;
}

// The rates from every interface pore (and, in incremental mode, the count of positive
// fluxes per cluster).
void Interface::sweep(const Clusters& clusters, DrainMarks& marks) {
  for (std::int64_t c : clusters.alive()) rate_[c] = 0.0;
  const bool per_pore = !pore_rate_.empty();
  std::size_t keep = 0;
  for (std::int64_t p : list_) {
    if (clusters.label(p) < 0) {
      in_interface_[p] = 0;
      continue;
    }
    list_[keep++] = p;
    // u[p] is u* (with Kelvin, that of p's meniscus)
    const double f = graph_.bulk_from_wet(p) * (u_bulk_ - u_[p]);
    rate_[clusters.label(p)] += f;
    if (per_pore) pore_rate_[p] = f;
  }
  list_.resize(keep);
  keep = 0;
  for (const Edge& e : edges_) {
    if (clusters.label(e.wet) < 0) continue;
    edges_[keep++] = e;
    const double f = e.g * (u_[e.gas] - u_[e.wet]);
    rate_[clusters.label(e.wet)] += f;
    if (per_pore) pore_rate_[e.wet] += f;
  }
  edges_.resize(keep);
  if (!incremental_) return;
  if (positive_.size() < clusters.ids()) positive_.resize(clusters.ids(), 0);
  for (std::int64_t c : clusters.alive()) positive_[c] = 0;
  for (std::int64_t p : list_) positive_[clusters.label(p)] += pore_rate_[p] > 0;
  for (std::int64_t q : touched_) touched_mark_[q] = 0;
  touched_.clear();
  rates_due_ = false;
  swept_ = true;
  marks.all = true;
}

}  // namespace poredry::drying
