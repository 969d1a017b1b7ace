#include "clusters.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/graph.hpp"

namespace poredry::drying {

LiquidLinks::LiquidLinks(const Network& net, double rho_g, double mu) {
  const graph::PoreGraph g(net);
  start = g.start;
  adj = g.adj;
  throat = g.throat;
  const std::int64_t np = g.n_pores();
  threshold.resize(adj.size());
  surface_threshold.assign(np, std::numeric_limits<double>::infinity());
  if (mu > 0) conductance.assign(adj.size(), 0.0);
  // gravity: a meniscus at height z holds while -p_l(z) < P_e with p_l(z) = p_l,top - rho g
  // (z - z_top) in a hydrostatic cluster, so the throat that fails first is the one of least
  // P_e + rho g (z_top - z): the thresholds carry the head below the top face (throat height:
  // the mean of its pores' centres); the surface menisci sit at z_top, head 0
  z_top = net.box_hi[2];
  for (std::int64_t p = 0; p < np; ++p) {
    for (std::int64_t e = start[p]; e < start[p + 1]; ++e) {
      const std::int64_t q = adj[e];
      const std::size_t t = throat[e];
      const double z = 0.5 * (net.pore_centre[p][2] + net.pore_centre[q][2]);
      threshold[e] = net.throat_entry_pressure[t] + rho_g * (z_top - z);
      if (mu > 0) {
        const double c = M_PI * std::pow(net.throat_radius[t], 4) / (8 * mu * net.throat_length[t]);
        if (!(c > 0 && std::isfinite(c)))
          throw Error(fmt::format("throat {} (pores {} and {}) is open but has radius {} m and length {} m: no "
                                  "hydraulic conductance for [physics] viscosity",
                                  t, p, q, net.throat_radius[t], net.throat_length[t]));
        conductance[e] = c;
      }
    }
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) surface_threshold[p] = net.pore_surface_entry_pressure[p];
  }
}

void Clusters::rebuild(const std::vector<std::uint8_t>& gas, const std::function<bool(std::int64_t)>& partial) {
  const std::int64_t np = static_cast<std::int64_t>(links_.start.size()) - 1;
  clusters_.clear();
  alive_.clear();
  label_.assign(np, -1);
  mark_.assign(np, -1);
  threshold_.assign(np, kInfinity);
  for (std::int64_t s = 0; s < np; ++s) {  // clusters: connected wet pores
    if (label_[s] >= 0 || gas[s]) continue;  // wet: not yet emptied (a pore of no volume too)
    const std::int64_t c = static_cast<std::int64_t>(clusters_.size());
    clusters_.emplace_back();
    clusters_[c].alive = true;
    std::vector<std::int64_t> stack{s};
    label_[s] = c;
    while (!stack.empty()) {
      const std::int64_t x = stack.back();
      stack.pop_back();
      ++clusters_[c].size;
      if (partial(x)) clusters_[c].partial = x;
      for (std::int64_t e = links_.start[x]; e < links_.start[x + 1]; ++e)
        if (label_[links_.adj[e]] < 0 && !gas[links_.adj[e]]) {
          label_[links_.adj[e]] = c;
          stack.push_back(links_.adj[e]);
        }
    }
  }
  for (std::int64_t p = 0; p < np; ++p) {
    if (label_[p] < 0) continue;
    if (std::isfinite(links_.surface_threshold[p])) lower_threshold(p, links_.surface_threshold[p]);
    for (std::int64_t e = links_.start[p]; e < links_.start[p + 1]; ++e)
      if (gas[links_.adj[e]]) lower_threshold(p, links_.threshold[e]);
  }
  for (std::size_t c = 0; c < clusters_.size(); ++c) alive_.push_back(static_cast<std::int64_t>(c));
  live_ = static_cast<std::int64_t>(clusters_.size());
}

void Clusters::lower_threshold(std::int64_t p, double pe) {
  if (pe < threshold_[p]) {
    threshold_[p] = pe;
    clusters_[label_[p]].heap.emplace(pe, p);
    events_.cluster_changed(label_[p]);  // a cluster that drains nothing yet may get an entry pore
  }
}

// (with viscosity no pore is kept as partial: the drainage decides afresh at every step
// which menisci recede, starting from the one of least threshold)
std::int64_t Clusters::entry_pore(std::int64_t c) const {
  const Cluster& cl = clusters_[c];
  if (cl.partial >= 0) return cl.partial;
  while (!cl.heap.empty()) {
    auto [t, p] = cl.heap.top();
    if (label_[p] == c && t == threshold_[p]) return p;
    cl.heap.pop();  // stale: emptied, moved to another cluster, or superseded
  }
  return -1;
}

// The least threshold among c's other interface pores and the wet neighbours of the taken ones.
std::int64_t Clusters::next_entry_after(std::int64_t c, const std::vector<std::int64_t>& taken) const {
  auto is_taken = [&](std::int64_t p) { return std::find(taken.begin(), taken.end(), p) != taken.end(); };
  std::pair<double, std::int64_t> best{std::numeric_limits<double>::infinity(), -1};
  std::vector<std::pair<double, std::int64_t>> popped;
  const Cluster& cl = clusters_[c];
  while (!cl.heap.empty()) {
    auto top = cl.heap.top();
    if (label_[top.second] != c || top.first != threshold_[top.second]) {
      cl.heap.pop();  // stale, as in entry_pore
      continue;
    }
    if (!is_taken(top.second)) {
      best = top;
      break;
    }
    popped.push_back(top);
    cl.heap.pop();
  }
  for (auto& e : popped) cl.heap.push(e);
  for (std::int64_t p : taken) {
    if (label_[p] != c) continue;
    for (std::int64_t e = links_.start[p]; e < links_.start[p + 1]; ++e) {
      const std::int64_t q = links_.adj[e];
      if (label_[q] != c || is_taken(q)) continue;
      const std::pair<double, std::int64_t> cand{std::min(threshold_[q], links_.threshold[e]), q};
      if (cand < best) best = cand;
    }
  }
  return best.second;
}

void Clusters::capillary_pressures(std::vector<double>& pc) const {
  if (pc.size() < clusters_.size()) pc.resize(clusters_.size(), 0.0);
  for (std::int64_t c : alive_) {
    const std::int64_t e = entry_pore(c);
    pc[c] = e >= 0 && std::isfinite(threshold_[e]) ? threshold_[e] : 0.0;
  }
}

void Clusters::compact_alive() {
  std::size_t keep = 0;
  for (std::int64_t c : alive_)
    if (clusters_[c].alive && clusters_[c].size > 0) alive_[keep++] = c;
  alive_.resize(keep);
}

// Lockstep searches through cluster c from k seeds, one pore per running search per sweep;
// searches that meet merge (the smaller into the larger). It stops as soon as at most one
// search is left running: the finished ones are complete parts.
struct Clusters::PartSearch {
  graph::UnionFind sets;
  std::vector<std::size_t> head;
  std::vector<std::vector<std::int64_t>> frontier, members;
  bool running(std::size_t s) { return sets.find(s) == s && head[s] < frontier[s].size(); }
  void merge(std::size_t a, std::size_t b) {
    if (members[a].size() < members[b].size()) std::swap(a, b);
    sets.attach(b, a);
    members[a].insert(members[a].end(), members[b].begin(), members[b].end());
    frontier[a].insert(frontier[a].end(), frontier[b].begin() + static_cast<std::ptrdiff_t>(head[b]), frontier[b].end());
    members[b].clear();
    frontier[b].clear();
    head[b] = 0;
  }
};

void Clusters::search_parts(std::int64_t c, const std::vector<std::int64_t>& seeds, PartSearch& ps) {
  const std::size_t k = seeds.size();
  ps.sets.reset(k);
  ps.head.assign(k, 0);
  ps.frontier.assign(k, {});
  ps.members.assign(k, {});
  visited_.clear();
  for (std::size_t s = 0; s < k; ++s) {
    ps.frontier[s].push_back(seeds[s]);
    ps.members[s].push_back(seeds[s]);
    mark_[seeds[s]] = static_cast<std::int64_t>(s);
    visited_.push_back(seeds[s]);
  }
  for (;;) {
    std::size_t running = 0;
    for (std::size_t s = 0; s < k; ++s) running += ps.running(s);
    if (running <= 1) break;
    for (std::size_t s = 0; s < k; ++s) {
      if (!ps.running(s)) continue;
      const std::int64_t x = ps.frontier[s][ps.head[s]++];
      for (std::int64_t e = links_.start[x]; e < links_.start[x + 1]; ++e) {
        const std::int64_t y = links_.adj[e];
        if (label_[y] != c) continue;
        const std::size_t me = ps.sets.find(s);  // s may have been merged during this sweep
        if (mark_[y] < 0) {
          mark_[y] = static_cast<std::int64_t>(me);
          visited_.push_back(y);
          ps.frontier[me].push_back(y);
          ps.members[me].push_back(y);
        } else {
          const std::size_t other = ps.sets.find(static_cast<std::size_t>(mark_[y]));
          if (me != other) ps.merge(me, other);  // the searches met: one part
        }
      }
    }
  }
}

// The pores `members` of cluster c become a new cluster (with c's partial pore if it is
// among them, and their thresholds in its heap).
void Clusters::split_off(std::int64_t c, const std::vector<std::int64_t>& members) {
  const std::int64_t nc = static_cast<std::int64_t>(clusters_.size());
  clusters_.emplace_back();
  alive_.push_back(nc);
  Cluster& cl = clusters_.back();
  cl.alive = true;
  cl.size = static_cast<std::int64_t>(members.size());
  for (auto q : members) {
    label_[q] = nc;
    if (clusters_[c].partial == q) {
      cl.partial = q;
      clusters_[c].partial = -1;
    }
    if (std::isfinite(threshold_[q])) cl.heap.emplace(threshold_[q], q);
  }
  clusters_[c].size -= cl.size;
  ++live_;
  events_.cluster_changed(c);
  events_.cluster_changed(nc);
  events_.cluster_split(c, nc, members);
}

// A lockstep search from p's wet neighbours, which stops as soon as one search is left
// running: the big part keeps the label; only the smaller parts are visited.
void Clusters::relabel(std::int64_t c, std::int64_t p) {
  std::vector<std::int64_t> seeds;
  for (std::int64_t e = links_.start[p]; e < links_.start[p + 1]; ++e) {
    const std::int64_t q = links_.adj[e];
    if (label_[q] == c && std::find(seeds.begin(), seeds.end(), q) == seeds.end()) seeds.push_back(q);
  }
  clusters_[c].size -= 1;
  if (clusters_[c].partial == p) clusters_[c].partial = -1;
  events_.cluster_changed(c);
  if (seeds.empty()) {
    if (clusters_[c].size == 0) clusters_[c] = Cluster{}, --live_;
    return;
  }
  if (seeds.size() == 1) return;
  const std::size_t k = seeds.size();
  PartSearch ps;
  search_parts(c, seeds, ps);
  // the search still running (or, if none, the largest part) keeps label c
  std::size_t keep = k;
  for (std::size_t s = 0; s < k; ++s)
    if (ps.running(s)) keep = s;
  if (keep == k) {
    std::size_t best = 0;
    for (std::size_t s = 0; s < k; ++s)
      if (ps.sets.find(s) == s && ps.members[s].size() > best) best = ps.members[s].size(), keep = s;
  }
  for (std::size_t s = 0; s < k; ++s)
    if (ps.sets.find(s) == s && s != keep) split_off(c, ps.members[s]);
  for (auto q : visited_) mark_[q] = -1;
}

}  // namespace poredry::drying
