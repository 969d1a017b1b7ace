#pragma once
// Which physics a scene requires (docs/theory.md §9): its dimensionless numbers against their
// thresholds (`poredry scene`; model = "auto" turns on what matters).
#include <cstdint>

#include "poredry/drying_options.hpp"
#include "poredry/network.hpp"

namespace poredry {

// The dimensionless numbers of a scene and which physics terms they say matter
// (`poredry scene`; model = "auto" turns on what matters).
struct SceneAnalysis {
  double sample_height_m = 0, porosity = 0;
  std::int64_t open_throats = 0;
  double entry_pressure_p10_Pa = 0, entry_pressure_p50_Pa = 0, entry_pressure_p90_Pa = 0,
         entry_pressure_p95_Pa = 0;
  // gravity: Bo = rho g H / (P_e,90 - P_e,10), hydrostatic head over the sample against the
  // spread of the invasion thresholds
  double bond_number = 0;
  // Kelvin: l_K = 2 gamma M / (rho R T), the meniscus radius at which p_v falls by 1/e;
  // effect = (1 - exp(-P_e,95 M / (rho R T))) / (1 - RH), the relative loss of driving force
  // over the menisci of the smallest 5 % of throats
  double kelvin_length_m = 0, throat_radius_min_m = 0, throat_radius_p05_m = 0, kelvin_effect = 0;
  // Stefan: ln((P - p_inf)/(P - p_v*)) / ((p_v* - p_inf)/P), the flux gain of the Stefan flow
  double stefan_factor = 1;
  // the dry sample's effective diffusivity D_eff / delta: the network's own (dry_effective_
  // diffusivity; 0 without a path from bottom to top) and Bruggeman's eps^1.5
  double network_diffusivity_ratio = 0, bruggeman_diffusivity_ratio = 0;
  // s_BL against the dry sample's own resistance H / (D_eff / delta) (the network's D_eff,
  // Bruggeman's where the network has none)
  double boundary_layer_to_sample_resistance = 0;
  // heat: the wet-bulb temperature with heat from the air only, and the free-surface rate
  // there over the isothermal one (wet_bulb_temperature; 1 when p_v*(T) is unknown)
  double wet_bulb_temperature_K = 0, wet_bulb_rate_factor = 1;
  // viscosity: the pressure drop that carries the free-surface rate E0 / rho_l through the
  // saturated sample from its bottom to its top (throat conductances pi r^4 / (8 mu L),
  // r the entry radius), against the spread P_e,90 - P_e,10 (Metzger, Irawan & Tsotsas)
  double viscous_pressure_drop_Pa = 0, capillary_number = 0;
  static constexpr double bond_threshold = 0.1, kelvin_threshold = 0.01, stefan_threshold = 0.01;
  static constexpr double heat_threshold = 0.01, capillary_threshold = 0.1;
  bool gravity_matters() const { return bond_number > bond_threshold; }
  bool kelvin_matters() const { return kelvin_effect > kelvin_threshold; }
  bool stefan_matters() const { return stefan_factor - 1 > stefan_threshold; }
  // the isothermal rate is wrong by more than 1 % unless heat reaches the menisci otherwise
  bool heat_matters() const { return 1 - wet_bulb_rate_factor > heat_threshold; }
  bool viscosity_matters() const { return capillary_number > capillary_threshold; }
};
SceneAnalysis analyse_scene(const Network& net, const DryingOptions& opt);

}  // namespace poredry
