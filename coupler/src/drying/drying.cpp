#include "poredry/drying.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <tuple>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <fmt/format.h>

#include "poredry/error.hpp"
#include "boundary_layer.hpp"
#include "heat.hpp"
#include "vapour_solver.hpp"

namespace poredry {

double default_cell_size_m(const Network& net) {
  double sum = 0;
  for (double l : net.throat_length) sum += l;
  return net.n_throats() ? 2.0 * sum / net.n_throats() : std::cbrt(net.void_volume / std::max<std::size_t>(net.n_pores(), 1));
}

// ---------------------------------------------------------------------------------------
namespace {
using OpenThroats = std::vector<std::vector<std::pair<std::int64_t, std::size_t>>>;
}

struct Drying::Impl {
  void connect_liquid(const Network& net, const OpenThroats& nb);
  std::int64_t build_vapour_graph(const Network& net, const OpenThroats& nb, DryingOptions& opt);
  void cluster_rates();
  void empty_pore(std::int64_t p, bool track_changes);
  void throat_menisci(const Network& net, const OpenThroats& nb, const DryingOptions& opt);
  struct Drain {
    std::int64_t pore;
    double rate;  // kg/s
  };
  void viscous_drainage(std::int64_t c, std::int64_t first, double rho, std::vector<Drain>& out);
  double first_layer_ = 0;  // grid: the bottom layer's thickness, m
  struct Cluster {
    bool alive = false;
    std::int64_t size = 0;
    std::int64_t partial = -1;  // its partially drained pore, the entry pore until empty
    // (threshold, pore): lowest threshold first, ties on the lower pore index
    // mutable: dropping stale entries while looking up the entry pore changes nothing visible
    mutable std::priority_queue<std::pair<double, std::int64_t>, std::vector<std::pair<double, std::int64_t>>,
                                std::greater<>>
        heap;
  };

  std::int64_t np = 0;
  drying::VapourGraph graph;
  // pore-pore liquid/gas connectivity through open throats: neighbour, entry pressure
  std::vector<std::int64_t> tstart, tadj;
  std::vector<double> tpe;
  std::vector<double> surface_pe;  // inf when not a surface pore
  // viscosity: per liquid link (parallel to tadj) its throat's Poiseuille conductance
  // pi r^4 / (8 mu L), m^3/(s Pa); per pore the rate its menisci evaporate this step, kg/s,
  // and its liquid's piezometric level p (Pa) in the last solve of its cluster (NaN: none)
  double mu = 0;
  std::vector<double> thyd, pore_rate, viscous_level;
  std::vector<std::int64_t> members_, vindex_;  // scratch of viscous_drainage
  // heat: the links' geometry, the properties, every node's temperature, the last solve
  drying::HeatGraph heat_graph;
  drying::HeatParameters heat;
  std::vector<double> T;
  drying::HeatSolution heat_solution;
  std::unique_ptr<drying::CoupledHeatSolver> heat_solver;
  void build_heat_graph(const Network& net, const DryingOptions& opt);
  std::vector<std::uint8_t> gas;   // per node
  std::vector<double> u;           // per node
  double u_star = 0, u_bulk = 0, c = 0;
  double rho_g = 0, z_top = 0;  // gravity: rho_l g (0 when off) and the top face's height
  // Capillary pressure of every live cluster (its entry threshold), by cluster id; 0 for a
  // cluster without an entry pore. Ids of dead clusters keep stale values: look up live ones.
  void cluster_capillary_pressures(std::vector<double>& pc) const {
    if (pc.size() < clusters.size()) pc.resize(clusters.size(), 0.0);
    for (std::int64_t c : alive) {
      const std::int64_t e = entry_pore(c);
      pc[c] = e >= 0 && std::isfinite(threshold[e]) ? threshold[e] : 0.0;
    }
  }
  // A cluster's liquid is at -P_c where its entry meniscus is; with gravity it is
  // hydrostatic: p_l(z) = -T* + rho g (z_top - z), T* the entry threshold (which includes
  // the head at the entry throat). Without a meniscus there is no suction.
  double liquid_pressure(double pc, double z) const { return pc == 0.0 ? 0.0 : -pc + rho_g * (z_top - z); }
  std::vector<double> kelvin_pc;  // Kelvin: capillary pressure per cluster id (scratch)
  std::vector<std::int64_t> label;  // cluster per pore, -1 empty
  std::vector<Cluster> clusters;
  std::vector<double> threshold;  // current invasion threshold per wet pore (inf: no gas access)
  std::int64_t jumps_since_solve = 1 << 30;
  std::vector<std::int64_t> changed;  // local mode: pores emptied since the last solve
  std::vector<std::int64_t> local_index;  // local mode: scratch, node -> unknown (-1)
  std::vector<std::int64_t> solved;       // local mode: the nodes of the last local solve
  // compensated mode: the flux the local re-solves handed to their held rings since the last
  // full solve (kg/s; one sign, measured), the share of it that the wet pores, not the air,
  // took up at the last full solve, and the evaporation rate of the last jump (kg/s)
  double held_flux = 0, far_field_share = 0, last_rate = 0;
  std::int64_t far_field_measures = 0;  // full solves that measured the share
  bool local_solves() const { return mode == SolverMode::local || mode == SolverMode::compensated; }
  SolverMode mode = SolverMode::exact;
  // the evaporation rate of the current field summed over every interface pore, kg/s
  double interface_rate() const {
    double sum = 0;
    for (std::int64_t p : interface_list)
      if (label[p] >= 0 && in_interface[p]) sum += interface_flux(p);
    return sum;
  }

  double top_area = 0;
  std::unique_ptr<drying::VapourSolver> solver;

  void lower_threshold(std::int64_t p, double pe) {
    if (pe < threshold[p]) {
      threshold[p] = pe;
      clusters[label[p]].heap.emplace(pe, p);
      mark_redrain(label[p]);  // a cluster that drains nothing yet may get an entry pore
    }
  }

  // the pore cluster c drains: its partly drained one, else the one of least threshold
  // (with viscosity no pore is kept as partial: the drainage decides afresh at every step
  // which menisci recede, starting from the one of least threshold)
  std::int64_t entry_pore(std::int64_t c) const {
    const Cluster& cl = clusters[c];
    if (cl.partial >= 0) return cl.partial;
    while (!cl.heap.empty()) {
      auto [t, p] = cl.heap.top();
      if (label[p] == c && t == threshold[p]) return p;
      cl.heap.pop();  // stale: emptied, moved to another cluster, or superseded
    }
    return -1;
  }

  // The pore cluster c would drain after the pores in `taken` (its own among them) empty:
  // the least threshold among its other interface pores and the wet neighbours of the
  // taken ones (invasion percolation a few steps on, splits ignored). -1: none.
  std::int64_t next_entry_after(std::int64_t c, const std::vector<std::int64_t>& taken) const {
    auto is_taken = [&](std::int64_t p) { return std::find(taken.begin(), taken.end(), p) != taken.end(); };
    std::pair<double, std::int64_t> best{std::numeric_limits<double>::infinity(), -1};
    std::vector<std::pair<double, std::int64_t>> popped;
    const Cluster& cl = clusters[c];
    while (!cl.heap.empty()) {
      auto top = cl.heap.top();
      if (label[top.second] != c || top.first != threshold[top.second]) {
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
      if (label[p] != c) continue;
      for (std::int64_t e = tstart[p]; e < tstart[p + 1]; ++e) {
        const std::int64_t q = tadj[e];
        if (label[q] != c || is_taken(q)) continue;
        const std::pair<double, std::int64_t> cand{std::min(threshold[q], tpe[e]), q};
        if (cand < best) best = cand;
      }
    }
    return best.second;
  }
  // The wet pores likeliest to empty next, at most `count`: the clusters' drains carried on
  // at their last rates, each cluster's entry pores in invasion order.
  std::vector<std::int64_t> forecast_emptying(int count, const std::vector<double>& liquid, double rho) const {
    struct Event {
      double t;
      std::int64_t c, p;
      bool operator>(const Event& o) const { return t > o.t; }
    };
    std::priority_queue<Event, std::vector<Event>, std::greater<>> events;
    for (std::int64_t c : alive) {
      if (static_cast<std::size_t>(c) >= rate.size() || !(rate[c] > 0)) continue;
      const std::int64_t e = entry_pore(c);
      if (e < 0) continue;
      events.push({rho * liquid[e] / rate[c], c, e});
    }
    std::vector<std::int64_t> taken;
    while (static_cast<int>(taken.size()) < count && !events.empty()) {
      const Event ev = events.top();
      events.pop();
      taken.push_back(ev.p);
      const std::int64_t next = next_entry_after(ev.c, taken);
      if (next >= 0) events.push({ev.t + rho * liquid[next] / rate[ev.c], ev.c, next});
    }
    return taken;
  }

  // Lockstep searches through cluster c from k seeds, one pore per running search per
  // sweep; searches that meet merge (union-find, the smaller into the larger). It stops as
  // soon as at most one search is left running: the finished ones are complete parts.
  struct PartSearch {
    std::vector<std::size_t> parent, head;
    std::vector<std::vector<std::int64_t>> frontier, members;
    std::size_t find(std::size_t a) {
      while (parent[a] != a) a = parent[a] = parent[parent[a]];
      return a;
    }
    bool running(std::size_t s) { return find(s) == s && head[s] < frontier[s].size(); }
    void merge(std::size_t a, std::size_t b) {
      if (members[a].size() < members[b].size()) std::swap(a, b);
      parent[b] = a;
      members[a].insert(members[a].end(), members[b].begin(), members[b].end());
      frontier[a].insert(frontier[a].end(), frontier[b].begin() + static_cast<std::ptrdiff_t>(head[b]), frontier[b].end());
      members[b].clear();
      frontier[b].clear();
      head[b] = 0;
    }
  };
  void search_parts(std::int64_t c, const std::vector<std::int64_t>& seeds, PartSearch& ps) {
    const std::size_t k = seeds.size();
    ps.parent.resize(k);
    std::iota(ps.parent.begin(), ps.parent.end(), 0);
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
        std::int64_t x = ps.frontier[s][ps.head[s]++];
        for (std::int64_t e = tstart[x]; e < tstart[x + 1]; ++e) {
          std::int64_t y = tadj[e];
          if (label[y] != c) continue;
          const std::size_t me = ps.find(s);  // s may have been merged during this sweep
          if (mark_[y] < 0) {
            mark_[y] = static_cast<std::int64_t>(me);
            visited_.push_back(y);
            ps.frontier[me].push_back(y);
            ps.members[me].push_back(y);
          } else {
            const std::size_t other = ps.find(static_cast<std::size_t>(mark_[y]));
            if (me != other) ps.merge(me, other);  // the searches met: one part
          }
        }
      }
    }
  }

  // The pores `members` of cluster c become a new cluster (with c's partial pore if it is
  // among them, and their thresholds in its heap).
  void split_off(std::int64_t c, const std::vector<std::int64_t>& members) {
    std::int64_t nc = static_cast<std::int64_t>(clusters.size());
    clusters.emplace_back();
    alive.push_back(nc);
    Cluster& cl = clusters.back();
    cl.alive = true;
    cl.size = static_cast<std::int64_t>(members.size());
    for (auto q : members) {
      label[q] = nc;
      if (clusters[c].partial == q) {
        cl.partial = q;
        clusters[c].partial = -1;
      }
      if (std::isfinite(threshold[q])) cl.heap.emplace(threshold[q], q);
    }
    clusters[c].size -= cl.size;
    ++live_clusters;
    mark_redrain(c);
    mark_redrain(nc);
    if (incremental) {  // the part takes its pores' fluxes along
      double moved = 0;
      std::int64_t count = 0;
      for (auto q : members)
        if (in_interface[q]) moved += pore_rate[q], count += pore_rate[q] > 0;
      if (rate.size() < clusters.size()) rate.resize(clusters.size(), 0.0);
      if (positive.size() < clusters.size()) positive.resize(clusters.size(), 0);
      rate[nc] = moved;
      positive[nc] = count;
      rate[c] -= moved;
      positive[c] -= count;
    }
  }

  // Cluster c lost pore p: split it into its connected parts by a lockstep search from p's
  // wet neighbours, which stops as soon as one search is left running (the big part keeps
  // the label; only the smaller parts are visited).
  void relabel(std::int64_t c, std::int64_t p) {
    std::vector<std::int64_t> seeds;
    for (std::int64_t e = tstart[p]; e < tstart[p + 1]; ++e) {
      std::int64_t q = tadj[e];
      if (label[q] == c && std::find(seeds.begin(), seeds.end(), q) == seeds.end()) seeds.push_back(q);
    }
    clusters[c].size -= 1;
    if (clusters[c].partial == p) clusters[c].partial = -1;
    mark_redrain(c);
    if (seeds.empty()) {
      if (clusters[c].size == 0) clusters[c] = Cluster{}, --live_clusters;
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
        if (ps.find(s) == s && ps.members[s].size() > best) best = ps.members[s].size(), keep = s;
    }
    for (std::size_t s = 0; s < k; ++s)
      if (ps.find(s) == s && s != keep) split_off(c, ps.members[s]);
    for (auto q : visited_) mark_[q] = -1;
  }
  // wet pores that touch gas (vapour neighbours or the bulk): the only ones that evaporate
  std::vector<std::int64_t> interface_list;
  std::vector<std::uint8_t> in_interface;
  // their vapour links to gas nodes, one flat list that cluster_rates() runs through at
  // every jump (scanning each interface pore's neighbours instead was a fifth of an exact
  // run at 20,000 particles); an edge leaves when its wet pore empties
  struct InterfaceEdge {
    std::int64_t wet, gas;
    double g;  // the link's conductance, from the wet pore's meniscus
  };
  std::vector<InterfaceEdge> interface_edges;
  std::vector<std::int64_t> alive;  // ids of live clusters (compacted as they die)
  std::vector<double> rate;         // per cluster id, kg/s
  // Incremental rates (local and batched modes without Kelvin). Between full solves the
  // field changes only in the local ring (or not at all), so only the interface pores next
  // to a re-solved gas node, a new gas node or a new meniscus are summed again, and their
  // change goes into their cluster's rate; the sweep over the whole interface (41 % of a
  // local run at 100,000 particles, measured late in the drying) runs after full solves
  // only. Every flux is >= 0 (u* <= u <= u_bulk: no Kelvin), so a cluster's rate is zero
  // exactly when none of its pores has a positive flux (counted), whatever the round-off.
  // (A cluster that evaporates next to nothing, deep in gas at u* to round-off, may have a
  // few fluxes of either sign near 1e-25 of a typical one: its rate is noise in both sums.)
  bool incremental = false;
  bool rates_due = true;     // the whole field changed: the next cluster_rates() sweeps
  bool rates_swept = true;   // the rates are a sweep's, not sums carried since one
  std::vector<std::int64_t> touched;
  std::vector<std::uint8_t> touched_mark;
  std::vector<std::int64_t> positive;  // per cluster id: its interface pores with a flux > 0
  // Lazy draining (incremental rates, inviscid). A cluster drains its entry pore at one rate
  // until that rate or its entry pore changes, so the time its entry pore empties is known
  // when it starts. A heap of those times gives the next jump without visiting every live
  // cluster at every jump (27,000 of them late at 100,000 particles: 15 % of a jump); only the
  // clusters a jump touched are drained anew, and the volume a drain took is written into
  // its pore when the drain ends (liquid_volume() takes it out of a copy).
  bool lazy = false;
  std::int64_t live_clusters = 0;  // clusters with pores (n_clusters() at every jump, O(1))
  struct EntryDrain {
    std::int64_t pore = -1;  // the entry pore it drains (-1: none)
    double rate = 0;         // kg/s
    double since = 0;        // s: the pore holds its liquid_ volume at this time
    std::int64_t stamp = 0;  // heap entries of an older stamp are stale
    // what the pore holds at time `now`, had it held v at `since`
    double left(double v, double now, double rho) const { return std::max(0.0, v - rate * (now - since) / rho); }
  };
  std::vector<EntryDrain> entry_drain;  // per cluster id (marked or rebuilt ones are sized)
  struct Emptying {
    // the time the pore empties, as the exact sum t_hi + t_lo of the start time and the
    // draining time: late in a drying t is ~1e4 s and one ulp of it (1e-12 s) is more than
    // the 1e-12 relative tie window of a short jump
    double t_hi, t_lo;
    std::int64_t cluster, stamp;
    bool operator>(const Emptying& o) const {
      return std::tie(t_hi, t_lo, cluster) > std::tie(o.t_hi, o.t_lo, o.cluster);
    }
  };
  std::priority_queue<Emptying, std::vector<Emptying>, std::greater<>> emptying;
  NeumaierSum draining_rate;  // kg/s, the sum of the drains' rates
  bool redrain_all = true;    // the rates were swept: every cluster drains anew
  std::vector<std::int64_t> redrain;  // clusters whose rate, entry pore or life changed
  std::vector<std::uint8_t> redrain_mark;
  void mark_redrain(std::int64_t c) {
    if (!lazy) return;
    if (static_cast<std::size_t>(c) >= redrain_mark.size()) redrain_mark.resize(clusters.size() + 1024, 0);
    if (static_cast<std::size_t>(c) >= entry_drain.size()) entry_drain.resize(clusters.size());
    if (!redrain_mark[c]) {
      redrain_mark[c] = 1;
      redrain.push_back(c);
    }
  }
  void touch(std::int64_t p) {
    if (incremental && !touched_mark[p]) {
      touched_mark[p] = 1;
      touched.push_back(p);
    }
  }
  // the evaporation flux of wet pore p, kg/s (as the sweep sums it: air, then gas links)
  double interface_flux(std::int64_t p) const {
    double f = graph.bulk_from_wet(p) * (u_bulk - u[p]);
    for (std::int64_t e = graph.start[p]; e < graph.start[p + 1]; ++e)
      if (gas[graph.adj[e]]) f += graph.from_wet(e) * (u[graph.adj[e]] - u[p]);
    return f;
  }
  void sweep_rates();
  void add_interface(std::int64_t p) {
    if (in_interface[p]) return;
    in_interface[p] = 1;
    interface_list.push_back(p);
    if (incremental) {
      pore_rate[p] = 0.0;  // no flux counted for it yet
      touch(p);
    }
    for (std::int64_t e = graph.start[p]; e < graph.start[p + 1]; ++e)
      if (gas[graph.adj[e]]) interface_edges.push_back({p, graph.adj[e], graph.from_wet(e)});
  }
  // gas node k is new: the interface pores already linked to it gain the link
  void link_interface_to(std::int64_t k) {
    for (std::int64_t e = graph.start[k]; e < graph.start[k + 1]; ++e) {
      const std::int64_t q = graph.adj[e];
      if (q >= np || !in_interface[q] || label[q] < 0) continue;
      for (std::int64_t f = graph.start[q]; f < graph.start[q + 1]; ++f)
        if (graph.adj[f] == k) interface_edges.push_back({q, k, graph.from_wet(f)});
      touch(q);
    }
  }
  std::vector<std::int64_t> mark_;
  std::vector<std::int64_t> visited_;
};


namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// Per pore, its open throats (neighbour, throat): they carry liquid and vapour; closed ones
// (zero area or radius) neither.
OpenThroats open_throats(const Network& net) {
  OpenThroats nb(net.n_pores());
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    if (!(net.throat_area[t] > 0) || !std::isfinite(net.throat_entry_pressure[t])) continue;
    auto [a, b] = net.throat_conns[t];
    nb[a].push_back({b, t});
    nb[b].push_back({a, t});
  }
  return nb;
}
}  // namespace

void Drying::Impl::connect_liquid(const Network& net, const OpenThroats& nb) {
  tstart.assign(np + 1, 0);
  for (std::int64_t p = 0; p < np; ++p) tstart[p + 1] = tstart[p] + static_cast<std::int64_t>(nb[p].size());
  tadj.resize(tstart[np]);
  tpe.resize(tstart[np]);
  surface_pe.assign(np, kInf);
  if (mu > 0) {
    thyd.assign(tstart[np], 0.0);
    pore_rate.assign(np, 0.0);
    viscous_level.assign(np, std::numeric_limits<double>::quiet_NaN());
    vindex_.assign(np, -1);
  }
  // gravity: a meniscus at height z holds while -p_l(z) < P_e with p_l(z) = p_l,top - rho g
  // (z - z_top) in a hydrostatic cluster, so the throat that fails first is the one of least
  // P_e + rho g (z_top - z): the thresholds carry the head below the top face (throat height:
  // the mean of its pores' centres); the surface menisci sit at z_top, head 0
  z_top = net.box_hi[2];
  for (std::int64_t p = 0; p < np; ++p) {
    for (std::size_t k = 0; k < nb[p].size(); ++k) {
      const std::int64_t q = nb[p][k].first;
      tadj[tstart[p] + k] = q;
      const double z = 0.5 * (net.pore_centre[p][2] + net.pore_centre[q][2]);
      tpe[tstart[p] + k] = net.throat_entry_pressure[nb[p][k].second] + rho_g * (z_top - z);
      if (mu > 0) {
        const std::size_t t = nb[p][k].second;
        const double g = M_PI * std::pow(net.throat_radius[t], 4) / (8 * mu * net.throat_length[t]);
        if (!(g > 0 && std::isfinite(g)))
          throw Error(fmt::format("throat {} (pores {} and {}) is open but has radius {} m and length {} m: no "
                                  "hydraulic conductance for [physics] viscosity",
                                  t, p, q, net.throat_radius[t], net.throat_length[t]));
        thyd[tstart[p] + k] = g;
      }
    }
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) surface_pe[p] = net.pore_surface_entry_pressure[p];
  }
}

// The links of a meniscus in the throat: from the gas side's centre to the facet (a pore's
// share of throat_centre_to_facet), a surface pore's to the layer from its open face (the
// grid link less the pore's depth below the face; the column's bulk link less it too).
void Drying::Impl::throat_menisci(const Network& net, const OpenThroats& nb, const DryingOptions& opt) {
  graph.g_gas_wet = graph.g;
  graph.g_wet_gas = graph.g;
  graph.bulk_wet = graph.bulk;
  for (std::int64_t p = 0; p < np; ++p) {
    std::size_t k = 0;
    for (std::int64_t e = graph.start[p]; e < graph.start[p + 1]; ++e) {
      const std::int64_t q = graph.adj[e];
      if (q < np) {  // a throat: the links list nb[p] in order
        const std::size_t t = nb[p][k++].second;
        const bool first = net.throat_conns[t][0] == p;
        const double d_p = net.throat_centre_to_facet[t][first ? 0 : 1], d_q = net.throat_centre_to_facet[t][first ? 1 : 0];
        graph.g_gas_wet[e] = c * net.throat_area[t] / d_p;
        graph.g_wet_gas[e] = c * net.throat_area[t] / d_q;
      } else {  // to the grid: the pore's part of the link ends at its open face
        const double full = net.pore_surface_distance[p] + 0.5 * first_layer_;
        graph.g_wet_gas[e] = graph.g[e] * full / (0.5 * first_layer_);
        for (std::int64_t f = graph.start[q]; f < graph.start[q + 1]; ++f)
          if (graph.adj[f] == p) graph.g_gas_wet[f] = graph.g_wet_gas[e];
      }
    }
    if (graph.bulk[p] > 0)  // column model
      graph.bulk_wet[p] = c * net.pore_surface_area[p] / opt.boundary_layer_thickness_m;
  }
}

// Pores, then the boundary layer's nodes (theory.md §3.1–3.3): conductance c A / L
// per open throat; returns the number of boundary-layer nodes. opt: the grid's cell size is
// filled in when it was left to the default.
std::int64_t Drying::Impl::build_vapour_graph(const Network& net, const OpenThroats& nb, DryingOptions& opt) {
  drying::VapourLinks vg;
  vg.links.resize(np);
  vg.bulk.assign(np, 0.0);
  for (std::int64_t p = 0; p < np; ++p)
    for (auto [q, t] : nb[p]) vg.links[p].push_back({q, c * net.throat_area[t] / net.throat_length[t]});
  const bool throat = opt.meniscus == MeniscusPosition::throat;
  if (throat && net.throat_centre_to_facet.empty())
    throw Error("[vapour] meniscus = \"throat\" needs where each throat's facet lies between its pores "
                "(throat.centre_to_facet): this network has none; build it again with this version of poredry "
                "network, or use meniscus = \"pore_centre\"");
  top_area = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
  std::vector<std::uint8_t> open(np);
  for (std::int64_t p = 0; p < np; ++p) open[p] = std::isfinite(surface_pe[p]);
  const double s_bl = opt.boundary_layer_thickness_m;
  std::int64_t layer_nodes = 0;
  if (opt.boundary_layer == BoundaryLayerModel::column) {
    drying::add_boundary_layer_columns(net, open, c, s_bl, vg);
  } else {
    if (!(opt.boundary_layer_cell_size_m > 0)) opt.boundary_layer_cell_size_m = default_cell_size_m(net);
    const drying::BoundaryLayerGrid grid =
        drying::add_boundary_layer_grid(net, open, c, s_bl, opt.boundary_layer_cell_size_m, vg);
    layer_nodes = grid.nodes;
    first_layer_ = grid.first_layer_m;
  }
  const std::int64_t n = np + layer_nodes;
  graph.n = n;
  graph.start.assign(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) graph.start[i + 1] = graph.start[i] + static_cast<std::int64_t>(vg.links[i].size());
  for (std::int64_t i = 0; i < n; ++i)
    for (auto [j, g] : vg.links[i]) {
      graph.adj.push_back(j);
      graph.g.push_back(g);
    }
  graph.bulk = std::move(vg.bulk);
  if (throat) throat_menisci(net, nb, opt);
  return layer_nodes;
}

// Heat rides on the vapour graph's links (theory.md §5.4): the same A/L, divided by the
// porosity inside the aggregate (the vapour's A is the void's share of the cross-section,
// heat crosses all of it), the air's conductivity in the layer.
void Drying::Impl::build_heat_graph(const Network& net, const DryingOptions& opt) {
  const double box = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]) * (net.box_hi[2] - net.box_lo[2]);
  heat.porosity = std::clamp(net.void_volume / box, 1e-3, 1.0);
  heat.air_temperature_K = opt.temperature_K;
  heat.latent_heat_J_kg = opt.latent_heat_J_kg;
  heat.air_W_m_K = heat.gas_W_m_K = opt.air_conductivity_W_m_K;
  heat.liquid_W_m_K = opt.liquid_conductivity_W_m_K;
  heat.solid_W_m_K = opt.solid_conductivity_W_m_K;
  heat.vapour_factor = c;
  heat.bulk_u = u_bulk;
  const double pinf = opt.bulk_vapour_pressure(), P = opt.pressure_Pa;
  const bool stefan = opt.stefan;
  heat.boiling_K = water_boiling_temperature(P);
  const double boiling = heat.boiling_K;
  heat.wet_u = [pinf, P, stefan, boiling](double t) {
    return t < boiling ? vapour_u(water_saturation_pressure(t), pinf, P, stefan) : std::nan("");
  };
  heat_graph.geometry.resize(graph.adj.size());
  heat_graph.pore_link.resize(graph.adj.size());
  for (std::int64_t i = 0; i < graph.n; ++i)
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const bool pores = i < np && graph.adj[e] < np;
      heat_graph.pore_link[e] = pores;
      heat_graph.geometry[e] = graph.g[e] / c / (pores ? heat.porosity : 1.0);
    }
  heat_graph.bulk_geometry.resize(graph.n);
  for (std::int64_t i = 0; i < graph.n; ++i) heat_graph.bulk_geometry[i] = graph.bulk[i] / c;
  if (!graph.g_wet_gas.empty()) {  // menisci in the throats: heat to them as the vapour from them
    heat_graph.gas_wet_geometry.resize(graph.adj.size());
    heat_graph.wet_gas_geometry.resize(graph.adj.size());
    heat_graph.bulk_wet_geometry.resize(graph.n);
    for (std::int64_t i = 0; i < graph.n; ++i) {
      heat_graph.bulk_wet_geometry[i] = graph.bulk_from_wet(i) / c;
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const double eps = heat_graph.pore_link[e] ? heat.porosity : 1.0;
        heat_graph.gas_wet_geometry[e] = graph.to_wet(e) / c / eps;
        heat_graph.wet_gas_geometry[e] = graph.from_wet(e) / c / eps;
      }
    }
  }
  // a heated bottom: the face shared equally among its pores (the network does not say
  // which part of the face each cell touches), each linked over its centre's height
  heat.bottom = opt.heat_bottom == HeatBottom::temperature ? 1 : opt.heat_bottom == HeatBottom::flux ? 2 : 0;
  heat.bottom_K = opt.bottom_temperature_K;
  heat.bottom_W_m2 = opt.bottom_heat_flux_W_m2;
  if (heat.bottom) {
    const std::vector<std::uint8_t> bottom = bottom_pores(net);
    const double n_bottom = static_cast<double>(std::count(bottom.begin(), bottom.end(), 1));
    if (n_bottom == 0) throw Error("[heat] bottom: the network has no pore on its bottom face to take the heat");
    const double face = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
    const double share = face / n_bottom, floor = 1e-3 * std::cbrt(share * (net.box_hi[2] - net.box_lo[2]));
    heat_graph.bottom_geometry.assign(np, 0.0);
    heat_graph.bottom_area.assign(np, 0.0);
    for (std::int64_t p = 0; p < np; ++p)
      if (bottom[p]) {
        heat_graph.bottom_area[p] = share;
        heat_graph.bottom_geometry[p] = share / std::max(net.pore_centre[p][2] - net.box_lo[2], floor);
      }
  }
  T.assign(graph.n, opt.temperature_K);
  heat_solver = std::make_unique<drying::CoupledHeatSolver>();
}

Drying::Drying(const Network& net, const DryingOptions& opt, MPI_Comm solver_comm)
    : net_(net), opt_(opt), solver_comm_(solver_comm), impl_(std::make_unique<Impl>()) {
  opt_.validate();
  int solver_ranks = 1, mpi_up = 0;  // a library caller (the unit tests) may not have started MPI
  MPI_Initialized(&mpi_up);
  if (mpi_up) MPI_Comm_size(solver_comm_, &solver_ranks);
  if (solver_ranks != opt_.amg_ranks)
    throw Error(fmt::format("[solver] amg_ranks = {}: the amg full solves need {} processes and this drying has {}; "
                            "run it as `mpirun -np {} poredry dry ...` (poredry couple solves on one: amg_ranks = 1)",
                            opt_.amg_ranks, opt_.amg_ranks, solver_ranks, opt_.amg_ranks));
  Impl& m = *impl_;
  const std::int64_t np = static_cast<std::int64_t>(net.n_pores());
  if (np == 0) throw Error("the network has no pores: nothing to dry");
  if (opt_.auto_physics) {
    SceneAnalysis a = analyse_scene(net, opt_);
    opt_.kelvin = a.kelvin_matters();
    opt_.gravity = a.gravity_matters();
    opt_.viscosity = a.viscosity_matters();
    opt_.heat = a.heat_matters();
    if (opt_.heat && opt_.kelvin)
      throw Error("model = \"auto\": this scene needs both the Kelvin effect and evaporative cooling, which poredry "
                  "does not model together yet; choose one with model = \"paper\"");
    if (opt_.heat && opt_.mode != SolverMode::exact && opt_.mode != SolverMode::reference)
      throw Error(fmt::format("model = \"auto\" turns heat on for this scene (it changes the rate by {:.3g}), and heat "
                              "needs [solver] mode = \"exact\": use that, or model = \"paper\" to keep the isothermal "
                              "mode = \"{}\"",
                              1 - a.wet_bulb_rate_factor, to_string(opt_.mode)));
    opt_.validate();
  }
  m.np = np;
  const double P = opt_.pressure_Pa, T = opt_.temperature_K;
  const double pstar = opt_.saturation_pressure();
  // conductance factor: flux = c * A / L * (u_j - u_i), kg/s
  m.c = opt_.vapour_conductance_factor();
  // u is measured from the bulk air's value, so that its resolution is that of the driving
  // difference u* - u_inf, not of ln P: in humid air (RH 0.999) the difference is 1e-5 of
  // ln P and an absolute u would keep only half the digits of every flux
  m.u_bulk = 0.0;
  m.u_star = opt_.vapour_u(pstar);  // linear Fick's u = -(p_v - p_inf) / P gives the same conductances

  const OpenThroats nb = open_throats(net);
  m.rho_g = opt_.gravity ? opt_.liquid_density_kg_m3 * opt_.gravity_m_s2 : 0.0;
  m.mu = opt_.viscosity ? opt_.liquid_viscosity_Pa_s : 0.0;
  m.connect_liquid(net, nb);
  n_bl_ = m.build_vapour_graph(net, nb, opt_);
  const std::int64_t n = m.graph.n;

  // ---- initial state: saturated, every pore wet ------------------------------------------
  liquid_ = net.pore_volume;
  for (double v : liquid_) initial_mass_ += v * opt_.liquid_density_kg_m3;
  NeumaierSum space;  // summed as the liquid is: a wet packing is at saturation 1 to the bit
  for (double v : net.pore_volume) space.add(v);
  pore_space_m3_ = space.value();
  m.gas.assign(n, 0);
  for (std::int64_t i = np; i < n; ++i) m.gas[i] = 1;
  m.u.assign(n, m.u_star);
  for (std::int64_t i = np; i < n; ++i) m.u[i] = m.u_bulk;
  if (opt_.heat) m.build_heat_graph(net, opt_);
  m.mode = opt_.mode;
  m.incremental = opt_.incremental_rates && (m.local_solves() || opt_.mode == SolverMode::batched) &&
                  !opt_.kelvin && !opt_.heat;
  if (m.incremental) {
    if (m.pore_rate.empty()) m.pore_rate.assign(np, 0.0);
    m.touched_mark.assign(np, 0);
  }
  m.lazy = m.incremental && opt_.lazy_draining && !opt_.viscosity;
  rebuild_clusters();
  liquid_total_ = {};
  for (double v : liquid_) liquid_total_.add(v);
  make_solver();
}

// A restored state may hold gas pores that no vapour path joins to a meniscus or to the air
// (a pocket behind closed throats in a network rebuilt from moved particles): the vapour
// system would be singular there. Each such node gets a link to the bulk air of 1e-12 of its
// own conductance: it exchanges nothing (it touches no wet pore), and should a neighbour
// empty later, the leak is 1e-12 of that path.
void Drying::seal_gas_pockets() {
  Impl& m = *impl_;
  const std::int64_t n = m.graph.n;
  std::vector<std::uint8_t> reached(n, 0);
  std::vector<std::int64_t> stack;
  for (std::int64_t i = 0; i < n; ++i) {
    if (!m.gas[i]) continue;
    bool anchored = m.graph.bulk[i] > 0;
    for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1] && !anchored; ++e) anchored = !m.gas[m.graph.adj[e]];
    if (anchored) reached[i] = 1, stack.push_back(i);
  }
  while (!stack.empty()) {
    const std::int64_t i = stack.back();
    stack.pop_back();
    for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1]; ++e) {
      const std::int64_t j = m.graph.adj[e];
      if (m.gas[j] && !reached[j]) reached[j] = 1, stack.push_back(j);
    }
  }
  for (std::int64_t i = 0; i < n; ++i)
    if (m.gas[i] && !reached[i]) {
      double d = 0;
      for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1]; ++e) d += m.graph.g[e];
      m.graph.bulk[i] = 1e-12 * d;  // 0 for a node with no link at all: the solver holds it alone
    }
}

void Drying::make_solver() {
  Impl& m = *impl_;
  // local mode keeps the row-add factor up to date at every jump and solves with it every
  // full_solve_every jumps: refactorising for those solves costs far more (measured: 44 s
  // against 1.9 s on the 2,000-particle poly scene)
  if (opt_.mode == SolverMode::reference)
    m.solver = drying::make_reference_solver(m.graph, m.gas);
  else if (opt_.full_solver == FullSolver::amg)
    // 1e-6 of the drive: the compensated drying time within 3.5e-7 (5,000 particles) and
    // 1.4e-6 (20,000) of the factor's, at the cost of the unshifted solve that missed by 1e-5
    // and 1.2e-4; 1e-10 costs twice as much for 1e-11. 1e-5 saves 30 % of the time at 20,000
    // particles, but on poly500 15 of 2,612 jumps empty another pore and times move by 3.3e-4.
    // amg_flux_tolerance ends most solves before it, at the flux the far field needs
    m.solver = drying::make_amg_solver(m.graph, 1e-6, opt_.amg_flux_tolerance, solver_comm_);
  else
    // the local mode's ring reads gas values anywhere; the other modes read only those
    // next to wet pores
    m.solver = drying::make_rowadd_solver(m.graph, m.gas, opt_.solver_threads, m.local_solves());
  // the lookahead's fields hold one u* on every wet pore: not with Kelvin (heat has its own solver)
  if (opt_.mode == SolverMode::exact && opt_.lookahead > 0 && !opt_.kelvin && !opt_.heat)
    m.solver->set_lookahead(
        [this](int count) { return impl_->forecast_emptying(count, liquid_, opt_.liquid_density_kg_m3); },
        opt_.lookahead);
}

Drying::~Drying() = default;

// Clusters, invasion thresholds and the interface from the liquid volumes and the gas
// flags alone: the constructor's initial state, and a restored checkpoint's.
void Drying::rebuild_clusters() {
  Impl& m = *impl_;
  const std::int64_t np = m.np;
  m.clusters.clear();
  m.alive.clear();
  m.interface_list.clear();
  m.interface_edges.clear();
  for (std::int64_t q : m.touched) m.touched_mark[q] = 0;
  m.touched.clear();
  m.rates_due = true;
  m.emptying = {};
  m.draining_rate = {};
  for (std::int64_t c : m.redrain) m.redrain_mark[c] = 0;
  m.redrain.clear();
  m.redrain_all = true;
  m.label.assign(np, -1);
  m.mark_.assign(np, -1);
  m.threshold.assign(np, kInf);
  for (std::int64_t s = 0; s < np; ++s) {  // clusters: connected wet pores
    if (m.label[s] >= 0 || m.gas[s]) continue;  // wet: not yet emptied (a pore of no volume too)
    std::int64_t c = static_cast<std::int64_t>(m.clusters.size());
    m.clusters.emplace_back();
    m.clusters[c].alive = true;
    std::vector<std::int64_t> stack{s};
    m.label[s] = c;
    while (!stack.empty()) {
      std::int64_t x = stack.back();
      stack.pop_back();
      ++m.clusters[c].size;
      // only the pore a cluster drains is ever partly empty (inviscid: with viscosity
      // several may recede together, and each step decides afresh)
      if (!opt_.viscosity && liquid_[x] < net_.pore_volume[x]) m.clusters[c].partial = x;
      for (std::int64_t e = m.tstart[x]; e < m.tstart[x + 1]; ++e)
        if (m.label[m.tadj[e]] < 0 && !m.gas[m.tadj[e]]) {
          m.label[m.tadj[e]] = c;
          stack.push_back(m.tadj[e]);
        }
    }
  }
  for (std::int64_t p = 0; p < np; ++p) {
    if (m.label[p] < 0) continue;
    if (std::isfinite(m.surface_pe[p])) m.lower_threshold(p, m.surface_pe[p]);
    for (std::int64_t e = m.tstart[p]; e < m.tstart[p + 1]; ++e)
      if (m.gas[m.tadj[e]]) m.lower_threshold(p, m.tpe[e]);
  }
  for (std::size_t c = 0; c < m.clusters.size(); ++c) m.alive.push_back(static_cast<std::int64_t>(c));
  m.live_clusters = static_cast<std::int64_t>(m.clusters.size());
  m.entry_drain.assign(m.lazy ? m.clusters.size() : 0, {});
  m.in_interface.assign(np, 0);
  for (std::int64_t p = 0; p < np; ++p) {
    if (m.label[p] < 0) continue;
    bool touches = m.graph.bulk[p] > 0;
    for (std::int64_t e = m.graph.start[p]; e < m.graph.start[p + 1]; ++e) touches = touches || m.gas[m.graph.adj[e]];
    if (touches) m.add_interface(p);
  }
}

DryingState Drying::state() const {
  const Impl& m = *impl_;
  return {drying_time_, evaporated_.sum, evaporated_.compensation, liquid_total_.value(), m.jumps_since_solve,
          liquid_volume(), m.u, m.gas, m.changed,
          opt_.mode == SolverMode::compensated ? time_ : -1.0, m.held_flux, m.far_field_share, m.last_rate,
          m.far_field_measures};
}

void Drying::restore(const DryingState& st) {
  Impl& m = *impl_;
  if (st.liquid_volume.size() != static_cast<std::size_t>(m.np) || st.u.size() != m.u.size() ||
      st.gas.size() != m.gas.size())
    throw Error(fmt::format("checkpoint: {} pores and {} vapour nodes, but this network and config have {} and {}",
                            st.liquid_volume.size(), st.u.size(), m.np, m.u.size()));
  for (std::int64_t p = 0; p < m.np; ++p)
    if (!(st.liquid_volume[p] >= 0 && st.liquid_volume[p] <= net_.pore_volume[p]))
      throw Error(fmt::format("checkpoint: pore {} holds {} m^3 of liquid, its volume is {} m^3 (another network?)", p,
                              st.liquid_volume[p], net_.pore_volume[p]));
  // a damaged or edited checkpoint must fail here, not index outside the network later
  NeumaierSum total;
  for (std::int64_t p = 0; p < m.np; ++p) {
    total.add(st.liquid_volume[p]);
    if (st.gas[p] > 1 || (st.gas[p] == 1 && st.liquid_volume[p] > 0))
      throw Error(fmt::format("checkpoint: pore {} is marked gas but holds {} m^3 of liquid", p, st.liquid_volume[p]));
  }
  for (std::size_t i = static_cast<std::size_t>(m.np); i < st.gas.size(); ++i)
    if (st.gas[i] != 1) throw Error(fmt::format("checkpoint: boundary-layer node {} is not marked gas", i));
  for (std::size_t i = 0; i < st.u.size(); ++i)
    if (!std::isfinite(st.u[i])) throw Error(fmt::format("checkpoint: vapour.u[{}] = {} is not finite", i, st.u[i]));
  for (auto k : st.changed)
    if (k < 0 || static_cast<std::size_t>(k) >= st.u.size())
      throw Error(fmt::format("checkpoint: local.changed names node {}, the vapour graph has {}", k, st.u.size()));
  // the pores are the state and the total follows from them. The tolerance lets through what
  // older checkpoints hold, written from an uncompensated running total (1.4e-9 of the pore
  // space off after 546,628 jumps at 100,000 particles), and still stops a total of another state
  if (!(std::abs(st.liquid_total_m3 - total.value()) <= 1e-6 * net_.void_volume))
    throw Error(fmt::format("checkpoint: liquid_total_m3 = {} but the pores hold {} m^3", st.liquid_total_m3,
                            total.value()));
  if (!(st.time_s >= 0 && std::isfinite(st.time_s) && st.evaporated_kg >= 0 && std::isfinite(st.evaporated_kg) &&
        std::isfinite(st.evaporated_compensation_kg)))
    throw Error(fmt::format("checkpoint: time {} s, evaporated {} kg: must be finite and >= 0", st.time_s,
                            st.evaporated_kg));
  // the evaporated mass cannot exceed what the sample held (twice it: a coupled run may take
  // liquid in through its top), and a compensated sum's low-order part never exceeds the sum
  // (an edited 1e308 overflowed the mass balance to NaN)
  if (!(st.evaporated_kg <= 2 * initial_mass_ && std::abs(st.evaporated_compensation_kg) <= st.evaporated_kg))
    throw Error(fmt::format("checkpoint: evaporated {} kg (compensation {} kg) of a sample that held {} kg: the "
                            "evaporated mass must be at most twice that and its compensation at most the mass itself",
                            st.evaporated_kg, st.evaporated_compensation_kg, initial_mass_));
  if (!(std::isfinite(st.clock_s) && std::isfinite(st.held_flux_kg_s) && st.far_field_share >= 0 &&
        st.far_field_share <= 1 && st.last_rate_kg_s >= 0 && std::isfinite(st.last_rate_kg_s) &&
        st.far_field_measures >= 0))
    throw Error(fmt::format("checkpoint: clock {} s, held flux {} kg/s, far-field share {} ({} measures), last rate {} "
                            "kg/s: must be finite, the share in [0, 1], the measures and the rate >= 0",
                            st.clock_s, st.held_flux_kg_s, st.far_field_share, st.far_field_measures,
                            st.last_rate_kg_s));
  liquid_ = st.liquid_volume;
  m.u = st.u;
  m.gas = st.gas;
  drying_time_ = st.time_s;
  time_ = st.clock_s >= 0 ? st.clock_s : st.time_s;
  m.held_flux = st.held_flux_kg_s;
  m.far_field_share = st.far_field_share;
  m.far_field_measures = st.far_field_measures;
  m.last_rate = st.last_rate_kg_s;
  evaporated_ = {st.evaporated_kg, st.evaporated_compensation_kg};
  liquid_total_ = total;
  m.jumps_since_solve = st.jumps_since_solve;
  m.changed = st.changed;
  stop_reason_.clear();
  seal_gas_pockets();
  rebuild_clusters();
  make_solver();  // a fresh factorisation of the gas region as it is now: the same field to round-off
}

double Drying::saturation() const {
  return pore_space_m3_ > 0 ? std::max(0.0, liquid_total_.value()) / pore_space_m3_ : 0.0;
}

double Drying::liquid_mass() const {
  // summed afresh: the mass balance compares it with the evaporated mass
  NeumaierSum l;
  for (double v : liquid_volume()) l.add(v);
  return l.value() * opt_.liquid_density_kg_m3;
}

std::int64_t Drying::n_clusters() const { return impl_->live_clusters; }

bool Drying::done() const { return !stop_reason_.empty(); }

std::vector<std::int64_t> Drying::cluster_labels() const { return impl_->label; }

std::vector<double> Drying::liquid_pressures() const {
  const Impl& m = *impl_;
  std::vector<double> pc;
  m.cluster_capillary_pressures(pc);
  std::vector<double> p(m.np, 0.0);
  for (std::int64_t i = 0; i < m.np; ++i) {
    if (m.label[i] < 0) continue;
    p[i] = m.liquid_pressure(pc[m.label[i]], net_.pore_centre[i][2]);
    // viscosity: the field of the cluster's last flow solve (before that step's jump)
    if (!m.viscous_level.empty() && p[i] != 0.0 && std::isfinite(m.viscous_level[i]))
      p[i] = m.viscous_level[i] + m.rho_g * (m.z_top - net_.pore_centre[i][2]);
  }
  return p;
}

std::vector<double> Drying::pore_pressures() const {
  std::vector<double> p = liquid_pressures();
  const std::vector<double>& liquid = liquid_volume();
  for (std::size_t i = 0; i < p.size(); ++i) {
    double s = net_.pore_volume[i] > 0 ? liquid[i] / net_.pore_volume[i] : 1.0;
    p[i] *= s < 1.0 ? s : 1.0;
  }
  return p;
}

void Drying::kelvin_values(std::vector<double>& u, std::vector<double>& pc) const {
  // every wet pore that touches gas at the vapour pressure of its own meniscus; the others
  // have no gas neighbour, so their value enters no equation. O(interface), not O(pores).
  const Impl& m = *impl_;
  m.cluster_capillary_pressures(pc);
  for (std::int64_t p : m.interface_list) {
    if (m.label[p] < 0) continue;
    u[p] = wet_u(m.liquid_pressure(pc[m.label[p]], net_.pore_centre[p][2]));
  }
}

double Drying::wet_u(double p_liquid) const {
  return opt_.vapour_u(opt_.saturation_pressure() * std::exp(p_liquid / opt_.kelvin_pressure_Pa()));
}

double Drying::free_surface_rate() const { return poredry::free_surface_rate(opt_, impl_->top_area); }

SolverStats Drying::solver_stats() const { return impl_->solver ? impl_->solver->stats() : SolverStats{}; }

VapourProblem Drying::vapour_problem(std::vector<double>* temperatures) const {
  const Impl& m = *impl_;
  // The run's field was solved before the last Haines jump (the next step solves again, and
  // the batched and local modes reuse it for several jumps); the problem of the current state
  // is solved afresh here, on a copy, so that the run goes on exactly as without a snapshot.
  std::vector<double> u = m.u;
  if (opt_.kelvin) {
    std::vector<double> pc;
    kelvin_values(u, pc);
  }
  if (opt_.heat) {
    std::vector<double> T = m.T;
    drying::CoupledHeatSolver().solve(m.graph, m.heat_graph, m.heat, m.gas, u, T);
    if (temperatures) temperatures->assign(T.begin(), T.begin() + m.np);
  } else {
    drying::make_reference_solver(m.graph, m.gas)->solve(m.gas, m.u_bulk, u);
  }
  VapourProblem vp;
  for (std::int64_t i = 0; i < m.graph.n; ++i)
    for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1]; ++e)
      if (m.graph.adj[e] > i) {  // as the current states make it (the meniscus position)
        vp.conns.push_back({i, m.graph.adj[e]});
        vp.conductance.push_back(m.graph.link(e, m.gas[i], m.gas[m.graph.adj[e]]));
      }
  for (std::int64_t i = 0; i < m.graph.n; ++i) {
    vp.pv.push_back(opt_.vapour_pv(u[i]));
    vp.dirichlet.push_back(m.gas[i] ? 0 : 1);
  }
  for (std::int64_t i = 0; i < m.graph.n; ++i) vp.bulk_conductance.push_back(m.gas[i] ? m.graph.bulk[i] : m.graph.bulk_from_wet(i));
  vp.bulk_pv_Pa = opt_.bulk_vapour_pressure();
  vp.pressure_Pa = opt_.pressure_Pa;
  vp.stefan = opt_.stefan;
  return vp;
}

std::vector<double> Drying::pore_temperatures() const {
  const Impl& m = *impl_;
  if (!opt_.heat) return {};
  std::vector<double> u = m.u, T = m.T;  // the current state, on copies (as vapour_problem)
  drying::CoupledHeatSolver().solve(m.graph, m.heat_graph, m.heat, m.gas, u, T);
  T.resize(m.np);
  return T;
}

double Drying::energy_balance_error() const {
  const auto& s = impl_->heat_solution;
  return s.latent_out_W != 0 ? (s.heat_in_W - s.latent_out_W) / s.latent_out_W : 0.0;
}

namespace {
// compensated mode: the share of the tolerance a full solve waits for once the far-field
// share has been measured so many times: 0.15, doubling with each measure up to the whole
double early_limit(std::int64_t measures) { return measures >= 3 ? 1.0 : 0.15 * static_cast<double>(1 << measures); }
}  // namespace

// The vapour field for this step: solved afresh, reused (batched), or re-solved near the
// pores emptied since the last full solve (local).
void Drying::update_vapour_field() {
  Impl& m = *impl_;
  if (opt_.heat) {  // exact or reference mode (validate): the coupled solve at every jump
    m.heat_solution = m.heat_solver->solve(m.graph, m.heat_graph, m.heat, m.gas, m.u, m.T);
    m.jumps_since_solve = 0;
    m.rates_due = true;
    return;
  }
  const bool compensated = opt_.mode == SolverMode::compensated;
  const int batch = opt_.mode == SolverMode::batched ? opt_.jumps_per_solve
                    : opt_.mode == SolverMode::local  ? opt_.full_solve_every
                    : compensated                     ? 1 << 30  // when the held flux says (and at the start)
                                                      : 1;
  bool full = m.jumps_since_solve >= batch;
  if (m.local_solves() && !full && !m.changed.empty()) {
    if (opt_.kelvin) kelvin_values(m.u, m.kelvin_pc);
    double held = 0;
    drying::local_solve(m.graph, m.gas, m.u_bulk, m.changed, opt_.local_hops, m.local_index, m.u, &m.solved,
                        compensated ? &held : nullptr);
    m.changed.clear();
    if (compensated) {
      m.held_flux += held;
      // the last jump's rate: what the held flux is wrong by, as a share of the whole. Until
      // the share is first measured nothing is made up, and the rates miss the whole of the
      // share's part of the held flux, not the error of an estimate; the first measures are
      // the least sure (100,000 particles: 0.25 from the first, 0.17 from the second). So the
      // first full solves come sooner: over the first 20,000 jumps at 100,000 particles this
      // brought the worst E/E0 miss from 0.026 to 0.008 (tolerance 0.2) for two more solves
      const double limit = opt_.held_flux_tolerance * m.last_rate * early_limit(m.far_field_measures);
      full = !(std::abs(m.held_flux) <= limit);
    }
    // the wet pores next to the re-solved nodes evaporate at new rates
    for (std::int64_t i : m.solved)
      for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1]; ++e) {
        const std::int64_t q = m.graph.adj[e];
        if (q < m.np && m.label[q] >= 0 && m.in_interface[q]) m.touch(q);
      }
  }
  if (full) {
    m.changed.clear();
    if (opt_.kelvin) {
      kelvin_values(m.u, m.kelvin_pc);
      m.solver->invalidate_rhs();
    }
    // the full solve tells how much of the held flux the wet pores take up (the rest goes to
    // the air): measured 0.5-0.75 (sd 0.13) over a drying at 5,000 particles, smoothed here.
    // Nothing is made up before the first measure: a guess of 0.6 overshot the rate by 7 % of
    // E0 in the first 2,000 jumps at 100,000 particles (0.026 without it)
    const bool measure = compensated && m.held_flux != 0;
    const double before = measure ? m.interface_rate() : 0.0;
    m.solver->solve(m.gas, m.u_bulk, m.u);
    if (measure) {
      const double share = std::clamp((m.interface_rate() - before) / m.held_flux, 0.0, 1.0);
      // the first measure stands alone: averaged with the 0 before it, it halved the make-up
      // over the next stretch
      m.far_field_share = m.far_field_measures > 0 ? 0.5 * m.far_field_share + 0.5 * share : share;
      ++m.far_field_measures;
    }
    m.held_flux = 0;
    m.jumps_since_solve = 0;
    m.rates_due = true;
  }
}

// Evaporation rate of every live cluster, kg/s: the fluxes from its wet pores that touch
// gas (theory.md §3.4). The live-cluster and interface lists are compacted as
// pores empty and clusters die.
void Drying::Impl::cluster_rates() {
  if (!lazy || rates_due) {  // lazy draining visits the live clusters only after a sweep
    std::size_t keep = 0;
    for (std::int64_t c : alive)
      if (clusters[c].alive && clusters[c].size > 0) alive[keep++] = c;
    alive.resize(keep);
  }
  if (rate.size() < clusters.size()) rate.resize(clusters.size(), 0.0);
  if (!incremental || rates_due) {
    sweep_rates();
    return;
  }
  rates_swept = false;
  for (std::int64_t q : touched) {
    touched_mark[q] = 0;
    if (label[q] < 0 || !in_interface[q]) continue;  // emptied since: its flux left with it
    const double f = interface_flux(q);
    const std::int64_t c = label[q];
    rate[c] += f - pore_rate[q];
    positive[c] += (f > 0) - (pore_rate[q] > 0);
    pore_rate[q] = f;
    mark_redrain(c);
  }
  touched.clear();
  // a count changes only where a rate does: with lazy draining those clusters are marked
  for (std::int64_t c : lazy ? redrain : alive)
    if (positive[c] == 0) rate[c] = 0.0;
}

// The rates from every interface pore (and, in incremental mode, the count of positive
// fluxes per cluster).
void Drying::Impl::sweep_rates() {
  for (std::int64_t c : alive) rate[c] = 0.0;
  const bool per_pore = !pore_rate.empty();
  std::size_t keep = 0;
  for (std::int64_t p : interface_list) {
    if (label[p] < 0) {
      in_interface[p] = 0;
      continue;
    }
    interface_list[keep++] = p;
    // u[p] is u* (with Kelvin, that of p's meniscus)
    const double f = graph.bulk_from_wet(p) * (u_bulk - u[p]);
    rate[label[p]] += f;
    if (per_pore) pore_rate[p] = f;
  }
  interface_list.resize(keep);
  keep = 0;
  for (const InterfaceEdge& e : interface_edges) {
    if (label[e.wet] < 0) continue;
    interface_edges[keep++] = e;
    const double f = e.g * (u[e.gas] - u[e.wet]);
    rate[label[e.wet]] += f;
    if (per_pore) pore_rate[e.wet] += f;
  }
  interface_edges.resize(keep);
  if (!incremental) return;
  if (positive.size() < clusters.size()) positive.resize(clusters.size(), 0);
  for (std::int64_t c : alive) positive[c] = 0;
  for (std::int64_t p : interface_list) positive[label[p]] += pore_rate[p] > 0;
  for (std::int64_t q : touched) touched_mark[q] = 0;
  touched.clear();
  rates_due = false;
  rates_swept = true;
  redrain_all = true;
}

// Viscous drainage (theory.md §5.5). The liquid cluster c evaporates flows through
// Poiseuille throats from its receding menisci to the others: at every other pore j
// sum_k g_jk (p_k - p_j) = e_j / rho (e_j its menisci's rate), and a receding meniscus d
// sits at its threshold, p_d = -T_d (thresholds carry the gravity head, so p is the
// piezometric level). A meniscus holds while p_j >= -T_j; a receding one supplies
// Q_d = e_d + rho sum_k g_dk (p_d - p_k) >= 0. The set of receding menisci that satisfies
// both (a linear complementarity problem with an M-matrix: one solution) is found from the
// inviscid entry pore `first` by adding the worst failing meniscus or dropping the most
// negative supply, one at a time. With vanishing flow it is {first} (the inviscid choice,
// bit for bit); where two menisci cannot each carry the flow alone they recede together.
// Appends (pore, supply in kg/s) of the receding menisci to `out`.
//
// Numerics: one factor per cluster and step, of the network held at `first` alone; each
// further receding meniscus s is a unit inflow lambda_s (its supply / rho) whose response
// A^-1 e_s comes from that factor, and the lambdas that put every s at its level solve a
// small dense system. The unknowns are w = p + T_first, the drops themselves, so that
// g (w_d - w_k) keeps its digits when g is huge and the drops tiny (mu -> 0).
void Drying::Impl::viscous_drainage(std::int64_t c, std::int64_t first, double rho, std::vector<Drain>& out) {
  const std::size_t out_begin = out.size();
  members_.assign(1, first);
  vindex_[first] = 0;
  for (std::size_t h = 0; h < members_.size(); ++h) {
    const std::int64_t x = members_[h];
    for (std::int64_t e = tstart[x]; e < tstart[x + 1]; ++e) {
      const std::int64_t y = tadj[e];
      if (label[y] == c && vindex_[y] < 0) {
        vindex_[y] = static_cast<std::int64_t>(members_.size());
        members_.push_back(y);
      }
    }
  }
  const std::int64_t n = static_cast<std::int64_t>(members_.size());
  auto evaporating = [&](std::int64_t x) { return in_interface[x] ? pore_rate[x] : 0.0; };
  const double base = threshold[first];
  Eigen::VectorXd w = Eigen::VectorXd::Zero(n);  // w = p + T_first, Pa; index 0 is `first`
  std::vector<std::int64_t> extra;               // receding besides first: member indices
  std::vector<double> supply;                    // kg/s of first, then of each extra
  if (n > 1) {
    // unknowns 1..n-1 (member k is unknown k - 1)
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(static_cast<std::size_t>(7 * n));
    Eigen::VectorXd b(n - 1);
    for (std::int64_t k = 1; k < n; ++k) {
      const std::int64_t x = members_[k];
      double diag = 0;
      for (std::int64_t e = tstart[x]; e < tstart[x + 1]; ++e) {
        const std::int64_t y = tadj[e];
        if (label[y] != c) continue;
        diag += thyd[e];
        if (vindex_[y] > 0) t.emplace_back(k - 1, vindex_[y] - 1, -thyd[e]);
      }
      t.emplace_back(k - 1, k - 1, diag);
      b[k - 1] = -evaporating(x) / rho;
    }
    Eigen::SparseMatrix<double> a(n - 1, n - 1);
    a.setFromTriplets(t.begin(), t.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
    auto solve = [&](const Eigen::VectorXd& rhs) {
      Eigen::VectorXd x;
      if (ldlt.info() == Eigen::Success) x = ldlt.solve(rhs);
      if (ldlt.info() != Eigen::Success || !x.allFinite())
        throw Error(fmt::format("the liquid flow in a cluster of {} pores could not be solved ([physics] viscosity)", n));
      return x;
    };
    const Eigen::VectorXd w0 = solve(b);
    std::vector<Eigen::VectorXd> response;  // A^-1 e_s per extra s
    Eigen::VectorXd lambda;
    const std::int64_t max_changes = 2 * n + 10;
    for (std::int64_t change = 0;; ++change) {
      const std::size_t m = extra.size();
      if (m > 0) {  // the inflows that hold every extra meniscus at its threshold
        Eigen::MatrixXd cap(m, m);
        Eigen::VectorXd rhs(m);
        for (std::size_t i = 0; i < m; ++i) {
          const std::int64_t ui = extra[i] - 1;
          rhs[i] = (base - threshold[members_[extra[i]]]) - w0[ui];
          for (std::size_t j = 0; j < m; ++j) cap(i, j) = response[j][ui];
        }
        lambda = cap.ldlt().solve(rhs);
      }
      w.tail(n - 1) = w0;
      for (std::size_t j = 0; j < m; ++j) w.tail(n - 1) += lambda[j] * response[j];
      // supplies: the extras' inflows, first's the rest of the cluster's rate
      supply.assign(m + 1, 0.0);
      double rest = rate[c];
      for (std::size_t j = 0; j < m; ++j) supply[j + 1] = rho * lambda[j], rest -= supply[j + 1];
      supply[0] = rest;
      std::size_t refill = 0;
      double most_negative = 0;
      for (std::size_t j = 0; j <= m; ++j)
        if (supply[j] < most_negative) most_negative = supply[j], refill = j;
      std::int64_t fail = -1;
      double worst = 0;
      if (!(most_negative < 0)) {
        for (std::int64_t k = 1; k < n; ++k) {
          const std::int64_t x = members_[k];
          if (!std::isfinite(threshold[x]) || !(-base + w[k] < -threshold[x])) continue;  // p_j < -T_j, as p is
          if (std::find(extra.begin(), extra.end(), k) != extra.end()) continue;
          const double by = -threshold[x] - (-base + w[k]);
          if (by > worst) worst = by, fail = k;
        }
      }
      if (most_negative < 0 && refill == 0) {
        // first itself would take liquid in: start again from the extra that supplies most
        std::size_t best = 0;
        for (std::size_t j = 1; j <= m; ++j)
          if (best == 0 || supply[j] > supply[best]) best = j;
        for (std::int64_t x : members_) vindex_[x] = -1;
        out.resize(out_begin);
        viscous_drainage(c, members_[extra[best - 1]], rho, out);
        return;
      }
      if (most_negative < 0) {
        extra.erase(extra.begin() + static_cast<std::ptrdiff_t>(refill - 1));
        response.erase(response.begin() + static_cast<std::ptrdiff_t>(refill - 1));
      } else if (fail >= 0) {
        extra.push_back(fail);
        Eigen::VectorXd unit = Eigen::VectorXd::Zero(n - 1);
        unit[fail - 1] = 1.0;
        response.push_back(solve(unit));
      } else {
        break;
      }
      if (change == max_changes)
        throw Error(fmt::format("the receding menisci of a cluster of {} pores were not found in {} changes "
                                "([physics] viscosity)",
                                n, max_changes));
    }
  }
  for (std::int64_t k = 0; k < n; ++k) {
    viscous_level[members_[k]] = -base + w[k];
    vindex_[members_[k]] = -1;
  }
  // one receding meniscus carries the cluster's rate exactly (the inviscid rate itself)
  if (extra.empty()) {
    out.push_back({first, rate[c]});
    return;
  }
  if (supply[0] > 0) out.push_back({first, supply[0]});
  for (std::size_t j = 0; j < extra.size(); ++j)
    if (supply[j + 1] > 0) out.push_back({members_[extra[j]], supply[j + 1]});
}

// Pore p has emptied: it turns to gas, its cluster splits where p held it together, and its
// wet neighbours gain a meniscus in the throat to p.
void Drying::Impl::empty_pore(std::int64_t p, bool track_changes) {
  std::int64_t c = label[p];
  if (incremental && in_interface[p]) {
    rate[c] -= pore_rate[p];
    positive[c] -= pore_rate[p] > 0;
    pore_rate[p] = 0.0;
  }
  label[p] = -1;
  in_interface[p] = 0;
  threshold[p] = kInf;
  gas[p] = 1;
  solver->set_gas(p);
  if (track_changes) changed.push_back(p);
  link_interface_to(p);
  relabel(c, p);
  for (std::int64_t e = tstart[p]; e < tstart[p + 1]; ++e) {
    std::int64_t q = tadj[e];
    if (label[q] >= 0) {
      lower_threshold(q, tpe[e]);
      add_interface(q);
    }
  }
}

// why a drying stops when no cluster drains: `waiting` live clusters without gas access or rate
static std::string nothing_drains(std::int64_t waiting) {
  return waiting ? fmt::format("{} liquid cluster(s) left, none evaporating (no gas access or zero rate)", waiting)
                 : "dry: every pore is empty";
}

bool Drying::step(JumpRecord& rec) {
  if (done()) return false;
  Impl& m = *impl_;
  update_vapour_field();
  m.cluster_rates();
  // heat: the evaporating menisci's temperatures during this step
  double menisci_mean = std::nan(""), menisci_min = std::nan("");
  if (opt_.heat && !m.interface_list.empty()) {
    double sum = 0;
    menisci_min = kInf;
    for (std::int64_t p : m.interface_list) sum += m.T[p], menisci_min = std::min(menisci_min, m.T[p]);
    menisci_mean = sum / static_cast<double>(m.interface_list.size());
  }
  std::vector<std::int64_t> emptied;
  double total_rate = 0;
  const double clock = time_;
  if (!(m.lazy ? drain_lazily(total_rate, emptied) : drain_every_cluster(total_rate, emptied))) return false;
  m.last_rate = total_rate;
  if (opt_.mode == SolverMode::compensated) {
    // the far field the local re-solves held would raise every rate by the share of the held
    // flux the wet pores take up: the drains keep the local rates and their clock, and the
    // drying runs faster than that clock by the same factor (the jumps come in the same order)
    // (at most the tolerance's worth: a rate that just fell, as a cluster died, is solved in
    // full at the next jump)
    const double bound = opt_.held_flux_tolerance * total_rate;
    const double speed = total_rate > 0 ? 1.0 + m.far_field_share * std::clamp(m.held_flux, -bound, bound) / total_rate
                                        : 1.0;
    drying_time_ += (time_ - clock) / speed;
    total_rate *= speed;
  } else {
    drying_time_ = time_;
  }
  std::sort(emptied.begin(), emptied.end());
  for (std::int64_t p : emptied) m.empty_pore(p, m.local_solves());
  if (liquid_total_.value() < 0) liquid_total_ = {};  // round-off at the very end
  ++m.jumps_since_solve;
  rec.step += 1;
  rec.time_s = drying_time_;
  rec.saturation = saturation();
  rec.evaporation_rate_kg_s = total_rate;
  rec.n_clusters = n_clusters();
  rec.emptied_pore = emptied.front();
  rec.n_emptied = static_cast<std::int64_t>(emptied.size());
  if (opt_.heat) {
    rec.meniscus_temperature_mean_K = menisci_mean;
    rec.meniscus_temperature_min_K = menisci_min;
  }
  return true;
}

// Every evaporating cluster drains through its entry pore; the first to empty sets dt (with
// viscosity, through every receding meniscus at its share of the rate). False: nothing
// drains (stop_reason_ says why).
bool Drying::drain_every_cluster(double& total_rate, std::vector<std::int64_t>& emptied) {
  Impl& m = *impl_;
  const double rho = opt_.liquid_density_kg_m3;
  double dt = kInf;
  struct Draining {
    std::int64_t cluster, pore;
    double rate;  // kg/s
    bool operator<(const Draining& o) const { return std::tie(cluster, pore) < std::tie(o.cluster, o.pore); }
  };
  std::vector<Draining> active;
  std::vector<Impl::Drain> drains;
  std::int64_t waiting = 0;
  auto collect = [&] {
    for (std::int64_t c : m.alive) {
      std::int64_t e = m.entry_pore(c);
      if (e < 0 || !(m.rate[c] > 0)) {
        ++waiting;
        continue;
      }
      drains.clear();
      if (opt_.viscosity) m.viscous_drainage(c, e, rho, drains);
      else drains.push_back({e, m.rate[c]});
      for (auto [p, r] : drains) {
        active.push_back({c, p, r});
        dt = std::min(dt, rho * liquid_[p] / r);
      }
    }
  };
  collect();
  if (active.empty() && !m.rates_swept) {  // the end of the drying is decided on swept rates
    m.sweep_rates();
    waiting = 0;
    collect();
  }
  std::sort(active.begin(), active.end());
  if (active.empty()) {
    stop_reason_ = nothing_drains(waiting);
    return false;
  }
  for (std::size_t k = 0; k < active.size(); ++k)
    if (k == 0 || active[k].cluster != active[k - 1].cluster) total_rate += m.rate[active[k].cluster];
  for (auto [c, e, r] : active) {
    double tc = rho * liquid_[e] / r;
    double dv = tc <= dt * (1 + 1e-12) ? liquid_[e] : r * dt / rho;
    evaporated_.add(rho * dv);
    liquid_total_.add(-dv);
    if (dv == liquid_[e]) {
      liquid_[e] = 0.0;
      emptied.push_back(e);
    } else {
      liquid_[e] -= dv;
      if (!opt_.viscosity) m.clusters[c].partial = e;
    }
  }
  time_ += dt;
  return true;
}

// Cluster c's drain written into its pore up to now.
void Drying::settle(std::int64_t c) {
  Impl::EntryDrain& d = impl_->entry_drain[c];
  if (d.pore < 0) return;
  liquid_[d.pore] = d.left(liquid_[d.pore], time_, opt_.liquid_density_kg_m3);
  d.since = time_;
}

// The liquid as it is now. With lazy draining the drains' volumes so far come out of a copy:
// reading leaves the run's own arithmetic as it was, so a run with snapshots dries as without.
const std::vector<double>& Drying::liquid_volume() const {
  const Impl& m = *impl_;
  if (!m.lazy) return liquid_;
  liquid_now_ = liquid_;
  const double rho = opt_.liquid_density_kg_m3;
  for (const auto* list : {&m.alive, &m.redrain})
    for (std::int64_t c : *list) {
      const Impl::EntryDrain& d = m.entry_drain[c];
      if (d.pore >= 0) liquid_now_[d.pore] = d.left(liquid_[d.pore], time_, rho);
    }
  return liquid_now_;
}

void Drying::stop_draining(std::int64_t c) {
  Impl& m = *impl_;
  settle(c);
  Impl::EntryDrain& d = m.entry_drain[c];
  if (d.pore < 0) return;
  m.draining_rate.add(-d.rate);
  d.pore = -1;
  d.rate = 0;
  ++d.stamp;
}

// Cluster c starts to drain its entry pore now, at its rate, if it has both.
void Drying::start_draining(std::int64_t c) {
  Impl& m = *impl_;
  if (!m.clusters[c].alive || m.clusters[c].size == 0) return;
  const std::int64_t e = m.entry_pore(c);
  if (e < 0 || !(m.rate[c] > 0)) return;
  m.clusters[c].partial = e;  // its entry pore until it is empty
  Impl::EntryDrain& d = m.entry_drain[c];
  d = {e, m.rate[c], time_, d.stamp + 1};
  m.draining_rate.add(d.rate);
  const double t = opt_.liquid_density_kg_m3 * liquid_[e] / d.rate;
  const double hi = time_ + t, z = hi - time_;  // Knuth's two-sum: hi + lo = time_ + t exactly
  const double lo = (time_ - (hi - z)) + (t - z);
  m.emptying.push({hi, lo, c, d.stamp});
}

// The clusters marked since the last jump drain anew (all of them after a sweep of the rates).
void Drying::redrain_clusters() {
  Impl& m = *impl_;
  for (std::int64_t c : m.redrain) stop_draining(c);
  if (m.redrain_all) {
    for (std::int64_t c : m.alive) stop_draining(c);
    m.emptying = {};
    m.draining_rate = {};  // afresh, not carried through millions of changes
    for (std::int64_t c : m.alive) start_draining(c);
    m.redrain_all = false;
  } else {
    for (std::int64_t c : m.redrain) start_draining(c);
  }
  for (std::int64_t c : m.redrain) m.redrain_mark[c] = 0;
  m.redrain.clear();
}

// Lazy draining: the next pore to empty is the heap's first (with any that empty within 1e-12
// of its time); the others drain on, to be settled when their drain ends.
bool Drying::drain_lazily(double& total_rate, std::vector<std::int64_t>& emptied) {
  Impl& m = *impl_;
  const double rho = opt_.liquid_density_kg_m3;
  auto first_valid = [&]() -> const Impl::Emptying* {
    while (!m.emptying.empty()) {
      const Impl::Emptying& t = m.emptying.top();
      if (t.stamp == m.entry_drain[t.cluster].stamp && m.entry_drain[t.cluster].pore >= 0) return &t;
      m.emptying.pop();
    }
    return nullptr;
  };
  redrain_clusters();
  if (!first_valid() && !m.rates_swept) {  // the end of the drying is decided on swept rates
    m.sweep_rates();
    redrain_clusters();
  }
  const Impl::Emptying* first = first_valid();
  if (!first) {  // no cluster drains: every live one waits
    stop_reason_ = nothing_drains(m.live_clusters);
    return false;
  }
  const double dt = std::max(0.0, (first->t_hi - time_) + first->t_lo);
  const double t_next = time_ + dt;
  const double step = t_next - time_;  // exact: the drains settle by differences of these times
  total_rate = m.draining_rate.value();
  NeumaierSum out, emptied_rate;  // m^3 out of the pores in this jump; kg/s of the emptied
  while (const Impl::Emptying* t = first_valid()) {
    if (!((t->t_hi - time_) + t->t_lo <= dt * (1 + 1e-12))) break;
    const std::int64_t c = t->cluster;
    m.emptying.pop();
    Impl::EntryDrain& d = m.entry_drain[c];
    // what was left at the start of this jump goes whole
    out.add(d.left(liquid_[d.pore], time_, rho));
    emptied_rate.add(d.rate);
    liquid_[d.pore] = 0.0;
    emptied.push_back(d.pore);
    m.draining_rate.add(-d.rate);
    d.pore = -1;
    d.rate = 0;
    ++d.stamp;
    m.mark_redrain(c);
  }
  out.add((total_rate - emptied_rate.value()) * step / rho);
  evaporated_.add(rho * out.value());
  liquid_total_.add(-out.value());
  time_ = t_next;
  return true;
}

}  // namespace poredry
