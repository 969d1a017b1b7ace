#include "poredry/drying.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <fmt/format.h>

#include "poredry/error.hpp"
#include "vapour_solver.hpp"

namespace poredry {

// The boundary-layer grid: 2e7 nodes is about 6 GiB of factor; a finer grid is a mistake
// in cell_size_m or in the box, not a model choice.
constexpr double kMaxBoundaryLayerNodes = 2e7;

constexpr double kBuckLowestTemperature_K = 233.15;

double default_cell_size_m(const Network& net) {
  double sum = 0;
  for (double l : net.throat_length) sum += l;
  return net.n_throats() ? 2.0 * sum / net.n_throats() : std::cbrt(net.void_volume / std::max<std::size_t>(net.n_pores(), 1));
}

double water_saturation_pressure(double T) {
  // Buck (1996) over liquid water: 2338.4 Pa at 20 C, 101.31 kPa at 100 C
  double c = T - 273.15;
  return 611.21 * std::exp((18.678 - c / 234.5) * (c / (257.14 + c)));
}

double water_boiling_temperature(double P) {
  double lo = kBuckLowestTemperature_K, hi = 700.0;
  for (int i = 0; i < 200; ++i) {
    double m = 0.5 * (lo + hi);
    (water_saturation_pressure(m) < P ? lo : hi) = m;
  }
  return 0.5 * (lo + hi);
}

double DryingOptions::saturation_pressure() const {
  return vapour_pressure_Pa > 0 ? vapour_pressure_Pa : water_saturation_pressure(temperature_K);
}

void DryingOptions::validate() const {
  auto positive = [](double v, const char* key, const char* unit) {
    if (!(v > 0) || !std::isfinite(v))
      throw Error(fmt::format("{} = {}: must be a positive number ({})", key, v, unit));
  };
  positive(temperature_K, "[environment] temperature_K", "K");
  positive(pressure_Pa, "[environment] pressure_Pa", "Pa");
  positive(surface_tension_N_m, "[liquid] surface_tension_N_m", "N/m");
  positive(liquid_density_kg_m3, "[liquid] density_kg_m3", "kg/m^3");
  positive(diffusivity_m2_s, "[vapour] diffusivity_m2_s", "m^2/s; water vapour in air is 2.5e-5");
  positive(boundary_layer_thickness_m, "[boundary_layer] thickness_m", "m");
  if (boundary_layer_cell_size_m < 0)
    throw Error(fmt::format("[boundary_layer] cell_size_m = {}: must be positive (or left out for the default)",
                            boundary_layer_cell_size_m));
  if (!(relative_humidity >= 0 && relative_humidity < 1))
    throw Error(fmt::format("[environment] relative_humidity = {}: must be in [0, 1) (a fraction, not percent; "
                            "at 1 nothing evaporates)",
                            relative_humidity));
  if (!(vapour_pressure_Pa >= 0) || !std::isfinite(vapour_pressure_Pa))
    throw Error(fmt::format("[liquid] vapour_pressure_Pa = {}: must be positive", vapour_pressure_Pa));
  // Buck's formula is fitted over liquid water from -40 C up; below, p_v* is an extrapolation
  if (vapour_pressure_Pa == 0 && temperature_K < kBuckLowestTemperature_K)
    throw Error(fmt::format("[environment] temperature_K = {}: water's saturation pressure (Buck 1996, over liquid) "
                            "holds from {} K (-40 C) up; give [liquid] vapour_pressure_Pa for a colder liquid",
                            temperature_K, kBuckLowestTemperature_K));
  double pv = saturation_pressure();
  if (!(pv < pressure_Pa)) {
    if (vapour_pressure_Pa > 0)
      throw Error(fmt::format("[liquid] vapour_pressure_Pa = {} is not below [environment] pressure_Pa = {}: the liquid "
                              "boils; lower the vapour pressure or raise the pressure",
                              vapour_pressure_Pa, pressure_Pa));
    const double tb = water_boiling_temperature(pressure_Pa);
    throw Error(fmt::format("[environment] temperature_K = {}: water boils {} under pressure_Pa = {} "
                            "(p_v* = {:.0f} Pa >= P); choose a temperature below boiling or a higher pressure",
                            temperature_K,
                            tb <= kBuckLowestTemperature_K + 1e-6 ? fmt::format("below {} K", kBuckLowestTemperature_K)
                                                                  : fmt::format("at {:.2f} K", tb),
                            pressure_Pa, pv));
  }
  if (gravity && !(gravity_m_s2 >= 0 && std::isfinite(gravity_m_s2)))
    throw Error(fmt::format("[physics] gravity_m_s2 = {}: must be a finite number >= 0 (it acts along -z)", gravity_m_s2));
  if (jumps_per_solve < 1) throw Error(fmt::format("[solver] jumps_per_solve = {}: must be >= 1", jumps_per_solve));
  if (mode == SolverMode::local && (local_hops < 1 || full_solve_every < 1))
    throw Error(fmt::format("[solver] local_hops = {} and full_solve_every = {}: both must be >= 1", local_hops,
                            full_solve_every));
  if (jumps_per_solve > 1 && mode != SolverMode::batched)
    throw Error(fmt::format("[solver] jumps_per_solve = {} needs mode = \"batched\" (exact and reference solve at "
                            "every jump)",
                            jumps_per_solve));
}

// ---------------------------------------------------------------------------------------
struct Drying::Impl {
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

  // Local mode: re-solve the gas nodes within `hops` of the changed pores, holding every
  // other node at its value (a Dirichlet ring around the neighbourhood).
  void local_solve(int hops) {
    if (local_index.size() != static_cast<std::size_t>(graph.n)) local_index.assign(graph.n, -1);
    std::vector<std::int64_t> nodes, frontier;
    for (auto p : changed)
      if (gas[p] && local_index[p] < 0) {
        local_index[p] = static_cast<std::int64_t>(nodes.size());
        nodes.push_back(p);
        frontier.push_back(p);
      }
    for (int h = 0; h < hops && !frontier.empty(); ++h) {
      std::vector<std::int64_t> next;
      for (auto i : frontier)
        for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
          const std::int64_t j = graph.adj[e];
          if (gas[j] && local_index[j] < 0) {
            local_index[j] = static_cast<std::int64_t>(nodes.size());
            nodes.push_back(j);
            next.push_back(j);
          }
        }
      frontier.swap(next);
    }
    const std::int64_t k = static_cast<std::int64_t>(nodes.size());
    // the ring is held at its values: the change of an emptied pore, which decays only
    // like 1/r in 3-D, is cut off there until the next full solve (measured in
    // benchmarks/tradeoff.py; a ring that follows the inner change by the 1/r ratio was
    // tried and is less accurate)
    std::vector<Eigen::Triplet<double>> t;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(k);
    for (std::int64_t r = 0; r < k; ++r) {
      const std::int64_t i = nodes[r];
      double diag = graph.bulk[i];
      b[r] += graph.bulk[i] * u_bulk;
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const std::int64_t j = graph.adj[e];
        if (local_index[j] >= 0) {
          diag += graph.g[e];
          t.emplace_back(r, local_index[j], -graph.g[e]);
        } else {  // held: wet (u*), or gas outside the neighbourhood
          diag += graph.g[e];
          b[r] += graph.g[e] * u[j];
        }
      }
      t.emplace_back(r, r, diag);
    }
    Eigen::SparseMatrix<double> a(k, k);
    a.setFromTriplets(t.begin(), t.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
    if (ldlt.info() != Eigen::Success) throw Error("vapour system: the local factorisation failed");
    Eigen::VectorXd x = ldlt.solve(b);
    for (std::int64_t r = 0; r < k; ++r) {
      u[nodes[r]] = x[r];
      local_index[nodes[r]] = -1;
    }
  }
  double top_area = 0;
  std::unique_ptr<drying::VapourSolver> solver;

  void lower_threshold(std::int64_t p, double pe) {
    if (pe < threshold[p]) {
      threshold[p] = pe;
      clusters[label[p]].heap.emplace(pe, p);
    }
  }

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

  // Cluster c lost pore p: split it into its connected parts by a lockstep search from
  // p's wet neighbours, which stops as soon as one search is left running (the big part
  // keeps the label; only the smaller parts are visited).
  void relabel(std::int64_t c, std::int64_t p) {
    std::vector<std::int64_t> seeds;
    for (std::int64_t e = tstart[p]; e < tstart[p + 1]; ++e) {
      std::int64_t q = tadj[e];
      if (label[q] == c && std::find(seeds.begin(), seeds.end(), q) == seeds.end()) seeds.push_back(q);
    }
    clusters[c].size -= 1;
    if (clusters[c].partial == p) clusters[c].partial = -1;
    if (seeds.empty()) {
      if (clusters[c].size == 0) clusters[c] = Cluster{};
      return;
    }
    if (seeds.size() == 1) return;
    const std::size_t k = seeds.size();
    std::vector<std::size_t> parent(k);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](std::size_t a) {
      while (parent[a] != a) a = parent[a] = parent[parent[a]];
      return a;
    };
    std::vector<std::vector<std::int64_t>> frontier(k), members(k);
    visited_.clear();
    for (std::size_t s = 0; s < k; ++s) {
      frontier[s].push_back(seeds[s]);
      members[s].push_back(seeds[s]);
      mark_[seeds[s]] = static_cast<std::int64_t>(s);
      visited_.push_back(seeds[s]);
    }
    std::vector<std::size_t> head(k, 0);
    for (;;) {
      std::size_t running = 0;
      for (std::size_t s = 0; s < k; ++s)
        if (find(s) == s && head[s] < frontier[s].size()) ++running;
      if (running <= 1) break;
      for (std::size_t s = 0; s < k; ++s) {
        if (find(s) != s || head[s] >= frontier[s].size()) continue;
        std::int64_t x = frontier[s][head[s]++];
        for (std::int64_t e = tstart[x]; e < tstart[x + 1]; ++e) {
          std::int64_t y = tadj[e];
          if (label[y] != c) continue;
          const std::size_t me = find(s);  // s may have been merged during this sweep
          if (mark_[y] < 0) {
            mark_[y] = static_cast<std::int64_t>(me);
            visited_.push_back(y);
            frontier[me].push_back(y);
            members[me].push_back(y);
          } else {
            std::size_t a = me, b = find(static_cast<std::size_t>(mark_[y]));
            if (a != b) {  // the searches met: one part; merge the smaller into the larger
              if (members[a].size() < members[b].size()) std::swap(a, b);
              parent[b] = a;
              members[a].insert(members[a].end(), members[b].begin(), members[b].end());
              std::vector<std::int64_t> rest(frontier[b].begin() + static_cast<std::ptrdiff_t>(head[b]), frontier[b].end());
              frontier[a].insert(frontier[a].end(), rest.begin(), rest.end());
              members[b].clear();
              frontier[b].clear();
              head[b] = 0;
            }
          }
        }
      }
    }
    // finished searches are complete parts; the one still running (or, if none, the
    // largest) keeps label c
    std::size_t keep = k;
    for (std::size_t s = 0; s < k; ++s)
      if (find(s) == s && head[s] < frontier[s].size()) keep = s;
    if (keep == k) {
      std::size_t best = 0;
      for (std::size_t s = 0; s < k; ++s)
        if (find(s) == s && members[s].size() > best) best = members[s].size(), keep = s;
    }
    for (std::size_t s = 0; s < k; ++s) {
      if (find(s) != s || s == keep) continue;
      std::int64_t nc = static_cast<std::int64_t>(clusters.size());
      clusters.emplace_back();
      alive.push_back(nc);
      Cluster& cl = clusters.back();
      cl.alive = true;
      cl.size = static_cast<std::int64_t>(members[s].size());
      for (auto q : members[s]) {
        label[q] = nc;
        if (clusters[c].partial == q) {
          cl.partial = q;
          clusters[c].partial = -1;
        }
        if (std::isfinite(threshold[q])) cl.heap.emplace(threshold[q], q);
      }
      clusters[c].size -= cl.size;
    }
    for (auto q : visited_) mark_[q] = -1;
  }
  // wet pores that touch gas (vapour neighbours or the bulk): the only ones that evaporate
  std::vector<std::int64_t> interface_list;
  std::vector<std::uint8_t> in_interface;
  std::vector<std::int64_t> alive;  // ids of live clusters (compacted as they die)
  std::vector<double> rate;         // per cluster id, kg/s
  void add_interface(std::int64_t p) {
    if (!in_interface[p]) {
      in_interface[p] = 1;
      interface_list.push_back(p);
    }
  }
  std::vector<std::int64_t> mark_;
  std::vector<std::int64_t> visited_;
};


namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}

Drying::Drying(const Network& net, const DryingOptions& opt) : net_(net), opt_(opt), impl_(std::make_unique<Impl>()) {
  opt_.validate();
  Impl& m = *impl_;
  const std::int64_t np = static_cast<std::int64_t>(net.n_pores());
  if (np == 0) throw Error("the network has no pores: nothing to dry");
  if (opt_.auto_physics) {
    SceneAnalysis a = analyse_scene(net, opt_);
    opt_.kelvin = a.kelvin_matters();
    opt_.gravity = a.gravity_matters();
  }
  m.np = np;
  const double P = opt_.pressure_Pa, T = opt_.temperature_K;
  const double pstar = opt_.saturation_pressure(), pinf = opt_.bulk_vapour_pressure();
  // conductance factor: flux = c * A / L * (u_j - u_i), kg/s
  m.c = opt_.diffusivity_m2_s * P * opt_.molar_mass_kg_kmol / (opt_.gas_constant_J_kmol_K * T);
  // u is measured from the bulk air's value, so that its resolution is that of the driving
  // difference u* - u_inf, not of ln P: in humid air (RH 0.999) the difference is 1e-5 of
  // ln P and an absolute u would keep only half the digits of every flux
  m.u_bulk = 0.0;
  m.u_star = opt_.vapour_u(pstar);  // linear Fick's u = -(p_v - p_inf) / P gives the same conductances

  // open throats carry liquid and vapour; closed ones (zero area or radius) neither
  std::vector<std::vector<std::pair<std::int64_t, std::size_t>>> nb(np);
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    if (!(net.throat_area[t] > 0) || !std::isfinite(net.throat_entry_pressure[t])) continue;
    auto [a, b] = net.throat_conns[t];
    nb[a].push_back({b, t});
    nb[b].push_back({a, t});
  }
  m.tstart.assign(np + 1, 0);
  for (std::int64_t p = 0; p < np; ++p) m.tstart[p + 1] = m.tstart[p] + static_cast<std::int64_t>(nb[p].size());
  m.tadj.resize(m.tstart[np]);
  m.tpe.resize(m.tstart[np]);
  m.surface_pe.assign(np, kInf);
  // gravity: a meniscus at height z holds while -p_l(z) < P_e with p_l(z) = p_l,top - rho g
  // (z - z_top) in a hydrostatic cluster, so the throat that fails first is the one of least
  // P_e + rho g (z_top - z): the thresholds carry the head below the top face (throat height:
  // the mean of its pores' centres); the surface menisci sit at z_top, head 0
  m.rho_g = opt_.gravity ? opt_.liquid_density_kg_m3 * opt_.gravity_m_s2 : 0.0;
  m.z_top = net.box_hi[2];
  for (std::int64_t p = 0; p < np; ++p) {
    for (std::size_t k = 0; k < nb[p].size(); ++k) {
      const std::int64_t q = nb[p][k].first;
      m.tadj[m.tstart[p] + k] = q;
      const double z = 0.5 * (net.pore_centre[p][2] + net.pore_centre[q][2]);
      m.tpe[m.tstart[p] + k] = net.throat_entry_pressure[nb[p][k].second] + m.rho_g * (m.z_top - z);
    }
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) m.surface_pe[p] = net.pore_surface_entry_pressure[p];
  }

  // ---- vapour graph: pores, then boundary-layer nodes ------------------------------------
  std::vector<std::vector<std::pair<std::int64_t, double>>> vg(np);
  std::vector<double> bulk(np, 0.0);
  for (std::int64_t p = 0; p < np; ++p)
    for (auto [q, t] : nb[p]) vg[p].push_back({q, m.c * net.throat_area[t] / net.throat_length[t]});
  const double lx = net.box_hi[0] - net.box_lo[0], ly = net.box_hi[1] - net.box_lo[1];
  m.top_area = lx * ly;
  const double s_bl = opt_.boundary_layer_thickness_m;
  if (opt_.boundary_layer == BoundaryLayerModel::column) {
    // one resistance per surface pore: centre -> open face -> through the layer
    for (std::int64_t p = 0; p < np; ++p)
      if (std::isfinite(m.surface_pe[p]))
        bulk[p] = m.c * net.pore_surface_area[p] / (net.pore_surface_distance[p] + s_bl);
  } else {
    // grid: square columns of side h over the top face, layers of thickness h near the
    // surface growing geometrically (ratio <= 1.2) when the layer is thick
    double h = opt_.boundary_layer_cell_size_m;
    if (!(h > 0)) h = opt_.boundary_layer_cell_size_m = default_cell_size_m(net);
    // the grid is the one allocation a config value sizes: bound it before allocating
    const double cols_x = std::max(1.0, std::round(lx / h)), cols_y = std::max(1.0, std::round(ly / h));
    const double layers = std::min(60.0, std::max(1.0, std::round(s_bl / std::sqrt(lx / cols_x * ly / cols_y))));
    if (!(cols_x * cols_y * layers <= kMaxBoundaryLayerNodes))
      throw Error(fmt::format("[boundary_layer] the grid over the {:.4g} x {:.4g} m top face would have {:.4g} x {:.4g} "
                              "columns x {:.0f} layers = {:.4g} nodes, more than the limit {:.0e}: raise cell_size_m "
                              "(now {:.4g} m) or use model = \"column\"",
                              lx, ly, cols_x, cols_y, layers, cols_x * cols_y * layers, kMaxBoundaryLayerNodes, h));
    const std::int64_t nx = static_cast<std::int64_t>(cols_x);
    const std::int64_t ny = static_cast<std::int64_t>(cols_y);
    const double hx = lx / nx, hy = ly / ny;
    const double hz = std::sqrt(hx * hy);
    std::vector<double> dz;
    if (s_bl <= 60 * hz) {
      std::int64_t nz = std::max<std::int64_t>(1, std::llround(s_bl / hz));
      dz.assign(nz, s_bl / nz);
    } else {  // 60 layers, the first ones of about hz, growing geometrically
      const int nz = 60;
      double lo = 1.0, hi = 2.0;
      for (int it = 0; it < 200; ++it) {
        double r = 0.5 * (lo + hi);
        ((std::pow(r, nz) - 1) / (r - 1) * hz < s_bl ? lo : hi) = r;
      }
      double r = 0.5 * (lo + hi), z0 = s_bl * (r - 1) / (std::pow(r, nz) - 1);
      for (int k = 0; k < nz; ++k) dz.push_back(z0 * std::pow(r, k));
    }
    const std::int64_t nz = static_cast<std::int64_t>(dz.size());
    const std::int64_t nb_nodes = nx * ny * nz;
    n_bl_ = nb_nodes;
    vg.resize(np + nb_nodes);
    bulk.resize(np + nb_nodes, 0.0);
    auto node = [&](std::int64_t i, std::int64_t j, std::int64_t k) { return np + (k * ny + j) * nx + i; };
    auto link = [&](std::int64_t a, std::int64_t b, double g) {
      vg[a].push_back({b, g});
      vg[b].push_back({a, g});
    };
    for (std::int64_t k = 0; k < nz; ++k)
      for (std::int64_t j = 0; j < ny; ++j)
        for (std::int64_t i = 0; i < nx; ++i) {
          std::int64_t a = node(i, j, k);
          if (i + 1 < nx) link(a, node(i + 1, j, k), m.c * hy * dz[k] / hx);
          if (j + 1 < ny) link(a, node(i, j + 1, k), m.c * hx * dz[k] / hy);
          if (k + 1 < nz) link(a, node(i, j, k + 1), m.c * hx * hy / (0.5 * (dz[k] + dz[k + 1])));
          if (k + 1 == nz) bulk[a] = m.c * hx * hy / (0.5 * dz[k]);
        }
    // A surface pore feeds the bottom layer over its open face, taken as a square of its
    // open area centred under the pore: each column it covers gets the share it covers, so
    // the wet rate does not depend on how the grid cuts the surface.
    for (std::int64_t p = 0; p < np; ++p) {
      if (!std::isfinite(m.surface_pe[p])) continue;
      const auto& x = net.pore_centre[p];
      const double area = net.pore_surface_area[p], half = 0.5 * std::sqrt(area);
      const double g_total = m.c * area / (net.pore_surface_distance[p] + 0.5 * dz[0]);
      double x0 = std::clamp(x[0] - half, net.box_lo[0], net.box_hi[0] - 2 * half);
      double y0 = std::clamp(x[1] - half, net.box_lo[1], net.box_hi[1] - 2 * half);
      double x1 = std::min(x0 + 2 * half, net.box_hi[0]), y1 = std::min(y0 + 2 * half, net.box_hi[1]);
      x0 = std::max(x0, net.box_lo[0]);
      y0 = std::max(y0, net.box_lo[1]);
      const double covered = (x1 - x0) * (y1 - y0);
      auto col = [&](double v, double lo, double hcell, std::int64_t ncell) {
        return std::clamp<std::int64_t>(static_cast<std::int64_t>((v - lo) / hcell), 0, ncell - 1);
      };
      for (std::int64_t j = col(y0, net.box_lo[1], hy, ny); j <= col(y1, net.box_lo[1], hy, ny); ++j)
        for (std::int64_t i = col(x0, net.box_lo[0], hx, nx); i <= col(x1, net.box_lo[0], hx, nx); ++i) {
          double ox = std::min(x1, net.box_lo[0] + (i + 1) * hx) - std::max(x0, net.box_lo[0] + i * hx);
          double oy = std::min(y1, net.box_lo[1] + (j + 1) * hy) - std::max(y0, net.box_lo[1] + j * hy);
          if (ox > 0 && oy > 0) link(p, node(i, j, 0), g_total * ox * oy / covered);
        }
    }
  }
  const std::int64_t n = np + n_bl_;
  m.graph.n = n;
  m.graph.start.assign(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) m.graph.start[i + 1] = m.graph.start[i] + static_cast<std::int64_t>(vg[i].size());
  for (std::int64_t i = 0; i < n; ++i)
    for (auto [j, g] : vg[i]) {
      m.graph.adj.push_back(j);
      m.graph.g.push_back(g);
    }
  m.graph.bulk = bulk;

  // ---- initial state: saturated, every pore wet ------------------------------------------
  liquid_ = net.pore_volume;
  for (double v : liquid_) initial_mass_ += v * opt_.liquid_density_kg_m3;
  m.gas.assign(n, 0);
  for (std::int64_t i = np; i < n; ++i) m.gas[i] = 1;
  m.u.assign(n, m.u_star);
  for (std::int64_t i = np; i < n; ++i) m.u[i] = m.u_bulk;
  rebuild_clusters();
  for (double v : liquid_) liquid_total_ += v;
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
  else
    m.solver = drying::make_rowadd_solver(m.graph, m.gas);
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
      // only the pore a cluster drains is ever partly empty
      if (liquid_[x] < net_.pore_volume[x]) m.clusters[c].partial = x;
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
  return {time_, evaporated_.sum, evaporated_.compensation, liquid_total_, m.jumps_since_solve, liquid_, m.u, m.gas, m.changed};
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
  double total = 0;
  for (std::int64_t p = 0; p < m.np; ++p) {
    total += st.liquid_volume[p];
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
  if (!(std::abs(st.liquid_total_m3 - total) <= 1e-9 * net_.void_volume))
    throw Error(fmt::format("checkpoint: liquid_total_m3 = {} but the pores hold {} m^3", st.liquid_total_m3, total));
  if (!(st.time_s >= 0 && std::isfinite(st.time_s) && st.evaporated_kg >= 0 && std::isfinite(st.evaporated_kg) &&
        std::isfinite(st.evaporated_compensation_kg)))
    throw Error(fmt::format("checkpoint: time {} s, evaporated {} kg: must be finite and >= 0", st.time_s,
                            st.evaporated_kg));
  liquid_ = st.liquid_volume;
  m.u = st.u;
  m.gas = st.gas;
  time_ = st.time_s;
  evaporated_ = {st.evaporated_kg, st.evaporated_compensation_kg};
  liquid_total_ = st.liquid_total_m3;
  m.jumps_since_solve = st.jumps_since_solve;
  m.changed = st.changed;
  stop_reason_.clear();
  seal_gas_pockets();
  rebuild_clusters();
  make_solver();  // a fresh factorisation of the gas region as it is now: the same field to round-off
}

double Drying::saturation() const {
  return net_.void_volume > 0 ? std::max(0.0, liquid_total_) / net_.void_volume : 0.0;
}

double Drying::liquid_mass() const {
  // summed afresh: the mass balance compares it with the evaporated mass
  NeumaierSum l;
  for (double v : liquid_) l.add(v);
  return l.value() * opt_.liquid_density_kg_m3;
}

std::int64_t Drying::n_clusters() const {
  std::int64_t k = 0;
  for (auto c : impl_->alive) k += impl_->clusters[c].alive && impl_->clusters[c].size > 0;
  return k;
}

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
  }
  return p;
}

std::vector<double> Drying::pore_pressures() const {
  std::vector<double> p = liquid_pressures();
  for (std::size_t i = 0; i < p.size(); ++i) {
    double s = net_.pore_volume[i] > 0 ? liquid_[i] / net_.pore_volume[i] : 1.0;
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

double Drying::free_surface_rate() const {
  return impl_->top_area * impl_->c / opt_.boundary_layer_thickness_m * (impl_->u_bulk - impl_->u_star);
}

VapourProblem Drying::vapour_problem() const {
  const Impl& m = *impl_;
  // The run's field was solved before the last Haines jump (the next step solves again, and
  // the batched and local modes reuse it for several jumps); the problem of the current state
  // is solved afresh here, on a copy, so that the run goes on exactly as without a snapshot.
  std::vector<double> u = m.u;
  if (opt_.kelvin) {
    std::vector<double> pc;
    kelvin_values(u, pc);
  }
  drying::make_reference_solver(m.graph, m.gas)->solve(m.gas, m.u_bulk, u);
  VapourProblem vp;
  for (std::int64_t i = 0; i < m.graph.n; ++i)
    for (std::int64_t e = m.graph.start[i]; e < m.graph.start[i + 1]; ++e)
      if (m.graph.adj[e] > i) {
        vp.conns.push_back({i, m.graph.adj[e]});
        vp.conductance.push_back(m.graph.g[e]);
      }
  for (std::int64_t i = 0; i < m.graph.n; ++i) {
    vp.pv.push_back(opt_.vapour_pv(u[i]));
    vp.dirichlet.push_back(m.gas[i] ? 0 : 1);
  }
  vp.bulk_conductance.assign(m.graph.bulk.begin(), m.graph.bulk.begin() + m.graph.n);
  vp.bulk_pv_Pa = opt_.bulk_vapour_pressure();
  vp.pressure_Pa = opt_.pressure_Pa;
  vp.stefan = opt_.stefan;
  return vp;
}

bool Drying::step(JumpRecord& rec) {
  if (done()) return false;
  Impl& m = *impl_;
  const double rho = opt_.liquid_density_kg_m3;
  const int batch = opt_.mode == SolverMode::batched ? opt_.jumps_per_solve
                    : opt_.mode == SolverMode::local  ? opt_.full_solve_every
                                                      : 1;
  if (opt_.mode == SolverMode::local && m.jumps_since_solve < batch && !m.changed.empty()) {
    if (opt_.kelvin) kelvin_values(m.u, m.kelvin_pc);
    m.local_solve(opt_.local_hops);
    m.changed.clear();
  }
  if (m.jumps_since_solve >= batch) {
    m.changed.clear();
    if (opt_.kelvin) {
      kelvin_values(m.u, m.kelvin_pc);
      m.solver->invalidate_rhs();
    }
    m.solver->solve(m.gas, m.u_bulk, m.u);
    m.jumps_since_solve = 0;
  }
  // evaporation from every wet pore that touches gas; each cluster drains through its entry pore
  std::size_t keep = 0;  // compact the lists as pores empty and clusters die
  for (std::int64_t c : m.alive)
    if (m.clusters[c].alive && m.clusters[c].size > 0) m.alive[keep++] = c;
  m.alive.resize(keep);
  if (m.rate.size() < m.clusters.size()) m.rate.resize(m.clusters.size(), 0.0);
  for (std::int64_t c : m.alive) m.rate[c] = 0.0;
  keep = 0;
  for (std::int64_t p : m.interface_list) {
    if (m.label[p] < 0) {
      m.in_interface[p] = 0;
      continue;
    }
    m.interface_list[keep++] = p;
    const double up = m.u[p];  // u* (with Kelvin, that of p's meniscus)
    double f = m.graph.bulk[p] * (m.u_bulk - up);
    for (std::int64_t e = m.graph.start[p]; e < m.graph.start[p + 1]; ++e) {
      std::int64_t j = m.graph.adj[e];
      if (m.gas[j]) f += m.graph.g[e] * (m.u[j] - up);
    }
    m.rate[m.label[p]] += f;
  }
  m.interface_list.resize(keep);
  double dt = kInf;
  std::vector<std::pair<std::int64_t, std::int64_t>> active;  // (cluster, entry pore)
  std::int64_t waiting = 0;
  for (std::int64_t c : m.alive) {
    std::int64_t e = m.entry_pore(c);
    if (e < 0 || !(m.rate[c] > 0)) {
      ++waiting;
      continue;
    }
    active.push_back({c, e});
    dt = std::min(dt, rho * liquid_[e] / m.rate[c]);
  }
  std::sort(active.begin(), active.end());
  const std::vector<double>& rate = m.rate;
  if (active.empty()) {
    stop_reason_ = waiting ? fmt::format("{} liquid cluster(s) left, none evaporating (no gas access or zero rate)", waiting)
                           : "dry: every pore is empty";
    return false;
  }
  double total_rate = 0;
  std::vector<std::int64_t> emptied;
  for (auto [c, e] : active) {
    total_rate += rate[c];
    double tc = rho * liquid_[e] / rate[c];
    double dv = tc <= dt * (1 + 1e-12) ? liquid_[e] : rate[c] * dt / rho;
    evaporated_.add(rho * dv);
    liquid_total_ -= dv;
    if (dv == liquid_[e]) {
      liquid_[e] = 0.0;
      emptied.push_back(e);
    } else {
      liquid_[e] -= dv;
      m.clusters[c].partial = e;
    }
  }
  time_ += dt;
  std::sort(emptied.begin(), emptied.end());
  for (std::int64_t p : emptied) {
    std::int64_t c = m.label[p];
    m.label[p] = -1;
    m.in_interface[p] = 0;
    m.threshold[p] = kInf;
    m.gas[p] = 1;
    m.solver->set_gas(p);
    if (opt_.mode == SolverMode::local) m.changed.push_back(p);
    m.relabel(c, p);
    for (std::int64_t e = m.tstart[p]; e < m.tstart[p + 1]; ++e) {
      std::int64_t q = m.tadj[e];
      if (m.label[q] >= 0) {
        m.lower_threshold(q, m.tpe[e]);
        m.add_interface(q);
      }
    }
  }
  if (liquid_total_ < 0) liquid_total_ = 0;  // round-off at the very end
  ++m.jumps_since_solve;
  rec.step += 1;
  rec.time_s = time_;
  rec.saturation = saturation();
  rec.evaporation_rate_kg_s = total_rate;
  rec.n_clusters = n_clusters();
  rec.emptied_pore = emptied.front();
  rec.n_emptied = static_cast<std::int64_t>(emptied.size());
  return true;
}

}  // namespace poredry

namespace poredry {

namespace {
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double x = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(x);
  const double f = x - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}
}  // namespace

SceneAnalysis analyse_scene(const Network& net, const DryingOptions& opt) {
  SceneAnalysis a;
  a.sample_height_m = net.box_hi[2] - net.box_lo[2];
  a.porosity = net.hull_volume > 0 ? net.void_volume / net.hull_volume : 0.0;
  std::vector<double> pe, radius;
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_area[t] > 0 && std::isfinite(net.throat_entry_pressure[t]) && net.throat_radius[t] > 0) {
      pe.push_back(net.throat_entry_pressure[t]);
      radius.push_back(net.throat_radius[t]);
    }
  a.open_throats = static_cast<std::int64_t>(pe.size());
  a.entry_pressure_p10_Pa = percentile(pe, 0.10);
  a.entry_pressure_p50_Pa = percentile(pe, 0.50);
  a.entry_pressure_p90_Pa = percentile(pe, 0.90);
  a.entry_pressure_p95_Pa = percentile(pe, 0.95);
  const double spread = a.entry_pressure_p90_Pa - a.entry_pressure_p10_Pa;
  const double head = opt.liquid_density_kg_m3 * opt.gravity_m_s2 * a.sample_height_m;
  a.bond_number = spread > 0 ? head / spread : (head > 0 ? std::numeric_limits<double>::infinity() : 0.0);
  a.kelvin_length_m = 2 * opt.surface_tension_N_m / opt.kelvin_pressure_Pa();
  a.throat_radius_min_m = radius.empty() ? 0.0 : *std::min_element(radius.begin(), radius.end());
  a.throat_radius_p05_m = percentile(radius, 0.05);
  a.kelvin_effect = -std::expm1(-a.entry_pressure_p95_Pa / opt.kelvin_pressure_Pa()) / (1 - opt.relative_humidity);
  const double P = opt.pressure_Pa, pv = opt.saturation_pressure(), pinf = opt.bulk_vapour_pressure();
  a.stefan_factor = std::log1p((pv - pinf) / (P - pv)) / ((pv - pinf) / P);
  const double eps = std::max(a.porosity, 1e-12);
  a.boundary_layer_to_sample_resistance = opt.boundary_layer_thickness_m / (a.sample_height_m / std::pow(eps, 1.5));
  return a;
}

}  // namespace poredry
