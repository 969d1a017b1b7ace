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
HeatSolution CoupledHeatSolver::solve(const VapourGraph& graph, const HeatGraph& heat, const HeatParameters& hp,
                                      const std::vector<std::uint8_t>& gas, std::vector<double>& u,
                                      std::vector<double>& T) {
  const std::int64_t n = graph.n, size = 2 * n;
  // the nodes a path of links joins to the air: a part of the network that no link joins
  // to it (pores behind closed throats) exchanges neither vapour nor heat, and its
  // temperature would be undetermined: it is held at T_air (and its gas at u_bulk)
  std::vector<std::uint8_t> reached(n, 0);
  std::vector<std::int64_t> stack;
  auto bottom_link = [&](std::int64_t i) {  // W/K to the support (0: none)
    return hp.bottom == 1 && i < static_cast<std::int64_t>(heat.bottom_geometry.size())
               ? link_conductivity(hp, !gas[i], !gas[i]) * heat.bottom_geometry[i]
               : 0.0;
  };
  auto bottom_flux = [&](std::int64_t i) {  // W into node i
    return hp.bottom == 2 && i < static_cast<std::int64_t>(heat.bottom_area.size()) ? hp.bottom_W_m2 * heat.bottom_area[i]
                                                                                     : 0.0;
  };
  for (std::int64_t i = 0; i < n; ++i)
    if (heat.bulk_geometry[i] > 0 || bottom_link(i) > 0) reached[i] = 1, stack.push_back(i);
  while (!stack.empty()) {
    const std::int64_t i = stack.back();
    stack.pop_back();
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e)
      if (!reached[graph.adj[e]] && heat.geometry[e] > 0) reached[graph.adj[e]] = 1, stack.push_back(graph.adj[e]);
  }
  // link conductances for this state
  std::vector<double> h(graph.adj.size());
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const std::int64_t k = graph.adj[e];
      // with menisci in the throats, a gas-wet link's heat crosses only its gas side
      const bool split = !heat.gas_wet_geometry.empty() && gas[i] != gas[k];
      const double lambda = !heat.pore_link[e] ? hp.air_W_m_K
                            : split            ? link_conductivity(hp, false, false)
                                               : link_conductivity(hp, !gas[i], !gas[k]);
      h[e] = lambda * heat.link(e, gas[i], gas[k]);
    }
  const double c = hp.vapour_factor, L = hp.latent_heat_J_kg, la = hp.air_W_m_K;
  const double dT = 1e-3;  // K: the central difference of u*(T) (Newton needs only its slope)
  std::vector<double> us(n, 0.0), dus(n, 0.0);  // u*(T_i), du*/dT of wet nodes
  std::vector<Eigen::Triplet<double>> trip;
  Eigen::VectorXd F(size);
  auto ti = [&](std::int64_t i) { return n + i; };
  auto assemble = [&] {
    for (std::int64_t i = 0; i < n; ++i)
      if (!gas[i]) {
        us[i] = hp.wet_u(T[i]);
        const double d = std::min(dT, 0.1 * (hp.boiling_K - T[i]));  // u* has no value past boiling
        dus[i] = (hp.wet_u(T[i] + d) - hp.wet_u(T[i] - d)) / (2 * d);
        if (!std::isfinite(us[i]) || !std::isfinite(dus[i]))
          throw Error(fmt::format("a meniscus (node {}) reached {:.2f} K, where water boils under the total pressure: "
                                  "the heat supplied ([heat] bottom_*) is more than evaporation can carry off",
                                  i, T[i]));
      }
    trip.clear();
    F.setZero();
    for (std::int64_t i = 0; i < n; ++i) {
      const std::int64_t rt = ti(i);
      if (!reached[i]) {
        F[rt] = hp.air_temperature_K - T[i];
        trip.emplace_back(rt, rt, -1.0);
        F[i] = (gas[i] ? hp.bulk_u : us[i]) - u[i];
        trip.emplace_back(i, i, -1.0);
        continue;
      }
      // energy balance of node i
      double diag_T = 0;
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const std::int64_t k = graph.adj[e];
        F[rt] += h[e] * (T[k] - T[i]) / la;
        diag_T -= h[e] / la;
        trip.emplace_back(rt, ti(k), h[e] / la);
      }
      const double hb = la * heat.bulk(i, gas[i]), hs = bottom_link(i);
      F[rt] += (hb * (hp.air_temperature_K - T[i]) + hs * (hp.bottom_K - T[i]) + bottom_flux(i)) / la;
      diag_T -= (hb + hs) / la;
      trip.emplace_back(rt, rt, diag_T);
      if (!gas[i]) {
        // its menisci's latent heat
        double evap = graph.bulk_from_wet(i) * (hp.bulk_u - u[i]), out = graph.bulk_from_wet(i);
        for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
          const std::int64_t k = graph.adj[e];
          if (!gas[k]) continue;
          evap += graph.from_wet(e) * (u[k] - u[i]);
          out += graph.from_wet(e);
          trip.emplace_back(rt, k, -L * graph.from_wet(e) / la);
        }
        F[rt] -= L * evap / la;
        if (out != 0) trip.emplace_back(rt, i, L * out / la);
        // its meniscus: u_i = u*(T_i)
        F[i] = us[i] - u[i];
        trip.emplace_back(i, i, -1.0);
        trip.emplace_back(i, rt, dus[i]);
        continue;
      }
      // vapour balance of gas node i
      double diag_u = -graph.bulk[i] / c;
      F[i] += graph.bulk[i] * (hp.bulk_u - u[i]) / c;
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const std::int64_t k = graph.adj[e];
        const double g = gas[k] ? graph.g[e] : graph.to_wet(e);
        F[i] += g * (u[k] - u[i]) / c;
        diag_u -= g / c;
        trip.emplace_back(i, k, g / c);
      }
      trip.emplace_back(i, i, diag_u);
    }
  };
  HeatSolution sol;
  Eigen::SparseMatrix<double> Jnow(size, size);
  auto factorise = [&] {
    J_ = Jnow;  // UmfPackLU keeps a reference to the matrix it factorised
    lu_.compute(J_);
    if (lu_.info() != Eigen::Success)
      throw Error(fmt::format("the coupled vapour and heat balance could not be factorised ({} unknowns)", size));
    ++sol.factorisations;
  };
  bool refactor = true;
  double last_update = std::numeric_limits<double>::infinity();
  for (int it = 1;; ++it) {
    assemble();
    Jnow.setFromTriplets(trip.begin(), trip.end());
    const Eigen::VectorXd rhs = -F;
    // Newton with the Jacobian of this jump's first step kept while it contracts by 10x or
    // more (a chord step costs one solve with the factor); a factor of an earlier jump is
    // not kept: the emptied pore changes its rows too much (BiCGSTAB preconditioned with it
    // took 8-15 iterations per step, slower than a fresh factor, measured on the fixture)
    if (refactor) factorise();
    const Eigen::VectorXd dx = lu_.solve(rhs);
    if (!dx.allFinite()) throw Error("the coupled vapour and heat balance gave a non-finite update");
    // no wet node beyond boiling (u*(T) has no value there, and the fit of p_v*(T) turns
    // over far above it): a step that would take one past half its distance to boiling is
    // shortened. The solution stays below: the Stefan flux grows without bound as p_v* -> P.
    double step = 1.0;
    for (std::int64_t i = 0; i < n; ++i)
      if (!gas[i] && dx[ti(i)] > 0) {
        const double room = 0.5 * (hp.boiling_K - T[i]);
        if (dx[ti(i)] > room) step = std::min(step, room / dx[ti(i)]);
      }
    double worst_T = 0, worst_u = 0, u_scale = 0;
    for (std::int64_t i = 0; i < n; ++i) {
      T[i] += step * dx[ti(i)];
      u[i] += step * dx[i];
      worst_T = std::max(worst_T, std::abs(step * dx[ti(i)]));
      worst_u = std::max(worst_u, std::abs(step * dx[i]));
      if (!gas[i]) u_scale = std::max(u_scale, std::abs(us[i] - hp.bulk_u));
    }
    sol.newton_iterations = it;
    refactor = step < 1.0 || worst_T > 0.1 * last_update;
    last_update = worst_T;
    if (step == 1.0 && worst_T <= kUpdateTolerance * hp.air_temperature_K && worst_u <= kUpdateTolerance * (u_scale > 0 ? u_scale : 1.0))
      break;
    if (it == kMaxNewton)
      throw Error(fmt::format("the coupled vapour and heat balance did not converge in {} Newton iterations (last "
                              "update {:.3g} K, {:.3g} in u)",
                              kMaxNewton, worst_T, worst_u));
  }
  // the converged state: wet nodes at u*(T), and the two sides of the energy balance
  for (std::int64_t i = 0; i < n; ++i)
    if (!gas[i]) u[i] = hp.wet_u(T[i]);
  for (std::int64_t i = 0; i < n; ++i) {
    sol.heat_in_W += la * heat.bulk(i, gas[i]) * (hp.air_temperature_K - T[i]) +
                     bottom_link(i) * (hp.bottom_K - T[i]) + bottom_flux(i);
    if (gas[i]) continue;
    double evap = graph.bulk_from_wet(i) * (hp.bulk_u - u[i]);
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e)
      if (gas[graph.adj[e]]) evap += graph.from_wet(e) * (u[graph.adj[e]] - u[i]);
    sol.latent_out_W += L * evap;
  }
  return sol;
}

}  // namespace poredry::drying
