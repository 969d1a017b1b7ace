#include "vapour_field.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "boundary_layer.hpp"

namespace poredry::drying {

VapourField::VapourField(const Network& net, const LiquidLinks& links, DryingOptions& opt)
    : np_(static_cast<std::int64_t>(net.n_pores())) {
  c = opt.vapour_conductance_factor();
  // u is measured from the bulk air's value, so that its resolution is that of the driving
  // difference u* - u_inf, not of ln P: in humid air (RH 0.999) the difference is 1e-5 of
  // ln P and an absolute u would keep only half the digits of every flux
  u_bulk = 0.0;
  u_star = opt.vapour_u(opt.saturation_pressure());  // linear Fick's u gives the same conductances
  build_vapour_graph(net, links, opt);
  const std::int64_t n = graph.n;
  gas.assign(n, 0);
  for (std::int64_t i = np_; i < n; ++i) gas[i] = 1;
  u.assign(n, u_star);
  for (std::int64_t i = np_; i < n; ++i) u[i] = u_bulk;
  heat_on_ = opt.heat;
  if (heat_on_) build_heat_graph(net, opt);
  local_ = opt.mode == SolverMode::local || opt.mode == SolverMode::compensated;
  compensated_ = opt.mode == SolverMode::compensated;
  batch_ = opt.mode == SolverMode::batched ? opt.jumps_per_solve
           : opt.mode == SolverMode::local ? opt.full_solve_every
           : compensated_                   ? 1 << 30  // when the held flux says (and at the start)
                                            : 1;
  local_hops_ = opt.local_hops;
  held_flux_tolerance_ = opt.held_flux_tolerance;
  held_temperature_tolerance_ = opt.held_temperature_tolerance;
}

// The links of a meniscus in the throat: from the gas side's centre to the facet (a pore's
// share of throat_centre_to_facet), a surface pore's to the layer from its open face (the
// grid link less the pore's depth below the face; the column's bulk link less it too).
void VapourField::throat_menisci(const Network& net, const LiquidLinks& links, const DryingOptions& opt) {
  graph.g_gas_wet = graph.g;
  graph.g_wet_gas = graph.g;
  graph.bulk_wet = graph.bulk;
  for (std::int64_t p = 0; p < np_; ++p) {
    std::int64_t k = links.start[p];
    for (std::int64_t e = graph.start[p]; e < graph.start[p + 1]; ++e) {
      const std::int64_t q = graph.adj[e];
      if (q < np_) {  // a throat: the links list the pore's open throats in order
        const std::size_t t = links.throat[k++];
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

// Pores, then the boundary layer's nodes (docs/theory.md §3.1–3.3): conductance c A / L per open
// throat.
void VapourField::build_vapour_graph(const Network& net, const LiquidLinks& links, DryingOptions& opt) {
  VapourLinks vg;
  vg.links.resize(np_);
  vg.bulk.assign(np_, 0.0);
  for (std::int64_t p = 0; p < np_; ++p)
    for (std::int64_t e = links.start[p]; e < links.start[p + 1]; ++e) {
      const std::size_t t = links.throat[e];
      vg.links[p].push_back({links.adj[e], c * net.throat_area[t] / net.throat_length[t]});
    }
  const bool throat = opt.meniscus == MeniscusPosition::throat;
  if (throat && net.throat_centre_to_facet.empty())
    throw Error("[vapour] meniscus = \"throat\" needs where each throat's facet lies between its pores "
                "(throat.centre_to_facet): this network has none; build it again with this version of poredry "
                "network, or use meniscus = \"pore_centre\"");
  top_area = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
  std::vector<std::uint8_t> open(np_);
  for (std::int64_t p = 0; p < np_; ++p) open[p] = std::isfinite(links.surface_threshold[p]);
  const double s_bl = opt.boundary_layer_thickness_m;
  if (opt.boundary_layer == BoundaryLayerModel::column) {
    add_boundary_layer_columns(net, open, c, s_bl, vg);
  } else {
    if (!(opt.boundary_layer_cell_size_m > 0)) opt.boundary_layer_cell_size_m = default_cell_size_m(net);
    const BoundaryLayerGrid grid = add_boundary_layer_grid(net, open, c, s_bl, opt.boundary_layer_cell_size_m, vg);
    layer_nodes = grid.nodes;
    first_layer_ = grid.first_layer_m;
  }
  const std::int64_t n = np_ + layer_nodes;
  graph.n = n;
  graph.start.assign(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) graph.start[i + 1] = graph.start[i] + static_cast<std::int64_t>(vg.links[i].size());
  for (std::int64_t i = 0; i < n; ++i)
    for (auto [j, g] : vg.links[i]) {
      graph.adj.push_back(j);
      graph.g.push_back(g);
    }
  graph.bulk = std::move(vg.bulk);
  if (throat) throat_menisci(net, links, opt);
}

// Heat rides on the vapour graph's links (docs/theory.md §5.4): the same A/L, divided by the
// porosity inside the aggregate (the vapour's A is the void's share of the cross-section,
// heat crosses all of it), the air's conductivity in the layer.
void VapourField::build_heat_graph(const Network& net, const DryingOptions& opt) {
  const double box = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]) * (net.box_hi[2] - net.box_lo[2]);
  heat = heat_parameters(opt, std::clamp(net.void_volume / box, 1e-3, 1.0), c, u_bulk);
  heat_graph.geometry.resize(graph.adj.size());
  heat_graph.pore_link.resize(graph.adj.size());
  for (std::int64_t i = 0; i < graph.n; ++i)
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const bool pores = i < np_ && graph.adj[e] < np_;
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
  if (heat.bottom != HeatBottom::adiabatic) {
    const std::vector<std::uint8_t> bottom = bottom_pores(net);
    const double n_bottom = static_cast<double>(std::count(bottom.begin(), bottom.end(), 1));
    if (n_bottom == 0) throw Error("[heat] bottom: the network has no pore on its bottom face to take the heat");
    const double face = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
    const double share = face / n_bottom, floor = 1e-3 * std::cbrt(share * (net.box_hi[2] - net.box_lo[2]));
    heat_graph.bottom_geometry.assign(np_, 0.0);
    heat_graph.bottom_area.assign(np_, 0.0);
    for (std::int64_t p = 0; p < np_; ++p)
      if (bottom[p]) {
        heat_graph.bottom_area[p] = share;
        heat_graph.bottom_geometry[p] = share / std::max(net.pore_centre[p][2] - net.box_lo[2], floor);
      }
  }
  T.assign(graph.n, opt.temperature_K);
  heat_solver_ = std::make_unique<CoupledHeatSolver>();
}

void VapourField::make_solver(const DryingOptions& opt, MPI_Comm comm, VapourSolver::Forecast forecast) {
  // the local modes keep the row-add factor up to date at every jump and solve with it at
  // every full solve: refactorising for those solves costs far more
  if (opt.mode == SolverMode::reference)
    solver_ = make_reference_solver(graph, gas);
  else if (opt.full_solver == FullSolver::amg)
    // 1e-6 of the drive: the compensated drying within a few 1e-6 of the factor's; looser
    // stopping moves emptied pores on poly500, tighter costs twice as much for nothing seen.
    // amg_flux_tolerance ends most solves before it, at the flux the far field needs
    solver_ = make_amg_solver(graph, 1e-6, opt.amg_flux_tolerance, comm);
  else
    // the local modes' ring reads gas values anywhere; the other modes read only those next
    // to wet pores
    solver_ = make_rowadd_solver(graph, gas, opt.solver_threads, local_, &ordering_);
  // the lookahead's fields hold one u* on every wet pore: not with Kelvin (heat has its own solver)
  if (opt.mode == SolverMode::exact && opt.lookahead > 0 && !opt.kelvin && !opt.heat)
    solver_->set_lookahead(std::move(forecast), opt.lookahead);
}

// A restored state may hold gas pores that no vapour path joins to a meniscus or to the air
// (a pocket behind closed throats in a network rebuilt from moved particles): the vapour
// system would be singular there. Each such node gets a link to the bulk air of 1e-12 of its
// own conductance: it exchanges nothing (it touches no wet pore), and should a neighbour
// empty later, the leak is 1e-12 of that path.
void VapourField::seal_gas_pockets() {
  const std::int64_t n = graph.n;
  std::vector<std::uint8_t> reached(n, 0);
  std::vector<std::int64_t> stack;
  for (std::int64_t i = 0; i < n; ++i) {
    if (!gas[i]) continue;
    bool anchored = graph.bulk[i] > 0;
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1] && !anchored; ++e) anchored = !gas[graph.adj[e]];
    if (anchored) reached[i] = 1, stack.push_back(i);
  }
  while (!stack.empty()) {
    const std::int64_t i = stack.back();
    stack.pop_back();
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const std::int64_t j = graph.adj[e];
      if (gas[j] && !reached[j]) reached[j] = 1, stack.push_back(j);
    }
  }
  for (std::int64_t i = 0; i < n; ++i)
    if (gas[i] && !reached[i]) {
      double d = 0;
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) d += graph.g[e];
      graph.bulk[i] = 1e-12 * d;  // 0 for a node with no link at all: the solver holds it alone
    }
}

void VapourField::restore(std::int64_t jumps_since_solve, std::vector<std::int64_t> changed, double held_flux,
                          double share, std::int64_t measures, double last_rate, double heat_rate) {
  jumps_since_solve_ = jumps_since_solve;
  changed_ = std::move(changed);
  held_flux_ = held_flux;
  far_field_share_ = share;
  far_field_measures_ = measures;
  last_rate_ = last_rate;
  heat_rate_ = heat_rate;
}

namespace {
// compensated mode: the share of the tolerance a full solve waits for once the far-field
// share has been measured so many times: 0.15, doubling with each measure up to the whole
double early_limit(std::int64_t measures) { return measures >= 3 ? 1.0 : 0.15 * static_cast<double>(1 << measures); }
}  // namespace

void VapourField::update(const Clusters& clusters, Interface& interface, KelvinValues* kelvin) {
  if (heat_on_ && temperatures_due()) {
    coupled_solve(interface, kelvin);
    return;
  }
  bool full = jumps_since_solve_ >= batch_;
  if (local_ && !full && !changed_.empty()) full = local_resolve(clusters, interface, kelvin);
  if (full) full_solve(clusters, interface, kelvin);
}

// Heat: the temperatures the menisci hold are solved again once the evaporation rate has
// moved by the tolerance since they were (the latent heat the menisci take then differs from
// the heat the held field brings them by as much); always at the tolerance 0.
bool VapourField::temperatures_due() const {
  return held_temperature_tolerance_ == 0 || !(heat_rate_ > 0) ||
         !(std::abs(last_rate_ - heat_rate_) <= held_temperature_tolerance_ * heat_rate_);
}

// The coupled vapour-heat solve: every node's u and T, each wet pore at u*(T). It is a full
// solve of the vapour field as well: whatever the mode held or left stale starts afresh, and
// the mode's own solver rebuilds its right-hand side from the new wet values.
void VapourField::coupled_solve(Interface& interface, KelvinValues* kelvin) {
  heat_solution = heat_solver_->solve(graph, heat_graph, heat, gas, u, T, kelvin ? &kelvin->liquid_pressures() : nullptr);
  ++coupled_solves_;
  heat_rate_ = -1;
  changed_.clear();
  held_flux_ = 0;
  jumps_since_solve_ = 0;
  solver_->invalidate_rhs();
  interface.field_changed();
}

// The gas nodes near the pores emptied since the last solve, re-solved with the rest held.
// Returns whether a full solve is due (compensated: the held flux passed its tolerance).
bool VapourField::local_resolve(const Clusters& clusters, Interface& interface, KelvinValues* kelvin) {
  if (kelvin) kelvin->set(u);
  double held = 0;
  local_solve(graph, gas, u_bulk, changed_, local_hops_, local_index_, u, &solved_, compensated_ ? &held : nullptr);
  changed_.clear();
  bool full = false;
  if (compensated_) {
    held_flux_ += held;
    // the last jump's rate: what the held flux is wrong by, as a share of the whole. Until
    // the share is first measured nothing is made up, and the rates miss the whole of the
    // share's part of the held flux, not the error of an estimate; the first measures are
    // the least sure, so the first full solves come sooner
    const double limit = held_flux_tolerance_ * last_rate_ * early_limit(far_field_measures_);
    full = !(std::abs(held_flux_) <= limit);
  }
  // the wet pores next to the re-solved nodes evaporate at new rates
  for (std::int64_t i : solved_)
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const std::int64_t q = graph.adj[e];
      if (q < np_ && clusters.label(q) >= 0 && interface.contains(q)) interface.touch(q);
    }
  return full;
}

void VapourField::full_solve(const Clusters& clusters, Interface& interface, KelvinValues* kelvin) {
  changed_.clear();
  if (kelvin) {
    kelvin->set(u);
    solver_->invalidate_rhs();
  }
  // the full solve tells how much of the held flux the wet pores take up (the rest goes to
  // the air), smoothed over the solves. Nothing is made up before the first measure: a guess
  // overshot the rate where the share turned out lower
  const bool measure = compensated_ && held_flux_ != 0;
  const double before = measure ? interface.total_rate(clusters) : 0.0;
  solver_->solve(gas, u_bulk, u);
  if (measure) {
    const double share = std::clamp((interface.total_rate(clusters) - before) / held_flux_, 0.0, 1.0);
    // the first measure stands alone: averaged with the 0 before it, it halved the make-up
    // over the next stretch
    far_field_share_ = far_field_measures_ > 0 ? 0.5 * far_field_share_ + 0.5 * share : share;
    ++far_field_measures_;
  }
  held_flux_ = 0;
  jumps_since_solve_ = 0;
  interface.field_changed();
}

// (at most the tolerance's worth: a rate that just fell, as a cluster died, is solved in full
// at the next jump)
double VapourField::compensation(double total_rate) const {
  const double bound = held_flux_tolerance_ * total_rate;
  return total_rate > 0 ? 1.0 + far_field_share_ * std::clamp(held_flux_, -bound, bound) / total_rate : 1.0;
}

}  // namespace poredry::drying
