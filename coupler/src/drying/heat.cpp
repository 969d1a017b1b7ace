#include "heat.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/SparseCore>
#include <Eigen/UmfPackSupport>
#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry::drying {

double link_conductivity(const HeatParameters& hp, bool wet_a, bool wet_b) {
  auto bed = [&](double fluid) { return std::pow(hp.solid_W_m_K, 1 - hp.porosity) * std::pow(fluid, hp.porosity); };
  if (wet_a == wet_b) return bed(wet_a ? hp.liquid_W_m_K : hp.gas_W_m_K);
  return 2.0 / (1.0 / bed(hp.liquid_W_m_K) + 1.0 / bed(hp.gas_W_m_K));
}

namespace {
constexpr int kMaxNewton = 60;
constexpr double kUpdateTolerance = 1e-12;
}  // namespace

// Unknowns: u, then T, of every node. Rows: the vapour balance of each gas node (divided
// by c), u_i = u*(T_i) for each wet node, the energy balance of each node (divided by
// lambda_air): the rows are then in metres or dimensionless, like with like for the LU.
//   vapour, gas j:  sum_k g_jk (u_k - u_j) + g_bulk,j (u_bulk - u_j) = 0
//   heat, node i:   sum_k h_ik (T_k - T_i) + h_bulk,i (T_air - T_i) - Delta h_v e_i = 0,
//                   e_i = sum_{gas k} g_ik (u_k - u_i) + g_bulk,i (u_bulk - u_i) if i wet
namespace {
// One jump's coupled problem: the state's link conductances, which nodes a path of links
// joins to a heat source, and the residual and Jacobian of Newton's method.
class HeatProblem {
 public:
  HeatProblem(const VapourGraph& graph, const HeatGraph& heat, const HeatParameters& hp,
              const std::vector<std::uint8_t>& gas, std::vector<double>& u, std::vector<double>& T,
              const std::vector<double>* liquid_pressure)
      : graph_(graph), heat_(heat), hp_(hp), gas_(gas), u_(u), T_(T), p_l_(liquid_pressure), n_(graph.n),
        F(2 * graph.n) {
    find_reached();
    link_conductances();
  }
  std::int64_t size() const { return 2 * n_; }
  std::int64_t ti(std::int64_t i) const { return n_ + i; }
  void assemble();
  // the largest step <= 1 along dx that keeps every wet node below half its distance to boiling
  double step_length(const Eigen::VectorXd& dx) const;
  // applies the step; returns whether it converged (worst updates in worst_T, worst_u)
  bool apply(const Eigen::VectorXd& dx, double step, double& worst_T, double& worst_u);
  // the converged state: wet nodes at u*(T), and the two sides of the energy balance
  void finish(HeatSolution& sol) const;

  std::vector<Eigen::Triplet<double, SuiteSparse_long>> trip;
  Eigen::VectorXd F;

 private:
  double bottom_link(std::int64_t i) const {  // W/K to the support (0: none)
    return hp_.bottom == HeatBottom::temperature && i < static_cast<std::int64_t>(heat_.bottom_geometry.size())
               ? link_conductivity(hp_, !gas_[i], !gas_[i]) * heat_.bottom_geometry[i]
               : 0.0;
  }
  double bottom_flux(std::int64_t i) const {  // W into node i
    return hp_.bottom == HeatBottom::flux && i < static_cast<std::int64_t>(heat_.bottom_area.size())
               ? hp_.bottom_W_m2 * heat_.bottom_area[i]
               : 0.0;
  }
  double wet_u(std::int64_t i, double T) const { return hp_.wet_u(T, p_l_ ? (*p_l_)[i] : 0.0); }
  void find_reached();
  void link_conductances();
  void wet_values();
  void energy_row(std::int64_t i);
  void meniscus_rows(std::int64_t i);
  void vapour_row(std::int64_t i);

  const VapourGraph& graph_;
  const HeatGraph& heat_;
  const HeatParameters& hp_;
  const std::vector<std::uint8_t>& gas_;
  std::vector<double>& u_;
  std::vector<double>& T_;
  const std::vector<double>* p_l_;  // Kelvin: per node, Pa (null: flat menisci)
  const std::int64_t n_;
  std::vector<std::uint8_t> reached_;
  std::vector<double> h_;             // W/K per directed link
  std::vector<double> us_, dus_;      // u*(T_i), du*/dT of wet nodes
};

// The nodes a path of links joins to the air or a heated bottom: a part of the network that
// no link joins to one (pores behind closed throats) exchanges neither vapour nor heat, and
// its temperature would be undetermined: it is held at T_air (and its gas at u_bulk).
void HeatProblem::find_reached() {
  reached_.assign(n_, 0);
  std::vector<std::int64_t> stack;
  for (std::int64_t i = 0; i < n_; ++i)
    if (heat_.bulk_geometry[i] > 0 || bottom_link(i) > 0) reached_[i] = 1, stack.push_back(i);
  while (!stack.empty()) {
    const std::int64_t i = stack.back();
    stack.pop_back();
    for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e)
      if (!reached_[graph_.adj[e]] && heat_.geometry[e] > 0) reached_[graph_.adj[e]] = 1, stack.push_back(graph_.adj[e]);
  }
}

void HeatProblem::link_conductances() {
  h_.resize(graph_.adj.size());
  for (std::int64_t i = 0; i < n_; ++i)
    for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e) {
      const std::int64_t k = graph_.adj[e];
      // with menisci in the throats, a gas-wet link's heat crosses only its gas side
      const bool split = !heat_.gas_wet_geometry.empty() && gas_[i] != gas_[k];
      const double lambda = !heat_.pore_link[e] ? hp_.air_W_m_K
                            : split             ? link_conductivity(hp_, false, false)
                                                : link_conductivity(hp_, !gas_[i], !gas_[k]);
      h_[e] = lambda * heat_.link(e, gas_[i], gas_[k]);
    }
  us_.assign(n_, 0.0);
  dus_.assign(n_, 0.0);
}

void HeatProblem::wet_values() {
  const double dT = 1e-3;  // K: the central difference of u*(T) (Newton needs only its slope)
  for (std::int64_t i = 0; i < n_; ++i)
    if (!gas_[i]) {
      us_[i] = wet_u(i, T_[i]);
      const double d = std::min(dT, 0.1 * (hp_.boiling_K - T_[i]));  // u* has no value past boiling
      dus_[i] = (wet_u(i, T_[i] + d) - wet_u(i, T_[i] - d)) / (2 * d);
      if (!std::isfinite(us_[i]) || !std::isfinite(dus_[i]))
        throw Error(fmt::format("a meniscus (node {}) reached {:.2f} K, where water boils under the total pressure: "
                                "the heat supplied ([heat] bottom_*) is more than evaporation can carry off",
                                i, T_[i]));
    }
}

void HeatProblem::assemble() {
  wet_values();
  trip.clear();
  F.setZero();
  for (std::int64_t i = 0; i < n_; ++i) {
    const std::int64_t rt = ti(i);
    if (!reached_[i]) {
      F[rt] = hp_.air_temperature_K - T_[i];
      trip.emplace_back(rt, rt, -1.0);
      F[i] = (gas_[i] ? hp_.bulk_u : us_[i]) - u_[i];
      trip.emplace_back(i, i, -1.0);
      continue;
    }
    energy_row(i);
    if (!gas_[i]) meniscus_rows(i);
    else vapour_row(i);
  }
}

void HeatProblem::energy_row(std::int64_t i) {
  const std::int64_t rt = ti(i);
  const double la = hp_.air_W_m_K;
  double diag_T = 0;
  for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e) {
    const std::int64_t k = graph_.adj[e];
    F[rt] += h_[e] * (T_[k] - T_[i]) / la;
    diag_T -= h_[e] / la;
    trip.emplace_back(rt, ti(k), h_[e] / la);
  }
  const double hb = la * heat_.bulk(i, gas_[i]), hs = bottom_link(i);
  F[rt] += (hb * (hp_.air_temperature_K - T_[i]) + hs * (hp_.bottom_K - T_[i]) + bottom_flux(i)) / la;
  diag_T -= (hb + hs) / la;
  trip.emplace_back(rt, rt, diag_T);
}

// a wet node: its menisci's latent heat in its energy row, and u_i = u*(T_i)
void HeatProblem::meniscus_rows(std::int64_t i) {
  const std::int64_t rt = ti(i);
  const double L = hp_.latent_heat_J_kg, la = hp_.air_W_m_K;
  double evap = graph_.bulk_from_wet(i) * (hp_.bulk_u - u_[i]), out = graph_.bulk_from_wet(i);
  for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e) {
    const std::int64_t k = graph_.adj[e];
    if (!gas_[k]) continue;
    evap += graph_.from_wet(e) * (u_[k] - u_[i]);
    out += graph_.from_wet(e);
    trip.emplace_back(rt, k, -L * graph_.from_wet(e) / la);
  }
  F[rt] -= L * evap / la;
  if (out != 0) trip.emplace_back(rt, i, L * out / la);
  F[i] = us_[i] - u_[i];
  trip.emplace_back(i, i, -1.0);
  trip.emplace_back(i, rt, dus_[i]);
}

void HeatProblem::vapour_row(std::int64_t i) {
  const double c = hp_.vapour_factor;
  double diag_u = -graph_.bulk[i] / c;
  F[i] += graph_.bulk[i] * (hp_.bulk_u - u_[i]) / c;
  for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e) {
    const std::int64_t k = graph_.adj[e];
    const double g = gas_[k] ? graph_.g[e] : graph_.to_wet(e);
    F[i] += g * (u_[k] - u_[i]) / c;
    diag_u -= g / c;
    trip.emplace_back(i, k, g / c);
  }
  trip.emplace_back(i, i, diag_u);
}

// No wet node beyond boiling (u*(T) has no value there, and the fit of p_v*(T) turns over
// far above it): a step that would take one past half its distance to boiling is shortened.
// The solution stays below: the Stefan flux grows without bound as p_v* -> P.
double HeatProblem::step_length(const Eigen::VectorXd& dx) const {
  double step = 1.0;
  for (std::int64_t i = 0; i < n_; ++i)
    if (!gas_[i] && dx[ti(i)] > 0) {
      const double room = 0.5 * (hp_.boiling_K - T_[i]);
      if (dx[ti(i)] > room) step = std::min(step, room / dx[ti(i)]);
    }
  return step;
}

bool HeatProblem::apply(const Eigen::VectorXd& dx, double step, double& worst_T, double& worst_u) {
  worst_T = 0, worst_u = 0;
  double u_scale = 0;
  for (std::int64_t i = 0; i < n_; ++i) {
    T_[i] += step * dx[ti(i)];
    u_[i] += step * dx[i];
    worst_T = std::max(worst_T, std::abs(step * dx[ti(i)]));
    worst_u = std::max(worst_u, std::abs(step * dx[i]));
    if (!gas_[i]) u_scale = std::max(u_scale, std::abs(us_[i] - hp_.bulk_u));
  }
  return step == 1.0 && worst_T <= kUpdateTolerance * hp_.air_temperature_K &&
         worst_u <= kUpdateTolerance * (u_scale > 0 ? u_scale : 1.0);
}

void HeatProblem::finish(HeatSolution& sol) const {
  const double L = hp_.latent_heat_J_kg, la = hp_.air_W_m_K;
  for (std::int64_t i = 0; i < n_; ++i)
    if (!gas_[i]) u_[i] = wet_u(i, T_[i]);
  for (std::int64_t i = 0; i < n_; ++i) {
    sol.heat_in_W += la * heat_.bulk(i, gas_[i]) * (hp_.air_temperature_K - T_[i]) +
                     bottom_link(i) * (hp_.bottom_K - T_[i]) + bottom_flux(i);
    if (gas_[i]) continue;
    double evap = graph_.bulk_from_wet(i) * (hp_.bulk_u - u_[i]);
    for (std::int64_t e = graph_.start[i]; e < graph_.start[i + 1]; ++e)
      if (gas_[graph_.adj[e]]) evap += graph_.from_wet(e) * (u_[graph_.adj[e]] - u_[i]);
    sol.latent_out_W += L * evap;
  }
}
}  // namespace

HeatSolution CoupledHeatSolver::solve(const VapourGraph& graph, const HeatGraph& heat, const HeatParameters& hp,
                                      const std::vector<std::uint8_t>& gas, std::vector<double>& u,
                                      std::vector<double>& T, const std::vector<double>* liquid_pressure) {
  HeatProblem problem(graph, heat, hp, gas, u, T, liquid_pressure);
  const std::int64_t size = problem.size();
  HeatSolution sol;
  HeatMatrix Jnow(size, size);
  bool refactor = true;
  double last_update = std::numeric_limits<double>::infinity();
  for (int it = 1;; ++it) {
    problem.assemble();
    Jnow.setFromTriplets(problem.trip.begin(), problem.trip.end());
    const Eigen::VectorXd rhs = -problem.F;
    // Newton with the Jacobian of this jump's first step kept while it contracts by 10x or
    // more (a chord step costs one solve with the factor); a factor of an earlier jump is
    // not kept: the emptied pore changes its rows too much (BiCGSTAB preconditioned with it
    // was slower than a fresh factor)
    if (refactor) {
      J_ = Jnow;  // UmfPackLU keeps a reference to the matrix it factorised
      // no refinement steps inside UMFPACK: each is a further solve, and the next Newton step
      // refines the solution anyway (the same converged fields to round-off, 15 % less time)
      lu_.umfpackControl()(UMFPACK_IRSTEP) = 0;
      lu_.compute(J_);
      if (lu_.info() != Eigen::Success)
        throw Error(fmt::format("the coupled vapour and heat balance could not be factorised ({} unknowns, UMFPACK "
                                "status {}{})",
                                size, lu_.umfpackFactorizeReturncode(),
                                lu_.umfpackFactorizeReturncode() == UMFPACK_ERROR_out_of_memory ? ": out of memory" : ""));
      ++sol.factorisations;
    }
    const Eigen::VectorXd dx = lu_.solve(rhs);
    if (!dx.allFinite()) throw Error("the coupled vapour and heat balance gave a non-finite update");
    const double step = problem.step_length(dx);
    double worst_T = 0, worst_u = 0;
    const bool converged = problem.apply(dx, step, worst_T, worst_u);
    sol.newton_iterations = it;
    refactor = step < 1.0 || worst_T > 0.1 * last_update;
    last_update = worst_T;
    if (converged) break;
    if (it == kMaxNewton)
      throw Error(fmt::format("the coupled vapour and heat balance did not converge in {} Newton iterations (last "
                              "update {:.3g} K, {:.3g} in u)",
                              kMaxNewton, worst_T, worst_u));
  }
  problem.finish(sol);
  return sol;
}

HeatParameters heat_parameters(const DryingOptions& opt, double porosity, double c, double bulk_u) {
  HeatParameters hp;
  hp.porosity = porosity;
  hp.air_temperature_K = opt.temperature_K;
  hp.latent_heat_J_kg = opt.latent_heat_J_kg;
  hp.air_W_m_K = hp.gas_W_m_K = opt.air_conductivity_W_m_K;
  hp.liquid_W_m_K = opt.liquid_conductivity_W_m_K;
  hp.solid_W_m_K = opt.solid_conductivity_W_m_K;
  hp.vapour_factor = c;
  hp.bulk_u = bulk_u;
  const double pinf = opt.bulk_vapour_pressure(), P = opt.pressure_Pa;
  const bool stefan = opt.stefan;
  hp.boiling_K = water_boiling_temperature(P);
  const double boiling = hp.boiling_K;
  // Kelvin: p_l / (rho_l R T / M) at the meniscus' own temperature
  const double kelvin = opt.kelvin ? opt.molar_mass_kg_kmol / (opt.liquid_density_kg_m3 * opt.gas_constant_J_kmol_K) : 0.0;
  hp.wet_u = [pinf, P, stefan, boiling, kelvin](double t, double p_liquid) {
    return t < boiling ? vapour_u(water_saturation_pressure(t) * std::exp(kelvin * p_liquid / t), pinf, P, stefan)
                       : std::nan("");
  };
  hp.bottom = opt.heat_bottom;
  hp.bottom_K = opt.bottom_temperature_K;
  hp.bottom_W_m2 = opt.bottom_heat_flux_W_m2;
  return hp;
}

}  // namespace poredry::drying
