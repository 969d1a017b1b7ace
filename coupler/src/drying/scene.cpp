// The dimensionless numbers of a scene (DESIGN.md section 9): which physics it requires.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "poredry/drying.hpp"
#include "poredry/error.hpp"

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

// Hydraulic conductance of the saturated sample between its bottom (the pores of the z-lo
// wall; without wall flags, the lowest pores) and its open top, m^3/(s Pa): the Laplace
// problem of the liquid pressure over the open throats, g = pi r^4 / (8 mu L), p = 1 Pa at
// the bottom and 0 at the top, solved for the pores in between that either side reaches.
double sample_hydraulic_conductance(const Network& net, double mu) {
  const std::size_t np = net.n_pores();
  std::vector<std::int8_t> fixed(np, -1);  // -1 free, 0 top (p = 0), 1 bottom (p = 1)
  const std::vector<std::uint8_t> bottom = bottom_pores(net);
  for (std::size_t p = 0; p < np; ++p) {
    if (bottom[p]) fixed[p] = 1;
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) fixed[p] = 0;  // a pore on both is open
  }
  std::vector<std::vector<std::pair<std::size_t, double>>> nb(np);
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    const double r = net.throat_radius[t];
    if (!(net.throat_area[t] > 0 && r > 0 && std::isfinite(net.throat_entry_pressure[t]))) continue;
    const double g = M_PI * std::pow(r, 4) / (8 * mu * net.throat_length[t]);
    auto [a, b] = net.throat_conns[t];
    nb[a].push_back({static_cast<std::size_t>(b), g});
    nb[b].push_back({static_cast<std::size_t>(a), g});
  }
  // the free pores a fixed one reaches (others would make the system singular)
  std::vector<std::int64_t> index(np, -1);
  std::vector<std::size_t> free_pores, stack;
  std::vector<std::uint8_t> seen(np, 0);
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] >= 0) seen[p] = 1, stack.push_back(p);
  while (!stack.empty()) {
    const std::size_t p = stack.back();
    stack.pop_back();
    for (auto [q, g] : nb[p])
      if (!seen[q]) {
        seen[q] = 1;
        index[q] = static_cast<std::int64_t>(free_pores.size());
        free_pores.push_back(q);
        stack.push_back(q);
      }
  }
  const std::int64_t n = static_cast<std::int64_t>(free_pores.size());
  std::vector<double> pressure(np, 0.0);
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] == 1) pressure[p] = 1.0;
  if (n > 0) {
    std::vector<Eigen::Triplet<double>> t;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
    for (std::int64_t r = 0; r < n; ++r) {
      double diag = 0;
      for (auto [q, g] : nb[free_pores[r]]) {
        diag += g;
        if (index[q] >= 0) t.emplace_back(r, index[q], -g);
        else b[r] += g * pressure[q];
      }
      t.emplace_back(r, r, diag);
    }
    Eigen::SparseMatrix<double> a(n, n);
    a.setFromTriplets(t.begin(), t.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
    if (ldlt.info() != Eigen::Success) throw Error("scene analysis: the liquid pressure problem could not be factorised");
    const Eigen::VectorXd x = ldlt.solve(b);
    for (std::int64_t r = 0; r < n; ++r) pressure[free_pores[r]] = x[r];
  }
  double q_top = 0;  // flow into the top pores at 1 Pa over the sample
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] == 0)
      for (auto [q, g] : nb[p]) q_top += g * (pressure[q] - pressure[p]);
  return q_top;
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

  a.wet_bulb_temperature_K = wet_bulb_temperature(opt);
  if (std::isfinite(a.wet_bulb_temperature_K)) {
    DryingOptions cold = opt;
    cold.vapour_pressure_Pa = water_saturation_pressure(a.wet_bulb_temperature_K);
    // the air (p_v,inf = RH p_v*(T_air)) is the same; only the surface is colder
    a.wet_bulb_rate_factor = vapour_u(cold.vapour_pressure_Pa, pinf, P, opt.stefan) / vapour_u(pv, pinf, P, opt.stefan);
  }

  const double top_area = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
  const double k = sample_hydraulic_conductance(net, opt.liquid_viscosity_Pa_s);
  const double flow = free_surface_rate(opt, top_area) / opt.liquid_density_kg_m3;  // m^3/s
  a.viscous_pressure_drop_Pa = k > 0 ? flow / k : std::numeric_limits<double>::infinity();
  a.capillary_number = spread > 0                      ? a.viscous_pressure_drop_Pa / spread
                       : a.viscous_pressure_drop_Pa > 0 ? std::numeric_limits<double>::infinity()
                                                        : 0.0;
  return a;
}

}  // namespace poredry
