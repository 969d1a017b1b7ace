// The dimensionless numbers of a scene (docs/theory.md §9): which physics it requires.
#include <algorithm>
#include <cmath>
#include <limits>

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

// Hydraulic conductance of the saturated sample between its bottom and its open top,
// m^3/(s Pa): throat conductances g = pi r^4 / (8 mu L) over the open throats.
double sample_hydraulic_conductance(const Network& net, double mu) {
  std::vector<double> g(net.n_throats(), 0.0);
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    const double r = net.throat_radius[t];
    if (net.throat_open(t) && r > 0)
      g[t] = M_PI * std::pow(r, 4) / (8 * mu * net.throat_length[t]);
  }
  return sample_conductance(net, g);
}

}  // namespace

SceneAnalysis analyse_scene(const Network& net, const DryingOptions& opt) {
  SceneAnalysis a;
  a.sample_height_m = net.box_hi[2] - net.box_lo[2];
  // a network from another tool may not know the hull of its cells: its box is the sample
  double box_volume = 1;
  for (int d = 0; d < 3; ++d) box_volume *= net.box_hi[d] - net.box_lo[d];
  const double bulk = net.hull_volume > 0 ? net.hull_volume : box_volume;
  a.porosity = bulk > 0 ? net.void_volume / bulk : 0.0;
  std::vector<double> pe, radius;
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_open(t) && net.throat_radius[t] > 0) {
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
  a.bruggeman_diffusivity_ratio = std::pow(eps, 1.5);
  a.network_diffusivity_ratio = dry_effective_diffusivity(net).ratio;
  // the network's own value where it has one (a network without a path from bottom to top
  // has none): the Bruggeman estimate is 1.5 x too high on random sphere packings
  const double d_eff = a.network_diffusivity_ratio > 0 ? a.network_diffusivity_ratio : a.bruggeman_diffusivity_ratio;
  a.boundary_layer_to_sample_resistance = opt.boundary_layer_thickness_m / (a.sample_height_m / d_eff);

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
