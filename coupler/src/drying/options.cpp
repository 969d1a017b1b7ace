// The checks of DryingOptions: every impossible value refused with its key and what to do.
#include <cmath>

#include <fmt/format.h>

#include "poredry/drying_options.hpp"
#include "poredry/error.hpp"

namespace poredry {
namespace {
void positive(double v, const char* key, const char* unit) {
  if (!(v > 0) || !std::isfinite(v)) throw Error(fmt::format("{} = {}: must be a positive number ({})", key, v, unit));
}
}  // namespace

void DryingOptions::validate_environment() const {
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
}

void DryingOptions::validate_physics() const {
  if (gravity && !(gravity_m_s2 >= 0 && std::isfinite(gravity_m_s2)))
    throw Error(fmt::format("[physics] gravity_m_s2 = {}: must be a finite number >= 0 (it acts along -z)", gravity_m_s2));
  if (viscosity && !(liquid_viscosity_Pa_s > 0 && std::isfinite(liquid_viscosity_Pa_s)))
    throw Error(fmt::format("[liquid] viscosity_Pa_s = {}: must be a finite number > 0 with [physics] viscosity on",
                            liquid_viscosity_Pa_s));
  if (heat) validate_heat();
}

void DryingOptions::validate_heat() const {
  if (vapour_pressure_Pa > 0)
    throw Error(fmt::format("[physics] heat needs p_v*(T): [liquid] vapour_pressure_Pa = {} fixes it at one "
                            "value; leave it out (water, Buck 1996)",
                            vapour_pressure_Pa));
  if (!(held_temperature_tolerance >= 0 && held_temperature_tolerance <= 1))
    throw Error(fmt::format("[heat] held_temperature_tolerance = {}: must be in [0, 1] (a share of the evaporation "
                            "rate; 0 solves vapour and heat together at every jump)",
                            held_temperature_tolerance));
  positive(air_conductivity_W_m_K, "[heat] air_conductivity_W_m_K", "W/(m K)");
  positive(solid_conductivity_W_m_K, "[heat] solid_conductivity_W_m_K", "W/(m K)");
  positive(liquid_conductivity_W_m_K, "[heat] liquid_conductivity_W_m_K", "W/(m K)");
  positive(latent_heat_J_kg, "[heat] latent_heat_J_kg", "J/kg");
  if (heat_bottom == HeatBottom::temperature && water_saturation_pressure(bottom_temperature_K) >= pressure_Pa)
    throw Error(fmt::format("[heat] bottom_temperature_K = {}: water boils there under pressure_Pa = {} (at {:.2f} "
                            "K); choose a lower temperature",
                            bottom_temperature_K, pressure_Pa, water_boiling_temperature(pressure_Pa)));
}

void DryingOptions::validate_solver() const {
  if (jumps_per_solve < 1) throw Error(fmt::format("[solver] jumps_per_solve = {}: must be >= 1", jumps_per_solve));
  if (mode == SolverMode::local && (local_hops < 1 || full_solve_every < 1))
    throw Error(fmt::format("[solver] local_hops = {} and full_solve_every = {}: both must be >= 1", local_hops,
                            full_solve_every));
  if (mode == SolverMode::compensated && local_hops < 1)
    throw Error(fmt::format("[solver] local_hops = {}: must be >= 1", local_hops));
  if (!(held_flux_tolerance >= 0 && held_flux_tolerance <= 1))
    throw Error(fmt::format("[solver] held_flux_tolerance = {}: must be in [0, 1] (a share of the evaporation rate; "
                            "0.1 by default)",
                            held_flux_tolerance));
  if (!(amg_flux_tolerance >= 0 && amg_flux_tolerance <= 0.5))
    throw Error(fmt::format("[solver] amg_flux_tolerance = {}: must be in [0, 0.5] (a share of the evaporation rate; "
                            "0.1 by default, 0 solves to 1e-6 of the drive)",
                            amg_flux_tolerance));
  if (full_solver == FullSolver::amg && (mode == SolverMode::exact || mode == SolverMode::reference))
    throw Error(fmt::format("[solver] full_solver = \"amg\" is for the approximate modes (\"batched\", \"local\", "
                            "\"compensated\"); mode = \"{}\" solves with its factor at every jump",
                            to_string(mode)));
  if (amg_ranks < 1 || amg_ranks > 64)
    throw Error(fmt::format("[solver] amg_ranks = {}: must be in [1, 64] (the processes of the amg full solves)",
                            amg_ranks));
  if (amg_ranks > 1 && full_solver != FullSolver::amg)
    throw Error(fmt::format("[solver] amg_ranks = {} splits the amg full solves between processes: it needs "
                            "full_solver = \"amg\" (the factor's solves run on one)",
                            amg_ranks));
  if (jumps_per_solve > 1 && mode != SolverMode::batched)
    throw Error(fmt::format("[solver] jumps_per_solve = {} needs mode = \"batched\" (exact and reference solve at "
                            "every jump)",
                            jumps_per_solve));
}

void DryingOptions::validate() const {
  validate_environment();
  validate_physics();
  validate_solver();
}

}  // namespace poredry
