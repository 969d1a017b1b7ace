// The drying facade (docs/theory.md §3–4): the parts of drying_impl.hpp chosen once in the
// constructor, and one Haines jump at a time.
#include "poredry/drying.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "drying_impl.hpp"
#include "testing.hpp"

namespace poredry {

double default_cell_size_m(const Network& net) {
  double sum = 0;
  for (double l : net.throat_length) sum += l;
  return net.n_throats() ? 2.0 * sum / net.n_throats() : std::cbrt(net.void_volume / std::max<std::size_t>(net.n_pores(), 1));
}

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// model = "auto": the terms the scene analysis says matter, refused where they do not combine
void resolve_auto_physics(const Network& net, DryingOptions& opt) {
  SceneAnalysis a = analyse_scene(net, opt);
  opt.kelvin = a.kelvin_matters();
  opt.gravity = a.gravity_matters();
  opt.viscosity = a.viscosity_matters();
  opt.heat = a.heat_matters();
  opt.validate();
}

// An order of another network's graph given as ranks of this graph's nodes (pores first, then
// the boundary layer) as a permutation: by rank, a pore of unknown rank at the mean rank of its
// ranked neighbours (after every node if it has none), ties by index. Empty when the boundary
// layers differ in size or no pore has a rank. A saved order (this graph's own, as
// elimination_order() gave it) is used as it is: the same factor as the solver it came from.
drying::GraphOrdering mapped_order(const drying::VapourGraph& g, std::int64_t n_pores, const EliminationOrder& o) {
  drying::GraphOrdering out;
  if (static_cast<std::int64_t>(o.pore_rank.size()) != n_pores ||
      static_cast<std::int64_t>(o.layer_rank.size()) != g.n - n_pores)
    return out;
  std::vector<double> key(g.n);
  for (std::int64_t i = 0; i < n_pores; ++i) key[i] = static_cast<double>(o.pore_rank[i]);
  for (std::int64_t b = 0; b < g.n - n_pores; ++b) key[n_pores + b] = static_cast<double>(o.layer_rank[b]);
  const double last = static_cast<double>(g.n) + *std::max_element(key.begin(), key.end());
  std::int64_t ranked = 0;
  for (std::int64_t i = 0; i < n_pores; ++i) {
    if (o.pore_rank[i] >= 0) {
      ++ranked;
      continue;
    }
    double sum = 0;
    int count = 0;
    for (std::int64_t e = g.start[i]; e < g.start[i + 1]; ++e) {
      const std::int64_t j = g.adj[e];
      if (j >= n_pores || o.pore_rank[j] >= 0) sum += key[j], ++count;
    }
    key[i] = count ? sum / count : last;
  }
  if (ranked == 0) return out;
  std::vector<std::int32_t> perm(g.n);
  for (std::int64_t i = 0; i < g.n; ++i) perm[i] = static_cast<std::int32_t>(i);
  std::stable_sort(perm.begin(), perm.end(), [&](std::int32_t a, std::int32_t b) { return key[a] < key[b]; });
  out.perm = std::move(perm);
  out.method = o.method;
  out.postordered = o.saved;
  out.nd_entries_per_node = o.nd_entries_per_node;
  out.entries_per_node = o.saved ? o.entries_per_node : 0;
  return out;
}

// the options, validated and with model = "auto" resolved, before any part is built from them
DryingOptions& prepared(const Network& net, DryingOptions& opt, MPI_Comm comm) {
  opt.validate();
  int solver_ranks = 1, mpi_up = 0;  // a library caller (the unit tests) may not have started MPI
  MPI_Initialized(&mpi_up);
  if (mpi_up) MPI_Comm_size(comm, &solver_ranks);
  if (solver_ranks != opt.amg_ranks)
    throw Error(fmt::format("[solver] amg_ranks = {}: the amg full solves need {} processes and this drying has {}; "
                            "run it as `mpirun -np {} poredry dry ...` (poredry couple solves on one: amg_ranks = 1)",
                            opt.amg_ranks, opt.amg_ranks, solver_ranks, opt.amg_ranks));
  if (net.n_pores() == 0) throw Error("the network has no pores: nothing to dry");
  if (opt.auto_physics) resolve_auto_physics(net, opt);
  return opt;
}
}  // namespace

drying::testing::Switches& drying::testing::switches() {
  static Switches s;
  return s;
}

Drying::Impl::Impl(const Network& network, DryingOptions& options)
    : net(network), opt(options),
      rho_g(opt.gravity ? opt.liquid_density_kg_m3 * opt.gravity_m_s2 : 0.0),
      links(net, rho_g, opt.viscosity ? opt.liquid_viscosity_Pa_s : 0.0), field(net, links, opt),
      interface(field.graph, field.gas, field.u, field.u_bulk, static_cast<std::int64_t>(net.n_pores())),
      clusters(links, *this) {
  const drying::testing::Switches& sw = drying::testing::switches();
  const bool incremental = sw.incremental_rates &&
                           (field.local_solves() || opt.mode == SolverMode::batched) && !opt.kelvin && !opt.heat;
  interface.configure(incremental, incremental || opt.viscosity);
  marks.lazy = incremental && sw.lazy_draining && !opt.viscosity;
  if (opt.viscosity)
    viscous = std::make_unique<drying::ViscousFlow>(links, clusters, interface, opt.liquid_density_kg_m3,
                                                    static_cast<std::int64_t>(net.n_pores()), sw.viscous_bound,
                                                    sw.keep_liquid_factors);
  drainage = marks.lazy ? drying::make_lazy_drainage(clusters, interface, marks, opt.liquid_density_kg_m3)
                        : drying::make_every_cluster_drainage(clusters, interface, opt.liquid_density_kg_m3,
                                                              viscous.get());
  ledger.liquid = net.pore_volume;  // saturated: every pore wet
}

Drying::Drying(const Network& net, const DryingOptions& opt, MPI_Comm solver_comm, const EliminationOrder* start_order)
    : net_(net), opt_(opt), solver_comm_(solver_comm),
      impl_(std::make_unique<Impl>(net, prepared(net, opt_, solver_comm))) {
  Impl& m = *impl_;
  for (double v : m.ledger.liquid) initial_mass_ += v * opt_.liquid_density_kg_m3;
  NeumaierSum space;  // summed as the liquid is: a wet packing is at saturation 1 to the bit
  for (double v : net.pore_volume) space.add(v);
  pore_space_m3_ = space.value();
  n_bl_ = m.field.layer_nodes;
  m.rebuild_clusters();
  m.ledger.liquid_total = {};
  for (double v : m.ledger.liquid) m.ledger.liquid_total.add(v);
  if (start_order) m.field.start_from_order(mapped_order(m.field.graph, n_pores(), *start_order));
  make_solver();
}

EliminationOrder Drying::elimination_order() const {
  const drying::GraphOrdering& g = impl_->field.ordering();
  EliminationOrder o;
  if (g.perm.empty()) return o;
  const std::int64_t np = n_pores();
  o.pore_rank.resize(np);
  o.layer_rank.resize(g.perm.size() - np);
  for (std::size_t k = 0; k < g.perm.size(); ++k) {
    const std::int64_t i = g.perm[k];
    (i < np ? o.pore_rank[i] : o.layer_rank[i - np]) = static_cast<std::int64_t>(k);
  }
  o.method = g.method;
  o.nd_entries_per_node = g.nd_entries_per_node;
  o.entries_per_node = g.entries_per_node;
  return o;
}

void Drying::make_solver() {
  impl_->field.make_solver(opt_, solver_comm_, [this](int count) { return impl_->forecast_emptying(count); });
}

Drying::~Drying() = default;

void Drying::Impl::rebuild_clusters() {
  marks.clear();
  marks.all = true;
  // only the pore a cluster drains is ever partly empty (inviscid: with viscosity several
  // may recede together, and each step decides afresh)
  const bool inviscid = !opt.viscosity;
  clusters.rebuild(field.gas, [&](std::int64_t x) { return inviscid && ledger.liquid[x] < net.pore_volume[x]; });
  drainage->reset(clusters.ids());
  interface.rebuild(clusters);
}

void Drying::Impl::empty_pore(std::int64_t p) {
  const std::int64_t c = clusters.label(p);
  interface.remove(p, c);
  clusters.remove(p);
  field.set_gas(p);
  interface.link_to(p, clusters);
  clusters.relabel(c, p);
  for (std::int64_t e = links.start[p]; e < links.start[p + 1]; ++e) {
    const std::int64_t q = links.adj[e];
    if (clusters.label(q) >= 0) {
      clusters.lower_threshold(q, links.threshold[e]);
      interface.add(q);
    }
  }
}

// The clusters' drains carried on at their last rates, each cluster's entry pores in
// invasion order.
std::vector<std::int64_t> Drying::Impl::forecast_emptying(int count) const {
  struct Event {
    double t;
    std::int64_t c, p;
    bool operator>(const Event& o) const { return t > o.t; }
  };
  const double rho = opt.liquid_density_kg_m3;
  const std::vector<double>& rate = interface.rates();
  std::priority_queue<Event, std::vector<Event>, std::greater<>> events;
  for (std::int64_t c : clusters.alive()) {
    if (static_cast<std::size_t>(c) >= rate.size() || !(rate[c] > 0)) continue;
    const std::int64_t e = clusters.entry_pore(c);
    if (e < 0) continue;
    events.push({rho * ledger.liquid[e] / rate[c], c, e});
  }
  std::vector<std::int64_t> taken;
  while (static_cast<int>(taken.size()) < count && !events.empty()) {
    const Event ev = events.top();
    events.pop();
    taken.push_back(ev.p);
    const std::int64_t next = clusters.next_entry_after(ev.c, taken);
    if (next >= 0) events.push({ev.t + rho * ledger.liquid[next] / rate[ev.c], ev.c, next});
  }
  return taken;
}

// Every wet pore that touches gas at the vapour pressure of its own meniscus; the others
// have no gas neighbour, so their value enters no equation. O(interface), not O(pores).
void Drying::Impl::set(std::vector<double>& u) {
  clusters.capillary_pressures(kelvin_pc);
  for (std::int64_t p : interface.pores()) {
    if (clusters.label(p) < 0) continue;
    const double p_liquid = liquid_pressure(kelvin_pc[clusters.label(p)], net.pore_centre[p][2]);
    u[p] = opt.heat ? field.heat.wet_u(field.T[p], p_liquid) : wet_u(p_liquid);
  }
}

const std::vector<double>& Drying::Impl::liquid_pressures() {
  clusters.capillary_pressures(kelvin_pc);
  kelvin_pl.assign(field.graph.n, 0.0);
  for (std::int64_t p : interface.pores())
    if (clusters.label(p) >= 0)
      kelvin_pl[p] = liquid_pressure(kelvin_pc[clusters.label(p)], net.pore_centre[p][2]);
  return kelvin_pl;
}

double Drying::Impl::wet_u(double p_liquid) const {
  return opt.vapour_u(opt.saturation_pressure() * std::exp(p_liquid / opt.kelvin_pressure_Pa()));
}

bool Drying::step(JumpRecord& rec) {
  if (done()) return false;
  Impl& m = *impl_;
  m.field.update(m.clusters, m.interface, opt_.kelvin ? &m : nullptr);
  m.interface.cluster_rates(m.clusters, m.marks);
  // heat: the evaporating menisci's temperatures during this step
  double menisci_mean = std::nan(""), menisci_min = std::nan("");
  if (opt_.heat && !m.interface.pores().empty()) {
    double sum = 0;
    menisci_min = kInf;
    for (std::int64_t p : m.interface.pores()) sum += m.field.T[p], menisci_min = std::min(menisci_min, m.field.T[p]);
    menisci_mean = sum / static_cast<double>(m.interface.pores().size());
  }
  std::vector<std::int64_t> emptied;
  double total_rate = 0;
  const double clock = m.ledger.clock;
  if (!m.drainage->drain(m.ledger, total_rate, emptied, stop_reason_)) return false;
  m.field.set_last_rate(total_rate);
  if (opt_.mode == SolverMode::compensated) {
    // the far field the local re-solves held would raise every rate by the share of the held
    // flux the wet pores take up: the drains keep the local rates and their clock, and the
    // drying runs faster than that clock by the same factor (the jumps come in the same order)
    const double speed = m.field.compensation(total_rate);
    drying_time_ += (m.ledger.clock - clock) / speed;
    total_rate *= speed;
  } else {
    drying_time_ = m.ledger.clock;
  }
  std::sort(emptied.begin(), emptied.end());
  for (std::int64_t p : emptied) m.empty_pore(p);
  if (m.ledger.liquid_total.value() < 0) m.ledger.liquid_total = {};  // round-off at the very end
  m.field.jumped();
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

double Drying::saturation() const {
  return pore_space_m3_ > 0 ? std::max(0.0, impl_->ledger.liquid_total.value()) / pore_space_m3_ : 0.0;
}

double Drying::liquid_mass() const {
  // summed afresh: the mass balance compares it with the evaporated mass
  NeumaierSum l;
  for (double v : liquid_volume()) l.add(v);
  return l.value() * opt_.liquid_density_kg_m3;
}

double Drying::evaporated_mass() const { return impl_->ledger.evaporated.value(); }

std::int64_t Drying::n_clusters() const { return impl_->clusters.live(); }

bool Drying::done() const { return !stop_reason_.empty(); }

std::vector<std::int64_t> Drying::cluster_labels() const { return impl_->clusters.labels(); }

const std::vector<double>& Drying::liquid_volume() const { return impl_->drainage->liquid_now(impl_->ledger); }

std::vector<double> Drying::liquid_pressures() const {
  const Impl& m = *impl_;
  std::vector<double> pc;
  m.clusters.capillary_pressures(pc);
  std::vector<double> p(net_.n_pores(), 0.0);
  // viscosity: the flow of the current clusters at the last step's evaporation rates
  const std::vector<double> levels = m.viscous ? m.viscous->current_levels(m.interface.rates()) : std::vector<double>{};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const std::int64_t c = m.clusters.label(static_cast<std::int64_t>(i));
    if (c < 0) continue;
    p[i] = m.liquid_pressure(pc[c], net_.pore_centre[i][2]);
    if (!levels.empty() && p[i] != 0.0 && std::isfinite(levels[i]))
      p[i] = levels[i] + m.rho_g * (m.links.z_top - net_.pore_centre[i][2]);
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

double Drying::free_surface_rate() const { return poredry::free_surface_rate(opt_, impl_->field.top_area); }

SolverStats Drying::solver_stats() const {
  const drying::VapourSolver* s = impl_->field.solver_if_any();
  SolverStats st = s ? s->stats() : SolverStats{};
  if (impl_->viscous) {
    st.viscous_flow_solves = impl_->viscous->flow_solves();
    st.viscous_bound_decisions = impl_->viscous->bound_decisions();
  }
  st.heat_coupled_solves = impl_->field.coupled_solves();
  return st;
}

VapourProblem Drying::vapour_problem(std::vector<double>* temperatures) const {
  Impl& m = *impl_;
  const drying::VapourField& f = m.field;
  // The run's field was solved before the last Haines jump (the next step solves again, and
  // the batched and local modes reuse it for several jumps); the problem of the current state
  // is solved afresh here, on a copy, so that the run goes on exactly as without a snapshot.
  std::vector<double> u = f.u;
  if (opt_.kelvin) m.set(u);
  if (opt_.heat) {
    std::vector<double> T = f.T;
    drying::CoupledHeatSolver().solve(f.graph, f.heat_graph, f.heat, f.gas, u, T,
                                      opt_.kelvin ? &m.liquid_pressures() : nullptr);
    if (temperatures) temperatures->assign(T.begin(), T.begin() + static_cast<std::ptrdiff_t>(net_.n_pores()));
  } else {
    drying::make_reference_solver(f.graph, f.gas)->solve(f.gas, f.u_bulk, u);
  }
  VapourProblem vp;
  for (std::int64_t i = 0; i < f.graph.n; ++i)
    for (std::int64_t e = f.graph.start[i]; e < f.graph.start[i + 1]; ++e)
      if (f.graph.adj[e] > i) {  // as the current states make it (the meniscus position)
        vp.conns.push_back({i, f.graph.adj[e]});
        vp.conductance.push_back(f.graph.link(e, f.gas[i], f.gas[f.graph.adj[e]]));
      }
  for (std::int64_t i = 0; i < f.graph.n; ++i) {
    vp.pv.push_back(opt_.vapour_pv(u[i]));
    vp.dirichlet.push_back(f.gas[i] ? 0 : 1);
  }
  for (std::int64_t i = 0; i < f.graph.n; ++i)
    vp.bulk_conductance.push_back(f.gas[i] ? f.graph.bulk[i] : f.graph.bulk_from_wet(i));
  vp.bulk_pv_Pa = opt_.bulk_vapour_pressure();
  vp.pressure_Pa = opt_.pressure_Pa;
  vp.stefan = opt_.stefan;
  return vp;
}

std::vector<double> Drying::pore_temperatures() const {
  const drying::VapourField& f = impl_->field;
  if (!opt_.heat) return {};
  std::vector<double> u = f.u, T = f.T;  // the current state, on copies (as vapour_problem)
  drying::CoupledHeatSolver().solve(f.graph, f.heat_graph, f.heat, f.gas, u, T,
                                    opt_.kelvin ? &impl_->liquid_pressures() : nullptr);
  T.resize(net_.n_pores());
  return T;
}

double Drying::energy_balance_error() const {
  const auto& s = impl_->field.heat_solution;
  return s.latent_out_W != 0 ? (s.heat_in_W - s.latent_out_W) / s.latent_out_W : 0.0;
}

}  // namespace poredry
