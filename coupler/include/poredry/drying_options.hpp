#pragma once
// The options of a drying run (docs/theory.md §3–6) and the water and free-surface relations they
// define. Plain values, filled from the config (io/config.cpp documents every key, and its
// schema holds every default that these initialisers repeat; a test keeps the two equal).
#include <array>
#include <cmath>
#include <cstdint>

#include "poredry/choices.hpp"
#include "poredry/network.hpp"

namespace poredry {

enum class BoundaryLayerModel { grid, column };
inline constexpr std::array<Choice<BoundaryLayerModel>, 2> kBoundaryLayerModels{
    {{BoundaryLayerModel::grid, "grid"}, {BoundaryLayerModel::column, "column"}}};
enum class SolverMode { exact, reference, batched, local, compensated };
// how the approximate modes solve the whole field: the row-add factor, or multigrid-
// preconditioned conjugate gradients (no factor to keep up at every jump)
enum class FullSolver { factor, amg };
inline constexpr std::array<Choice<FullSolver>, 2> kFullSolvers{{{FullSolver::factor, "factor"}, {FullSolver::amg, "amg"}}};
inline constexpr std::array<Choice<SolverMode>, 5> kSolverModes{{{SolverMode::exact, "exact"},
                                                                 {SolverMode::reference, "reference"},
                                                                 {SolverMode::batched, "batched"},
                                                                 {SolverMode::local, "local"},
                                                                 {SolverMode::compensated, "compensated"}}};
// Where a wet interface pore's meniscus sits for the vapour (docs/theory.md §5.3): at its
// centre (the paper's Eq. 1, links of full centre-to-centre length) or in the throat to its
// gas neighbour (links from the gas node's centre to the facet, network throat_centre_to_facet;
// a surface pore's at its open face).
enum class MeniscusPosition { pore_centre, throat };
inline constexpr std::array<Choice<MeniscusPosition>, 2> kMeniscusPositions{
    {{MeniscusPosition::pore_centre, "pore_centre"}, {MeniscusPosition::throat, "throat"}}};
inline const char* to_string(MeniscusPosition m) { return choice_name(kMeniscusPositions, m); }
// What the sample's bottom (z-lo) face does with heat ([heat] bottom): nothing, a support
// held at bottom_temperature_K, or a heat flux bottom_heat_flux_W_m2 into the sample.
enum class HeatBottom { adiabatic, temperature, flux };
inline constexpr std::array<Choice<HeatBottom>, 3> kHeatBottoms{
    {{HeatBottom::adiabatic, "adiabatic"}, {HeatBottom::temperature, "temperature"}, {HeatBottom::flux, "flux"}}};
inline const char* to_string(HeatBottom b) { return choice_name(kHeatBottoms, b); }
inline const char* to_string(SolverMode m) { return choice_name(kSolverModes, m); }
inline const char* to_string(FullSolver s) { return choice_name(kFullSolvers, s); }
inline const char* to_string(BoundaryLayerModel m) { return choice_name(kBoundaryLayerModels, m); }

// The vapour variable (docs/theory.md §3.1): the balance
// is linear in u = ln((P - p_v) / (P - p_v,inf)), or in u = -(p_v - p_v,inf) / P for linear
// Fick diffusion; both are 0 in the bulk air, so that u keeps the digits of the driving
// difference in humid air.
inline double vapour_u(double pv, double pinf, double P, bool stefan) {
  return stefan ? std::log1p((pinf - pv) / (P - pinf)) : -(pv - pinf) / P;
}

// Physics and numerics of a drying run; filled from the [environment], [liquid], [vapour],
// [boundary_layer] and [solver] tables of the config (io/config.cpp documents each key).
struct DryingOptions {
  double temperature_K = 293.15;
  double pressure_Pa = 101325.0;
  double relative_humidity = 0.0;
  double surface_tension_N_m = kWaterSurfaceTension_N_m;
  double liquid_density_kg_m3 = 998.2;
  double vapour_pressure_Pa = 0.0;  // 0: from temperature_K (water, Buck 1996)
  double diffusivity_m2_s = 2.5e-5;
  bool stefan = true;
  MeniscusPosition meniscus = MeniscusPosition::pore_centre;
  double molar_mass_kg_kmol = 18.015;
  double gas_constant_J_kmol_K = 8314.46;
  BoundaryLayerModel boundary_layer = BoundaryLayerModel::grid;
  double boundary_layer_thickness_m = 1.0e-3;
  double boundary_layer_cell_size_m = 0.0;  // 0: twice the mean pore-to-pore distance
  SolverMode mode = SolverMode::exact;
  int jumps_per_solve = 1;
  // local: after a jump only the gas nodes within local_hops of the emptied pore are
  // re-solved (the rest held), and the whole field every full_solve_every jumps
  int local_hops = 4;
  int full_solve_every = 10;
  // compensated: local re-solves as in local, and a full solve once the flux they handed to
  // their held rings since the last one (the far field they leave out) exceeds this share
  // of the evaporation rate; in between, the drying clock runs at the rate the far field
  // would add (the held flux times the share of it the wet pores took up at the last full
  // solve). 0: a full solve at every jump that holds any flux (the exact drying).
  double held_flux_tolerance = 0.1;
  // batched, local and compensated: how their full solves are made (exact and reference
  // need the factor)
  FullSolver full_solver = FullSolver::factor;
  // full_solver = amg: its conjugate gradients stop once the flux imbalance they leave (the
  // vapour the nodes gain or lose that they should not, summed) is at most this share of the
  // evaporation rate and of the imbalance the solve started from, or at 1e-6 of the drive.
  // 0: at 1e-6 of the drive alone (as the factor's solves to round-off).
  double amg_flux_tolerance = 0.1;
  // full_solver = amg: the processes its solves run on (the rows split between them in
  // nested-dissection order). More than 1 needs `mpirun -np amg_ranks poredry dry`; the
  // drying then depends on it within the flux tolerance (Gauss-Seidel within each process's
  // rows, Jacobi between them), not on the number of ranks the run was started with.
  int amg_ranks = 1;
  // threads of the row-add solver's backward solve (0: every core of the machine); the
  // result does not depend on it
  int solver_threads = 0;
  // exact mode: a solve also prepares the fields after the next `lookahead` forecast pores
  // empty (one pass over the factor for all of them), and the jumps that empty those pores
  // take their fields from it without a solve. The same drying to round-off; 0 turns it off.
  int lookahead = 7;
  // physics beyond the paper's assumptions, off by default ([physics] in the config)
  bool kelvin = false;         // meniscus vapour pressure p_v* exp(p_l M / (rho R T)), p_l < 0
  bool gravity = false;        // hydrostatic liquid pressure in the invasion thresholds
  double gravity_m_s2 = 9.81;  // along -z
  // viscous flow in each liquid cluster (docs/theory.md §5.5): Poiseuille throats carry the
  // evaporated liquid from the cluster's weakest meniscus to the others, and a pore fails
  // on its threshold less the viscous drop to it
  bool viscosity = false;
  // evaporative cooling (docs/theory.md §5.4): temperature per node, each meniscus at
  // p_v*(T) and taking the latent heat of its evaporation, heat from the air through the
  // boundary layer and by conduction through the aggregate
  bool heat = false;
  // heat: the menisci hold the temperatures of one coupled vapour-heat solve until the
  // evaporation rate has moved by this share of the rate it was solved at; in between the
  // mode's own vapour solves run with every wet pore at u*(T) of its held temperature.
  // 0: the coupled solve at every jump (the exact heat model).
  double held_temperature_tolerance = 0.0;
  bool auto_physics = false;   // model = "auto": kelvin, gravity and viscosity as analyse_scene says
  // properties the scene analysis weighs heat and liquid flow with (docs/theory.md §9)
  double air_conductivity_W_m_K = 0.0257;  // lambda of the air in the boundary layer
  double latent_heat_J_kg = 2.454e6;       // Delta h_v of water at 20 C
  double solid_conductivity_W_m_K = 1.0;     // the particles (glass)
  double liquid_conductivity_W_m_K = 0.598;  // water at 20 C
  HeatBottom heat_bottom = HeatBottom::adiabatic;
  double bottom_temperature_K = 293.15;
  double bottom_heat_flux_W_m2 = 0.0;  // into the sample
  double liquid_viscosity_Pa_s = 1.002e-3;  // mu of water at 20 C

  double saturation_pressure() const;  // p_v*, Pa
  // c = delta P M / (R T) of the air: a link's vapour flux is c A / L (u_j - u_i), kg/s
  double vapour_conductance_factor() const {
    return diffusivity_m2_s * pressure_Pa * molar_mass_kg_kmol / (gas_constant_J_kmol_K * temperature_K);
  }
  double bulk_vapour_pressure() const { return relative_humidity * saturation_pressure(); }
  // u of poredry::vapour_u for this run's air, and its inverse
  double vapour_u(double pv) const { return poredry::vapour_u(pv, bulk_vapour_pressure(), pressure_Pa, stefan); }
  double vapour_pv(double u) const {
    const double pinf = bulk_vapour_pressure();
    return stefan ? pressure_Pa - (pressure_Pa - pinf) * std::exp(u) : pinf - u * pressure_Pa;
  }
  // Kelvin: p_v = p_v* exp(p_l / kelvin_pressure_Pa()) over a meniscus of liquid pressure
  // p_l (< 0 under suction); rho R T / M, Pa (1.35e8 Pa for water at 20 C)
  double kelvin_pressure_Pa() const {
    return liquid_density_kg_m3 * gas_constant_J_kmol_K * temperature_K / molar_mass_kg_kmol;
  }
  // Throws poredry::Error naming the key when a value is impossible.
  void validate() const;

 private:
  void validate_environment() const;
  void validate_physics() const;
  void validate_heat() const;
  void validate_solver() const;
};

// Evaporation rate of a free liquid surface of area top_area under the boundary layer, kg/s
// (docs/theory.md §3.3: E0 = A_top (delta / s_BL) P M / (R T) (u_inf - u*), u of vapour_u).
double free_surface_rate(const DryingOptions& opt, double top_area_m2);

// The temperature a wet surface settles at when the heat of evaporation comes only from the
// air through the boundary layer (docs/theory.md §5.4), K: lambda (T_air - T_s) = Delta h_v
// delta P M / (R T_air) (u_inf - u*(T_s)), the same layer for heat and vapour, gas
// properties at T_air, water's p_v*(T_s). NaN when p_v* is given as a number (no p_v*(T)).
double wet_bulb_temperature(const DryingOptions& opt);

// The boundary-layer grid's default lateral cell size: twice the mean pore-to-pore
// distance (about one mean particle diameter in a dense packing), m. Drying::options()
// reports the size a run used.
double default_cell_size_m(const Network& net);

// Saturation vapour pressure of water over liquid, Pa (Buck 1996, fitted from -40 C up:
// 2338.4 Pa at 20 C). docs/theory.md, defaults.
inline constexpr double kBuckLowestTemperature_K = 233.15;
double water_saturation_pressure(double temperature_K);
// Boiling temperature of water at pressure P, K (the inverse of the above).
double water_boiling_temperature(double pressure_Pa);

}  // namespace poredry
