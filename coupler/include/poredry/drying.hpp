#pragma once
// Drying of a pore network by invasion percolation driven by vapour diffusion (with Stefan
// correction) through the gas-filled pores and a boundary layer, one Haines jump at a time
// (docs/theory.md §3–4): isothermal and inviscid as in the paper, or with evaporative cooling and
// viscous flow in the liquid (§5). Knows the network, nothing after it. <mpi.h>: the amg full
// solves may run on several processes (DryingOptions::amg_ranks).
#include <mpi.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "poredry/drying_options.hpp"
#include "poredry/network.hpp"
#include "poredry/numerics.hpp"
#include "poredry/scene.hpp"

namespace poredry {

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

// The vapour problem as solved at one step, complete (docs/formats.md): with u = ln((P - p_v) /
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
  // viscosity: the cluster steps whose liquid flow was solved, and those a resistance bound
  // decided without a solve (docs/theory.md §5.5)
  std::int64_t viscous_flow_solves = 0, viscous_bound_decisions = 0;
  // heat: the coupled vapour-heat solves (one per jump at held_temperature_tolerance 0)
  std::int64_t heat_coupled_solves = 0;
};

// Everything a drying run needs to continue (a checkpoint): the clusters, thresholds and
// the solver's factor are rebuilt from it.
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
  // heat: every vapour node's temperature, K (empty without heat), and the evaporation rate
  // the held temperatures were solved at, kg/s (< 0: not yet measured; the next jump's)
  std::vector<double> T;
  double heat_rate_kg_s = -1;
};

// The order the vapour factor eliminates the graph's nodes in (its fill-reducing order, found
// by nested dissection, most of a new solver's cost): a rank per pore and per boundary-layer
// node. A network rebuilt from slightly moved particles has nearly the same graph: started
// from its predecessor's order mapped to its own pores, it gets nearly the same fill without a
// nested dissection (one is made when the mapped order fills more than 1.25 times as much).
struct EliminationOrder {
  std::vector<std::int64_t> pore_rank;   // -1: unknown (placed among its graph neighbours)
  std::vector<std::int64_t> layer_rank;  // per boundary-layer node
  int method = 0;                        // CHOLMOD's ordering it descends from
  double nd_entries_per_node = 0;        // the factor's, at that nested dissection
  double entries_per_node = 0;           // the factor's, with this order
  bool saved = false;  // this network's own order as elimination_order() gave it: used as is
};

class Drying {
 public:
  // solver_comm: the processes of the amg full solves, amg_ranks of them, this one rank 0
  // (the others in drying::serve_amg_solves meanwhile). start_order: an order for this
  // network's vapour factor (ranks of another network mapped to this one's pores), or null
  Drying(const Network& net, const DryingOptions& opt, MPI_Comm solver_comm = MPI_COMM_SELF,
         const EliminationOrder* start_order = nullptr);
  ~Drying();
  Drying(const Drying&) = delete;
  Drying& operator=(const Drying&) = delete;

  // Advances to the next Haines jump (docs/theory.md §4.2: t_c = rho_l V_l,entry / E_c,
  // dt the smallest); false when nothing more can happen (see stop_reason).
  bool step(JumpRecord& out);
  bool done() const;
  const std::string& stop_reason() const { return stop_reason_; }

  double time() const { return drying_time_; }
  double saturation() const;
  double liquid_mass() const;       // kg
  double evaporated_mass() const;  // kg, integral of the rate
  double initial_liquid_mass() const { return initial_mass_; }
  // (initial - remaining - evaporated) / initial: 0 to round-off (docs/theory.md §4.2's mass invariant)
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
  // the vapour factor's current order (empty with the reference and amg solvers)
  EliminationOrder elimination_order() const;
  // Gauge pressure of every pore (docs/theory.md §4.1 and §7), Pa: gas 0, liquid -P_c of its cluster (with gravity plus
  // the hydrostatic head below the top face), a partial pore S times that (S its
  // saturation); a cluster without gas access has no meniscus: 0.
  std::vector<double> pore_pressures() const;
  // The same without the partial-pore weighting: the liquid's own pressure, Pa.
  std::vector<double> liquid_pressures() const;
  // Evaporation rate of a free water surface over the top face, kg/s (docs/theory.md §3.3:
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
  double drying_time_ = 0, initial_mass_ = 0, pore_space_m3_ = 0;
  std::int64_t n_bl_ = 0;
  std::string stop_reason_;
  void make_solver();
};

namespace drying {
// [solver] amg_ranks > 1: every process of solver_comm but rank 0 serves rank 0's amg full
// solves until rank 0 stops them (stop_amg_solves: once its drying is over, or has failed).
void serve_amg_solves(MPI_Comm solver_comm);
void stop_amg_solves(MPI_Comm solver_comm);
}  // namespace drying

}  // namespace poredry
