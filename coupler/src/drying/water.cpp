// Water's saturation pressure, its boiling point, and the free-surface and wet-bulb relations.
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/numerics.hpp"

namespace poredry {

double water_saturation_pressure(double T) {
  // Buck (1996) over liquid water: 2338.4 Pa at 20 C, 101.31 kPa at 100 C
  double c = T - 273.15;
  return 611.21 * std::exp((18.678 - c / 234.5) * (c / (257.14 + c)));
}

double water_boiling_temperature(double P) {
  // 700 K is far above water's critical point: the bracket holds every pressure Buck covers
  return bisect(kBuckLowestTemperature_K, 700.0, [&](double T) { return water_saturation_pressure(T) < P; });
}

double free_surface_rate(const DryingOptions& opt, double top_area) {
  const double c = opt.vapour_conductance_factor();
  return top_area * c / opt.boundary_layer_thickness_m * (0.0 - opt.vapour_u(opt.saturation_pressure()));
}

double wet_bulb_temperature(const DryingOptions& opt) {
  if (opt.vapour_pressure_Pa > 0) return std::numeric_limits<double>::quiet_NaN();
  const double T = opt.temperature_K;
  const double vapour = opt.latent_heat_J_kg * opt.vapour_conductance_factor();
  const double P = opt.pressure_Pa, pinf = opt.bulk_vapour_pressure();  // the air's, at T_air
  // does a surface at Ts gain more heat from the air than its evaporation takes? Yes at the
  // bracket's cold end (below the dew point it even condenses), no at T_air in unsaturated
  // air: the balance lies between. The vapour variable is vapour_u's, with the air's p_v,inf.
  auto gains_heat = [&](double Ts) {
    const double pv = water_saturation_pressure(Ts);
    return opt.air_conductivity_W_m_K * (T - Ts) > vapour * (0.0 - vapour_u(pv, pinf, P, opt.stefan));
  };
  return bisect(kBuckLowestTemperature_K, T, gains_heat);
}

double DryingOptions::saturation_pressure() const {
  return vapour_pressure_Pa > 0 ? vapour_pressure_Pa : water_saturation_pressure(temperature_K);
}

}  // namespace poredry
