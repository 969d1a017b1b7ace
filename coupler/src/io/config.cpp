#include "poredry/config.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "poredry/error.hpp"
#include "poredry/files.hpp"

namespace poredry {
namespace {

// One documented key: where it lives, its default as TOML text, and how to store it.
struct Key {
  std::string table, name, default_text, doc;
  std::function<void(const toml::node&, RunConfig&, const std::string& where)> set;
};

// Counts (events, steps, jumps) stay far below what a run can reach in a lifetime; a larger
// one is a typo, and the bound keeps every product of counts inside 64 bits.
constexpr long kMaxCount = 1000000000000L;

double as_number(const toml::node& n, const std::string& where) {
  // toml++'s value<> converts between types (a bool reads as 1); the config takes none of that
  if (n.is_floating_point() || n.is_integer()) return *n.value<double>();
  throw Error(fmt::format("{}: expected a number", where));
}
long whole(const toml::node& n, const std::string& where, long minimum, long maximum = kMaxCount) {
  // only a TOML integer: 2.0 and true are not counts
  auto v = n.is_integer() ? n.value<std::int64_t>() : std::nullopt;
  if (!v) throw Error(fmt::format("{}: expected a whole number", where));
  if (*v < minimum || *v > maximum)
    throw Error(fmt::format("{} = {}: must be in [{}, {}]", where, *v, minimum, maximum));
  return static_cast<long>(*v);
}
int whole_int(const toml::node& n, const std::string& where, long minimum) {
  return static_cast<int>(whole(n, where, minimum, std::numeric_limits<int>::max()));
}
// A physical quantity with its plausible range: a value outside is a typo or a unit mistake
// (NaN and inf fail every comparison and are refused too). The bounds are wide on purpose;
// they exist so that nothing downstream divides by 5e-324 or multiplies by 1e308.
double ranged(const toml::node& n, const std::string& where, double lo, double hi, const char* unit,
              const char* hint = "") {
  const double v = as_number(n, where);
  if (!(v >= lo && v <= hi))
    throw Error(fmt::format("{} = {}: must be in [{:g}, {:g}] {}{}", where, v, lo, hi, unit, hint));
  return v;
}
double positive_ranged(const toml::node& n, const std::string& where, double lo, double hi, const char* unit,
                       const char* hint = "") {
  const double v = as_number(n, where);
  if (!(v > 0) || !std::isfinite(v))
    throw Error(fmt::format("{} = {}: must be a positive number ({}){}", where, v, unit, hint));
  if (!(v >= lo && v <= hi))
    throw Error(fmt::format("{} = {}: must be in [{:g}, {:g}] {}{}", where, v, lo, hi, unit, hint));
  return v;
}
bool as_bool(const toml::node& n, const std::string& where) {
  if (n.is_boolean()) return *n.value<bool>();
  throw Error(fmt::format("{}: expected true or false", where));
}
std::string as_string(const toml::node& n, const std::string& where) {
  if (n.is_string()) return *n.value<std::string>();
  throw Error(fmt::format("{}: expected a string in quotes", where));
}

// A string key naming one of a table's choices.
template <class E, std::size_t N>
E choice(const std::array<Choice<E>, N>& table, const toml::node& n, const std::string& where) {
  const std::string s = as_string(n, where);
  if (const auto* c = find_choice(table, s)) return c->value;
  throw Error(fmt::format("{} = \"{}\": use {}", where, s, choice_names(table)));
}

const std::vector<Key>& schema() {
  static const std::vector<Key> keys = {
      {"environment", "temperature_K", "293.15", "gas and liquid temperature [K] (isothermal drying)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.temperature_K = positive_ranged(n, w, 100.0, 2000.0, "K"); }},
      {"environment", "pressure_Pa", "101325.0", "total gas pressure P [Pa]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.pressure_Pa = positive_ranged(n, w, 1.0, 1e9, "Pa"); }},
      {"environment", "relative_humidity", "0.0", "bulk air humidity p_v,inf / p_v*, in [0, 1)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.relative_humidity = as_number(n, w); }},
      {"liquid", "surface_tension_N_m", fmt::format("{}", kWaterSurfaceTension_N_m), "surface tension gamma [N/m] (water at 20 C)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.surface_tension_N_m = c.network.surface_tension_N_m = positive_ranged(n, w, 1e-12, 10.0, "N/m"); }},
      {"liquid", "density_kg_m3", "998.2", "liquid density rho_l [kg/m^3]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.liquid_density_kg_m3 = positive_ranged(n, w, 1e-3, 1e5, "kg/m^3"); }},
      {"liquid", "vapour_pressure_Pa", "", "saturation vapour pressure p_v* [Pa]; default: water at temperature_K (Buck 1996)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.vapour_pressure_Pa = positive_ranged(n, w, 1e-12, 1e9, "Pa", " (leave the key out for water at temperature_K)"); }},
      {"liquid", "viscosity_Pa_s", "1.002e-3", "liquid viscosity mu [Pa s] (water at 20 C); `poredry scene` weighs liquid flow with it, and [physics] viscosity uses it",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.liquid_viscosity_Pa_s = positive_ranged(n, w, 1e-30, 1e9, "Pa s"); }},
      {"heat", "air_conductivity_W_m_K", "0.0257", "thermal conductivity lambda of the air in the boundary layer [W/(m K)]; `poredry scene` weighs evaporative cooling with it ([physics] heat: also the gas in emptied pores)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.air_conductivity_W_m_K = positive_ranged(n, w, 1e-9, 1e15, "W/(m K)"); }},
      {"heat", "latent_heat_J_kg", "2.454e6", "latent heat of evaporation Delta h_v [J/kg] (water at 20 C)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.latent_heat_J_kg = positive_ranged(n, w, 1.0, 1e9, "J/kg"); }},
      {"heat", "bottom", "\"adiabatic\"", "the sample's bottom (z-lo) face: \"adiabatic\", \"temperature\" (a support at "
       "bottom_temperature_K) or \"flux\" (bottom_heat_flux_W_m2 into the sample) ([physics] heat)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.heat_bottom = choice(kHeatBottoms, n, w); }},
      {"heat", "bottom_temperature_K", "293.15", "temperature of the support under the sample [K] (bottom = \"temperature\")",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.bottom_temperature_K = positive_ranged(n, w, 100.0, 2000.0, "K"); }},
      {"heat", "bottom_heat_flux_W_m2", "0.0", "heat flux into the sample through its bottom face [W/m^2] (bottom = \"flux\")",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.bottom_heat_flux_W_m2 = ranged(n, w, 0.0, 1e7, "W/m^2"); }},
      {"heat", "held_temperature_tolerance", "0.0", "the menisci hold the temperatures of a coupled vapour-heat solve "
       "until the evaporation rate has moved by this share; in between the [solver] mode's vapour solves run at those "
       "temperatures. 0: the coupled solve at every jump (exact); 0.01: a thirtieth of its cost, +0.15 % in drying time on the default scene (docs/tradeoffs.md)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.held_temperature_tolerance = ranged(n, w, 0.0, 1.0, "(a share of the evaporation rate)"); }},
      {"heat", "solid_conductivity_W_m_K", "1.0", "thermal conductivity of the particles [W/(m K)] (glass; [physics] heat)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.solid_conductivity_W_m_K = positive_ranged(n, w, 1e-6, 1e15, "W/(m K)"); }},
      {"heat", "liquid_conductivity_W_m_K", "0.598", "thermal conductivity of the liquid [W/(m K)] (water at 20 C; [physics] heat)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.liquid_conductivity_W_m_K = positive_ranged(n, w, 1e-6, 1e15, "W/(m K)"); }},
      {"vapour", "diffusivity_m2_s", "2.5e-5", "binary diffusion coefficient delta of vapour in air [m^2/s]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.diffusivity_m2_s = positive_ranged(n, w, 1e-15, 1.0, "m^2/s", "; water vapour in air is 2.5e-5"); }},
      {"vapour", "stefan", "true", "Stefan correction: solve for ln(P - p_v); false: linear Fick diffusion in p_v",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         auto v = n.is_boolean() ? n.value<bool>() : std::nullopt;
         if (!v) throw Error(fmt::format("{}: expected true or false", w));
         c.drying.stefan = *v;
       }},
      {"vapour", "meniscus", "\"pore_centre\"", "where a wet pore's meniscus meets the vapour: \"pore_centre\" (the paper's Eq. 1: a wet interface pore at p_v* at its centre) or \"throat\" (at the facet to its gas neighbour, a surface pore's at its open face: shorter links)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.meniscus = choice(kMeniscusPositions, n, w); }},
      {"vapour", "molar_mass_kg_kmol", "18.015", "molar mass of the vapour [kg/kmol]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.molar_mass_kg_kmol = positive_ranged(n, w, 1.0, 1e4, "kg/kmol", "; water is 18.015"); }},
      {"boundary_layer", "model", "\"grid\"", "\"grid\": lateral grid of gas nodes up to the thickness; \"column\": one resistance per surface pore",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         c.drying.boundary_layer = choice(kBoundaryLayerModels, n, w);
       }},
      {"boundary_layer", "thickness_m", "1.0e-3", "boundary-layer thickness s_BL above the top face [m]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.boundary_layer_thickness_m = positive_ranged(n, w, 1e-12, 100.0, "m"); }},
      {"boundary_layer", "cell_size_m", "", "lateral grid spacing [m]; default: twice the mean pore-to-pore distance",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.boundary_layer_cell_size_m = positive_ranged(n, w, 1e-12, 100.0, "m", " (leave the key out for the default)"); }},
      {"network", "entry_radius", "\"inscribed\"", "throat entry radius: \"inscribed\" (P_e = 2 gamma / r) or \"msp\" (P_e = gamma / r)",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         c.network.entry_radius = choice(kEntryRadii, n, w);
       }},
      {"network", "top", "\"surface\"", "where the sample ends at the top: \"surface\" (the aggregate's surface, the 99th percentile of the particle tops z + r; particles above it are left out) or \"lid\" (the dump's box top, for a packing under a lid that stays on: a box top above the bed fills the headspace with liquid). The coupled run has no lid and always takes \"surface\"",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.network.top = choice(kSampleTops, n, w); }},
      {"solver", "mode", "\"exact\"", "\"exact\" (CHOLMOD row-add per jump), \"reference\" (refactorise every jump), \"batched\", \"local\", \"compensated\"",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         c.drying.mode = choice(kSolverModes, n, w);
       }},
      {"solver", "local_hops", "4", "mode = \"local\" or \"compensated\": gas pores within this many throats of an emptied pore are re-solved",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.local_hops = static_cast<int>(whole(n, w, 1, 1000)); }},
      {"solver", "full_solve_every", "10", "mode = \"local\": the whole vapour field is solved every this many jumps",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.full_solve_every = whole_int(n, w, 1); }},
      {"solver", "held_flux_tolerance", "0.1", "mode = \"compensated\": the whole vapour field is solved once the flux the local re-solves held at their rings since the last full solve exceeds this share of the evaporation rate (the first three full solves at 0.15, 0.3 and 0.6 of it), in [0, 1] (0: at every jump, the exact drying)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.held_flux_tolerance = ranged(n, w, 0.0, 1.0, "(a share of the evaporation rate)"); }},
      {"solver", "full_solver", "\"factor\"", "mode = \"batched\", \"local\" or \"compensated\": the whole field by the row-add factor (\"factor\", kept up at every jump) or by conjugate gradients with algebraic multigrid (\"amg\", no factor: for large networks)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.full_solver = choice(kFullSolvers, n, w); }},
      {"solver", "amg_flux_tolerance", "0.1", "full_solver = \"amg\": a full solve stops once the vapour-flux imbalance it leaves (summed over the nodes) is at most this share of the evaporation rate and of the imbalance it started from, or at 1e-6 of the drive; in [0, 0.5] (0: at 1e-6 of the drive alone)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.amg_flux_tolerance = ranged(n, w, 0.0, 0.5, "(a share of the evaporation rate)"); }},
      {"solver", "amg_ranks", "1", "full_solver = \"amg\": the processes its full solves run on, the rows split between them in nested-dissection order; more than 1 needs `mpirun -np amg_ranks poredry dry` and changes the drying within amg_flux_tolerance (the smoother differs across the split), in [1, 64]",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.amg_ranks = static_cast<int>(whole(n, w, 1, 64)); }},
      {"solver", "jumps_per_solve", "1", "Haines jumps per vapour solve (> 1 only with mode = \"batched\")",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         c.drying.jumps_per_solve = whole_int(n, w, 1);
       }},
      {"solver", "lookahead", "7", "mode = \"exact\": pores forecast to empty next whose fields one solve prepares (0: off, at most 15); results do not depend on it",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.lookahead = static_cast<int>(whole(n, w, 0, 15)); }},
      {"solver", "threads", "0", "threads of the exact solver's backward solve (0: every core); results do not depend on it",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.solver_threads = static_cast<int>(whole(n, w, 0, 256)); }},
      {"physics", "model", "\"paper\"", "\"paper\": the paper's assumptions, kelvin, gravity and viscosity as set below; "
       "\"auto\": each on exactly when `poredry scene` says it matters (leave them out)",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         auto s = as_string(n, w);
         if (s == "paper") c.drying.auto_physics = false;
         else if (s == "auto") c.drying.auto_physics = true;
         else throw Error(fmt::format("{} = \"{}\": use \"paper\" or \"auto\"", w, s));
       }},
      {"physics", "kelvin", "false", "Kelvin effect: a meniscus with liquid pressure p_l < 0 evaporates at p_v* exp(p_l M / (rho R T))",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.kelvin = as_bool(n, w); }},
      {"physics", "gravity", "false", "gravity: hydrostatic liquid pressure rho g (z_top - z) in the invasion thresholds and pore pressures",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.gravity = as_bool(n, w); }},
      {"physics", "viscosity", "false", "viscous flow in the liquid clusters: Poiseuille throats pi r^4 / (8 mu L), and a "
       "pore fails on its threshold less the viscous pressure drop from the cluster's weakest meniscus",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.viscosity = as_bool(n, w); }},
      {"physics", "heat", "false", "evaporative cooling: a temperature per pore, each meniscus at p_v*(T) taking the latent "
       "heat, heat from the air through the boundary layer and through the aggregate ([heat] table)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.heat = as_bool(n, w); }},
      {"physics", "gravity_m_s2", "9.81", "gravitational acceleration along -z [m/s^2] (used when gravity is on)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.drying.gravity_m_s2 = ranged(n, w, 0.0, 1e4, "m/s^2"); }},
      {"coupling", "fix_id", "\"capillary\"", "ID of the script's `fix ID all external pf/callback 1 1`",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.fix_id = as_string(n, w); }},
      {"coupling", "jumps_per_event", "10", "Haines jumps between two force updates (coupling events)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.jumps_per_event = whole_int(n, w, 1); }},
      {"coupling", "mode", "\"two-way\"", "\"two-way\": the network is rebuilt from the moving particles and the liquid carried over; \"one-way\": the network of the start throughout (the paper's scheme)",
       [](const toml::node& n, RunConfig& c, const std::string& w) {
         const std::string m = as_string(n, w);
         if (m != "two-way" && m != "one-way") throw Error(fmt::format("{} = \"{}\": use \"two-way\" or \"one-way\"", w, m));
         c.coupling.two_way = m == "two-way";
       }},
      {"coupling", "relax_chunk_steps", "200", "quasi-static events: DEM steps between two kinetic-energy checks",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.relax_chunk_steps = whole_int(n, w, 1); }},
      {"coupling", "relax_max_steps", "200000", "quasi-static events: the most DEM steps one relaxation may take (reported when hit)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.relax_max_steps = whole_int(n, w, 1); }},
      {"coupling", "relax_kinetic_energy_J", "0.0", "an event's relaxation ends when the kinetic energy [J] is below this at two checks in a row (0: the packing's threshold, the script's variable ke_threshold)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.relax_kinetic_energy_J = ranged(n, w, 0.0, 1.0, "J", " (0: the packing's threshold)"); }},
      {"coupling", "rebuild_displacement", "0.05", "two-way: rebuild the network when a particle that carries a capillary force has moved this fraction of the smallest radius since the last build",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.rebuild_displacement = positive_ranged(n, w, 1e-9, 10.0, "smallest radii"); }},
      {"coupling", "one_way_force_range", "2.0", "one-way: a particle's capillary force stops acting once it is this many smallest radii from where the network was built (0: wherever it goes, the paper's scheme)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.one_way_force_range = ranged(n, w, 0.0, 1000.0, "smallest radii", " (0: no limit)"); }},
      {"coupling", "force_ramp_steps", "400", "quasi-static loading: every change of the capillary forces (an event, a rebuild) is ramped in linearly over this many DEM steps",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.force_ramp_steps = whole_int(n, w, 0); }},
      {"coupling", "rebuild_ramp_steps", "-1", "two-way: the change of the forces a network rebuild makes is ramped in over this many DEM steps (-1: force_ramp_steps)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.rebuild_ramp_steps = whole_int(n, w, -1); }},
      {"coupling", "max_rebuilds_per_event", "100", "two-way: at most this many network rebuilds during one event's relaxation (then its forces stay until the packing is at rest)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.max_rebuilds_per_event = whole(n, w, 0); }},
      {"coupling", "dem_steps_per_event", "", "replaced by the quasi-static relaxation (relax_chunk_steps, relax_max_steps): refused",
       [](const toml::node&, RunConfig&, const std::string& w) {
         throw Error(fmt::format("{}: events are quasi-static now (the DEM runs until it is at rest): remove the key, "
                                 "or set relax_chunk_steps and relax_max_steps", w));
       }},
      {"coupling", "output_every", "1", "save the state, forces and VTK every K-th event",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.output_every = whole_int(n, w, 1); }},
      {"coupling", "end_saturation", "0.0", "stop when the saturation falls to this value",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.end_saturation = ranged(n, w, 0.0, 1.0, "", "(a fraction of the pore volume)"); }},
      {"coupling", "end_time_s", "0.0", "stop after this drying time [s] (0: no limit)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.end_time_s = ranged(n, w, 0.0, 1e15, "s", " (0: no limit)"); }},
      {"coupling", "checkpoint_every", "0", "write a checkpoint (LIGGGHTS restart + drying state) every K events for --resume (0: only on Ctrl-C)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.checkpoint_every = whole(n, w, 0); }},
      {"coupling", "max_events", "0", "stop after this many coupling events (0: no limit)",
       [](const toml::node& n, RunConfig& c, const std::string& w) { c.coupling.max_events = whole(n, w, 0); }},
  };
  return keys;
}

std::string suggestion(const std::string& word, const std::vector<std::string>& choices) {
  std::string best;
  std::size_t bd = 1000;
  for (const auto& c : choices) {
    std::size_t d = edit_distance(word, c);
    if (d < bd) bd = d, best = c;
  }
  if (bd <= std::max<std::size_t>(2, word.size() / 3)) return fmt::format(" (did you mean '{}'?)", best);
  return fmt::format(" (known: {})", fmt::join(choices, ", "));
}

}  // namespace

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> d(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) d[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t prev = d[0];
    d[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t cur = d[j];
      d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] != b[j - 1])});
      prev = cur;
    }
  }
  return d[b.size()];
}


// A key set in the file that nothing reads in the chosen mode was ignored without a word: a
// user who tunes held_flux_tolerance in the exact mode believes it took effect.
static void note_unused_keys(RunConfig& cfg) {
  const DryingOptions& d = cfg.drying;
  const bool heat_possible = d.heat || d.auto_physics;
  const struct {
    const char* key;
    bool unused;
    const char* why;
  } rules[] = {
      {"solver.held_flux_tolerance", d.mode != SolverMode::compensated, "only mode = \"compensated\" reads it"},
      {"solver.full_solve_every", d.mode != SolverMode::local, "only mode = \"local\" reads it"},
      {"solver.local_hops", d.mode != SolverMode::local && d.mode != SolverMode::compensated,
       "only mode = \"local\" and \"compensated\" read it"},
      {"solver.jumps_per_solve", d.mode != SolverMode::batched, "only mode = \"batched\" reads it"},
      {"solver.lookahead", d.mode != SolverMode::exact, "only mode = \"exact\" reads it"},
      {"solver.full_solver", d.mode == SolverMode::exact || d.mode == SolverMode::reference,
       "mode = \"exact\" solves with its own factor"},
      {"solver.amg_flux_tolerance", d.full_solver != FullSolver::amg, "only full_solver = \"amg\" reads it"},
      {"heat.bottom_temperature_K", !heat_possible || d.heat_bottom != HeatBottom::temperature,
       "only [heat] bottom = \"temperature\" with heat on reads it"},
      {"heat.bottom_heat_flux_W_m2", !heat_possible || d.heat_bottom != HeatBottom::flux,
       "only [heat] bottom = \"flux\" with heat on reads it"},
      {"heat.solid_conductivity_W_m_K", !heat_possible, "only [physics] heat = true (or model = \"auto\") reads it"},
      {"heat.liquid_conductivity_W_m_K", !heat_possible, "only [physics] heat = true (or model = \"auto\") reads it"},
      {"heat.bottom", !heat_possible, "only [physics] heat = true (or model = \"auto\") reads it"},
      {"heat.held_temperature_tolerance", !heat_possible, "only [physics] heat = true (or model = \"auto\") reads it"},
      {"boundary_layer.cell_size_m", d.boundary_layer != BoundaryLayerModel::grid,
       "only [boundary_layer] model = \"grid\" reads it"},
  };
  for (const auto& r : rules) {
    const auto it = cfg.given.find(r.key);
    if (it == cfg.given.end() || !r.unused) continue;
    const std::string key = r.key;
    const auto dot = key.find('.');
    cfg.unused_keys.push_back(fmt::format("{}: [{}] {} has no effect here: {}", it->second, key.substr(0, dot),
                                          key.substr(dot + 1), r.why));
  }
}

RunConfig parse_config(const std::string& text, const std::string& source) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: {}", source, e.source().begin.line, e.source().begin.column, e.description()));
  }
  RunConfig cfg;
  std::vector<std::string> tables;
  for (const auto& k : schema())
    if (std::find(tables.begin(), tables.end(), k.table) == tables.end()) tables.push_back(k.table);
  for (auto&& [tname, tnode] : root) {
    std::string t(tname.str());
    int line = tnode.source().begin.line;
    if (tnode.is_array_of_tables())
      throw Error(fmt::format("{}:{}: [[{}]] is an array of tables: write the table once, as [{}]", source, line, t, t));
    if (!tnode.is_table()) {
      auto home = std::find_if(schema().begin(), schema().end(), [&](const Key& k) { return k.name == t; });
      throw Error(fmt::format("{}:{}: '{}' is outside any table: every key belongs to one{}", source, line, t,
                              home != schema().end() ? fmt::format(" (put it under [{}])", home->table) : ""));
    }
    if (std::find(tables.begin(), tables.end(), t) == tables.end())
      throw Error(fmt::format("{}:{}: unknown table [{}]{}", source, line, t, suggestion(t, tables)));
    const toml::table* tab = tnode.as_table();
    if (!tab) throw Error(fmt::format("{}:{}: '{}' must be a table [{}]", source, line, t, t));
    std::vector<std::string> names;
    for (const auto& k : schema())
      if (k.table == t) names.push_back(k.name);
    for (auto&& [kname, knode] : *tab) {
      std::string key(kname.str());
      std::string where = fmt::format("{}:{}: [{}] {}", source, knode.source().begin.line, t, key);
      auto it = std::find_if(schema().begin(), schema().end(), [&](const Key& k) { return k.table == t && k.name == key; });
      if (it == schema().end()) throw Error(fmt::format("{}: unknown key{}", where, suggestion(key, names)));
      it->set(knode, cfg, where);
      cfg.given[t + "." + key] = fmt::format("{}:{}", source, knode.source().begin.line);
    }
  }
  if (cfg.drying.auto_physics)
    if (const auto* ph = root["physics"].as_table())
      for (const char* k : {"kelvin", "gravity", "viscosity", "heat"})
        if (ph->contains(k))
          throw Error(fmt::format("{}:{}: [physics] {} is decided by model = \"auto\": remove it, or use model = "
                                  "\"paper\" to set it yourself",
                                  source, (*ph)[k].node()->source().begin.line, k));
  const auto& co = cfg.coupling;
  if (!(co.rebuild_displacement > 0 && std::isfinite(co.rebuild_displacement)))
    throw Error(fmt::format("{}: [coupling] rebuild_displacement = {}: must be a positive fraction of the smallest radius",
                            source, co.rebuild_displacement));
  if (!(co.relax_kinetic_energy_J >= 0 && std::isfinite(co.relax_kinetic_energy_J)))
    throw Error(fmt::format("{}: [coupling] relax_kinetic_energy_J = {}: must be >= 0 (0: the packing's threshold)",
                            source, co.relax_kinetic_energy_J));
  try {
    cfg.drying.validate();
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", source, e.what()));
  }
  note_unused_keys(cfg);
  return cfg;
}

RunConfig load_config(const std::string& path) {
  require_regular_file(path, "config file");
  std::ifstream in(path);
  if (!in) throw Error(fmt::format("{}: cannot open the config file", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), path);
}

void adopt_network_physics(RunConfig& cfg, const Network& net, const std::string& network_path) {
  const auto method = net.attributes.find("entry_radius");
  const auto tension = net.attributes.find("surface_tension_N_m");
  if (method == net.attributes.end() && tension == net.attributes.end()) {
    cfg.entry_pressures_from = "network file (not recorded)";
    return;
  }
  if (method == net.attributes.end() || tension == net.attributes.end())
    throw Error(fmt::format("{}: records attribute option.{} but not option.{}: the entry pressures need both; build "
                            "the network again",
                            network_path, method == net.attributes.end() ? "surface_tension_N_m" : "entry_radius",
                            method == net.attributes.end() ? "entry_radius" : "surface_tension_N_m"));
  // both were checked when the file was read (read_network_h5)
  const EntryRadius m = parse_entry_radius(method->second);
  const double gamma = std::stod(tension->second);
  auto refuse = [&](const std::string& key, const std::string& config_value, const std::string& file_value) {
    const std::size_t dot = key.find('.');
    throw Error(fmt::format("{}: [{}] {} = {} contradicts the network file {}, whose entry pressures were computed with {} "
                            "(attribute option.{}): remove the key to dry with the file's value, or build the network "
                            "again with this config",
                            cfg.given.at(key), key.substr(0, dot), key.substr(dot + 1), config_value, network_path,
                            file_value, key.substr(dot + 1)));
  };
  if (cfg.given.count("network.entry_radius") && cfg.network.entry_radius != m)
    refuse("network.entry_radius", fmt::format("\"{}\"", to_string(cfg.network.entry_radius)),
           fmt::format("\"{}\"", to_string(m)));
  // the file holds the shortest text that reads back to the same double: equal, or another value
  if (cfg.given.count("liquid.surface_tension_N_m") && cfg.drying.surface_tension_N_m != gamma)
    refuse("liquid.surface_tension_N_m", fmt::format("{} N/m", cfg.drying.surface_tension_N_m), fmt::format("{} N/m", gamma));
  cfg.network.entry_radius = m;
  cfg.network.surface_tension_N_m = cfg.drying.surface_tension_N_m = gamma;
  cfg.entry_pressures_from = "network file";
}

std::string default_config_toml() {
  std::string out = "# poredry run configuration: every key, at its default. SI units.\n";
  std::string current;
  for (const auto& k : schema()) {
    if (k.doc.find(": refused") != std::string::npos) continue;  // kept only to explain its removal
    if (k.table != current) {
      out += fmt::format("\n[{}]\n", k.table);
      current = k.table;
    }
    out += fmt::format("# {}\n", k.doc);
    out += k.default_text.empty() ? fmt::format("# {} = ...\n", k.name) : fmt::format("{} = {}\n", k.name, k.default_text);
  }
  return out;
}

std::string default_config_markdown() {
  std::string out =
      "# Config reference\n\n"
      "Generated by `poredry config --defaults --markdown` from the key table the parser uses "
      "(coupler/src/io/config.cpp); a test compares this file with it. SI units. Unknown keys "
      "and impossible values are errors naming the file, line and key, with a suggestion.\n";
  std::string current;
  for (const auto& k : schema()) {
    if (k.doc.find(": refused") != std::string::npos) continue;
    if (k.table != current) {
      out += fmt::format("\n## [{}]\n\n| key | default | meaning |\n|---|---|---|\n", k.table);
      current = k.table;
    }
    std::string doc = k.doc;
    for (std::size_t at = 0; (at = doc.find('|', at)) != std::string::npos; at += 2) doc.replace(at, 1, "\\|");
    out += fmt::format("| `{}` | {} | {} |\n", k.name, k.default_text.empty() ? "(computed)" : "`" + k.default_text + "`",
                       doc);
  }
  return out;
}

}  // namespace poredry
