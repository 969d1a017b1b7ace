#pragma once
// Drying of a pore network by invasion percolation driven by vapour diffusion (with Stefan
// correction) through the gas-filled pores and a boundary layer, one Haines jump at a time
// (theory.md §3–4): isothermal and inviscid as in the paper, or with evaporative
// cooling and viscous flow in the liquid (section 9). Knows the network, nothing after it.
#include <mpi.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "poredry/choices.hpp"
#include "poredry/network.hpp"
#include "poredry/numerics.hpp"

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
// Where a wet interface pore's meniscus sits for the vapour (theory.md §5.3): at its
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

// The vapour variable (theory.md §3.1): the balance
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
  // local and batched without Kelvin: between full solves the cluster rates are carried
  // and only the pores the last jump touched are summed again. Not a config key (the two
  // agree to round-off); false sums every rate afresh at every jump, for the tests.
  bool incremental_rates = true;
  // with incremental rates and no viscosity, a cluster's entry pore empties at a time known
  // when its drain starts: a heap of those times, not a pass over every live cluster at
  // every jump. Not a config key either (the same drying to round-off); false, for the tests.
  bool lazy_draining = true;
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
  // viscous flow in each liquid cluster (theory.md §5.5): Poiseuille throats carry the
  // evaporated liquid from the cluster's weakest meniscus to the others, and a pore fails
  // on its threshold less the viscous drop to it
  bool viscosity = false;
  // evaporative cooling (theory.md §5.4): temperature per node, each meniscus at
  // p_v*(T) and taking the latent heat of its evaporation, heat from the air through the
  // boundary layer and by conduction through the aggregate
  bool heat = false;
  bool auto_physics = false;   // model = "auto": kelvin, gravity and viscosity as analyse_scene says
  // properties the scene analysis weighs heat and liquid flow with (theory.md §9)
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
};

// Evaporation rate of a free liquid surface of area top_area under the boundary layer, kg/s
// (theory.md §3.3: E0 = A_top (delta / s_BL) P M / (R T) (u_inf - u*), u of vapour_u).
double free_surface_rate(const DryingOptions& opt, double top_area_m2);

// The temperature a wet surface settles at when the heat of evaporation comes only from the
// air through the boundary layer (theory.md §5.4), K: lambda (T_air - T_s) = Delta h_v
// delta P M / (R T_air) (u_inf - u*(T_s)), the same layer for heat and vapour, gas
// properties at T_air, water's p_v*(T_s). NaN when p_v* is given as a number (no p_v*(T)).
double wet_bulb_temperature(const DryingOptions& opt);

// The boundary-layer grid's default lateral cell size: twice the mean pore-to-pore
// distance (about one mean particle diameter in a dense packing), m. Drying::options()
// reports the size a run used.
double default_cell_size_m(const Network& net);

// Saturation vapour pressure of water over liquid, Pa (Buck 1996, fitted from -40 C up:
// 2338.4 Pa at 20 C). theory.md, defaults.
inline constexpr double kBuckLowestTemperature_K = 233.15;
double water_saturation_pressure(double temperature_K);
// Boiling temperature of water at pressure P, K (the inverse of the above).
double water_boiling_temperature(double pressure_Pa);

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

// One Haines jump (or, batched, one vapour solve) of the drying.
struct JumpRecord {
  std::int64_t step = 0;
  double time_s = 0;                   // drying time at the end of the step
  double saturation = 0;               // liquid volume / pore volume
  double evaporation_rate_kg_s = 0;    // total, during the step
  std::int64_t n_clusters = 0;         // after the step
  std::int64_t emptied_pore = -1;      // the (first) pore that emptied
  std::int64_t n_emptied = 0;          // pores emptied in this step (ties)
  // heat: mean and least temperature of the evaporating menisci during the step, K (NaN off)
  double meniscus_temperature_mean_K = std::nan("");
  double meniscus_temperature_min_K = std::nan("");
};

// The vapour problem as solved at one step: nodes are pores 0..N-1, then boundary-layer
// nodes N..N+B-1.
// The vapour problem as solved, complete (docs/formats.md): with u = ln((P - p_v) /
// (P - p_v,inf)) (stefan) or u = -(p_v - p_v,inf) / P (linear Fick), every solved node i has
// sum_j g_ij (u_j - u_i) + g_bulk,i (0 - u_i) = 0, the bulk air above the layer at u = 0.
struct VapourProblem {
  std::vector<std::array<std::int64_t, 2>> conns;
  std::vector<double> conductance;   // kg/s per unit of u
  std::vector<double> pv;            // Pa, per node
  std::vector<std::uint8_t> dirichlet;  // 1: fixed (wet pore at p_v*), 0: solved
  std::vector<double> bulk_conductance;  // kg/s per unit of u, per node, to the bulk air (0: none)
  double bulk_pv_Pa = 0;             // p_v,inf of the bulk air
  double pressure_Pa = 0;            // total pressure P of the transform
  bool stefan = true;                // which transform u(p_v)
};

// Everything a drying run needs to continue (a checkpoint): the clusters, thresholds and
// the solver's factor are rebuilt from it.
// What the vapour solver spent and how big its factor is (run summary, benchmarks).
struct SolverStats {
  std::string ordering;              // fill-reducing ordering of the factor ("" without one)
  std::int64_t factor_nonzeros = 0;  // of L now (a row-add factor grows as nodes turn to gas)
  double factorise_s = 0, update_s = 0, solve_s = 0;
  std::int64_t solves = 0, updates = 0;
  int threads = 1;  // of the backward solve (1 when its tree has no balanced split)
  // exact mode's lookahead: solves that started a block (a pass over the factor), and
  // solves the block answered (the nodes turned to gas were among the forecast ones)
  std::int64_t lookahead_blocks = 0, lookahead_hits = 0;
};

struct DryingState {
  double time_s = 0, evaporated_kg = 0, evaporated_compensation_kg = 0, liquid_total_m3 = 0;
  std::int64_t jumps_since_solve = 0;
  std::vector<double> liquid_volume;  // per pore, m^3
  std::vector<double> u;              // per vapour node (batched mode reuses the field)
  std::vector<std::uint8_t> gas;      // per vapour node
  std::vector<std::int64_t> changed;  // local mode: pores emptied since the last solve
  // compensated mode: the draining clock (its drains' times; the drying time runs slower
  // than it by the far-field factor; < 0: the drying time itself), the flux the local
  // re-solves held since the last full solve, kg/s, the share of it the wet pores took, and
  // the last jump's evaporation rate on the clock, kg/s (what the held flux is compared with),
  // and how many full solves have measured that share
  double clock_s = -1, held_flux_kg_s = 0, far_field_share = 0, last_rate_kg_s = 0;
  std::int64_t far_field_measures = 0;
};

class Drying {
 public:
  // solver_comm: the processes of the amg full solves, amg_ranks of them, this one rank 0
  // (the others in drying::serve_amg_solves meanwhile)
  Drying(const Network& net, const DryingOptions& opt, MPI_Comm solver_comm = MPI_COMM_SELF);
  ~Drying();
  Drying(const Drying&) = delete;
  Drying& operator=(const Drying&) = delete;

  // Advances to the next Haines jump (theory.md §4.2: t_c = rho_l V_l,entry / E_c,
  // dt the smallest); false when nothing more can happen (see stop_reason).
  bool step(JumpRecord& out);
  bool done() const;
  const std::string& stop_reason() const { return stop_reason_; }

  double time() const { return drying_time_; }
  double saturation() const;
  double liquid_mass() const;       // kg
  double evaporated_mass() const { return evaporated_.value(); }  // kg, integral of the rate
  double initial_liquid_mass() const { return initial_mass_; }
  // (initial - remaining - evaporated) / initial: 0 to round-off (theory.md §4.2's mass invariant)
  double mass_balance_error() const {
    return (initial_mass_ - liquid_mass() - evaporated_mass()) / initial_mass_;
  }
  std::int64_t n_clusters() const;
  std::int64_t n_pores() const { return static_cast<std::int64_t>(net_.n_pores()); }
  std::int64_t n_boundary_nodes() const { return n_bl_; }
  const std::vector<double>& liquid_volume() const;  // per pore, m^3
  // heat: the temperature of every pore in the current state, K (empty with heat off)
  std::vector<double> pore_temperatures() const;
  // heat: (heat in from the air - latent heat out) / latent heat out of the last solve
  double energy_balance_error() const;
  std::vector<std::int64_t> cluster_labels() const;  // -1 for empty pores
  // heat: `temperatures` (if given) gets every pore's from the same solve of the current
  // state (as pore_temperatures(), without solving it twice)
  VapourProblem vapour_problem(std::vector<double>* temperatures = nullptr) const;
  SolverStats solver_stats() const;
  // Gauge pressure of every pore (theory.md §4.1 and §7), Pa: gas 0, liquid -P_c of its cluster (with gravity plus
  // the hydrostatic head below the top face), a partial pore S times that (S its
  // saturation); a cluster without gas access has no meniscus: 0.
  std::vector<double> pore_pressures() const;
  // The same without the partial-pore weighting: the liquid's own pressure, Pa.
  std::vector<double> liquid_pressures() const;
  // Evaporation rate of a free water surface over the top face, kg/s (theory.md §3.3:
  // E0 = A_top (delta / s_BL) P M / (R T) ln((P - p_v,inf) / (P - p_v*))).
  double free_surface_rate() const;
  DryingState state() const;
  // Continues from a state of a run on the same network with the same options.
  void restore(const DryingState& state);
  // The options as run (model = "auto" resolved into kelvin and gravity).
  const DryingOptions& options() const { return opt_; }

 private:
  struct Impl;
  const Network& net_;
  DryingOptions opt_;
  MPI_Comm solver_comm_;
  std::unique_ptr<Impl> impl_;
  std::vector<double> liquid_;  // per pore, m^3; with lazy draining, at each drain's start
  mutable std::vector<double> liquid_now_;  // lazy draining: liquid_volume()'s copy
  // time_ is the clock the drains run on; drying_time_ the drying time. They are the same but
  // in the compensated mode, whose drains run on the local re-solves' rates.
  double time_ = 0, drying_time_ = 0, initial_mass_ = 0, pore_space_m3_ = 0;
  NeumaierSum evaporated_;  // kg: millions of small terms
  // m^3, kept up to date (saturation every jump without a sum). Compensated: a 100,000-particle
  // drying subtracts ~1e10 partial drains from it, and a plain double drifted by 1.4e-9 of the
  // pore space from the pores' own sum
  NeumaierSum liquid_total_;
  std::int64_t n_bl_ = 0;
  std::string stop_reason_;
  double wet_u(double p_liquid) const;
  void update_vapour_field();
  void rebuild_clusters();
  void make_solver();
  void seal_gas_pockets();  // restore: gas pores no vapour path reaches
  // the step's drainage: a pass over every cluster, or the lazy drains (DryingOptions::lazy_draining)
  bool drain_every_cluster(double& total_rate, std::vector<std::int64_t>& emptied);
  bool drain_lazily(double& total_rate, std::vector<std::int64_t>& emptied);
  void redrain_clusters();
  void start_draining(std::int64_t c);
  void stop_draining(std::int64_t c);
  void settle(std::int64_t c);
  // u of every interface pore at its meniscus' Kelvin value; pc: scratch for the clusters'
  // capillary pressures
  void kelvin_values(std::vector<double>& u, std::vector<double>& pc) const;
};

namespace drying {
// [solver] amg_ranks > 1: every process of solver_comm but rank 0 serves rank 0's amg full
// solves until rank 0 stops them (stop_amg_solves: once its drying is over, or has failed).
void serve_amg_solves(MPI_Comm solver_comm);
void stop_amg_solves(MPI_Comm solver_comm);
}  // namespace drying

}  // namespace poredry
