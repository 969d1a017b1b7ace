// The dimensionless numbers of a scene (DESIGN.md section 9): which physics it requires.
#include <algorithm>
#include <cmath>
#include <limits>

#include "poredry/drying.hpp"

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
