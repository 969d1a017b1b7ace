#pragma once
// The vapour field of a drying (docs/theory.md §3, §5.4, §6): the vapour graph of pores and
// boundary-layer nodes, which nodes are gas, u on every node, the solver, and how each solver
// mode keeps the field up to date (exact with lookahead, reference, batched, local,
// compensated; with heat, the coupled vapour-heat solve).
#include <cstdint>
#include <memory>
#include <vector>

#include "poredry/drying.hpp"
#include "clusters.hpp"
#include "heat.hpp"
#include "interface.hpp"
#include "vapour_solver.hpp"

namespace poredry::drying {

class VapourField {
 public:
  // opt: the grid's cell size is filled in when it was left to the default
  VapourField(const Network& net, const LiquidLinks& links, DryingOptions& opt);

  VapourGraph graph;
  std::vector<std::uint8_t> gas;  // per node
  std::vector<double> u;          // per node
  double u_star = 0, u_bulk = 0;
  double c = 0;                   // delta P M / (R T): a link's flux is c A / L (u_j - u_i), kg/s
  double top_area = 0;            // m^2
  std::int64_t layer_nodes = 0;
  // heat: the links' geometry, the properties, every node's temperature, the last solve
  HeatGraph heat_graph;
  HeatParameters heat;
  std::vector<double> T;
  HeatSolution heat_solution;

  // the solver for the current gas region (afresh: the constructor's and a restore's)
  void make_solver(const DryingOptions& opt, MPI_Comm comm, VapourSolver::Forecast forecast);
  VapourSolver& solver() { return *solver_; }
  // the fill-reducing order of the graph (empty before a row-add solver), and one to start
  // from: an earlier network's, mapped to this graph's nodes (set before make_solver)
  const GraphOrdering& ordering() const { return ordering_; }
  void start_from_order(GraphOrdering mapped) { ordering_ = std::move(mapped); }
  const VapourSolver* solver_if_any() const { return solver_.get(); }

  // pore p turned to gas (the local modes re-solve around it at the next field update)
  void set_gas(std::int64_t p) {
    gas[p] = 1;
    solver_->set_gas(p);
    if (local_) changed_.push_back(p);
  }
  // The field for this step: solved afresh, reused (batched), or re-solved near the pores
  // emptied since the last full solve (local, compensated). `kelvin` puts the interface
  // pores at their menisci's values first (null: no Kelvin).
  struct KelvinValues {
    virtual ~KelvinValues() = default;
    virtual void set(std::vector<double>& u) = 0;
    // per vapour node, Pa: the liquid pressure behind each interface pore's meniscus, 0
    // elsewhere (heat: u*(T, p_l) in the coupled solve)
    virtual const std::vector<double>& liquid_pressures() = 0;
  };
  void update(const Clusters& clusters, Interface& interface, KelvinValues* kelvin);
  void jumped() { ++jumps_since_solve_; }

  // compensated mode: the factor the far field the ring held would raise every rate by
  double compensation(double total_rate) const;
  void set_last_rate(double r) {
    last_rate_ = r;
    if (heat_rate_ < 0) heat_rate_ = r;
  }
  // heat: coupled vapour-heat solves so far, and the rate the held temperatures were solved
  // at (< 0: the next jump's)
  std::int64_t coupled_solves() const { return coupled_solves_; }
  double heat_rate() const { return heat_rate_; }

  // checkpoint state
  std::int64_t jumps_since_solve() const { return jumps_since_solve_; }
  const std::vector<std::int64_t>& changed() const { return changed_; }
  double held_flux() const { return held_flux_; }
  double far_field_share() const { return far_field_share_; }
  double last_rate() const { return last_rate_; }
  std::int64_t far_field_measures() const { return far_field_measures_; }
  void restore(std::int64_t jumps_since_solve, std::vector<std::int64_t> changed, double held_flux, double share,
               std::int64_t measures, double last_rate, double heat_rate);
  // gas pores that no vapour path joins to a meniscus or to the air get a tiny link to the bulk
  void seal_gas_pockets();
  bool local_solves() const { return local_; }

 private:
  void build_vapour_graph(const Network& net, const LiquidLinks& links, DryingOptions& opt);
  void throat_menisci(const Network& net, const LiquidLinks& links, const DryingOptions& opt);
  void build_heat_graph(const Network& net, const DryingOptions& opt);
  bool local_resolve(const Clusters& clusters, Interface& interface, KelvinValues* kelvin);
  void full_solve(const Clusters& clusters, Interface& interface, KelvinValues* kelvin);
  bool temperatures_due() const;
  void coupled_solve(Interface& interface, KelvinValues* kelvin);

  std::int64_t np_ = 0;
  double first_layer_ = 0;  // grid: the bottom layer's thickness, m
  std::unique_ptr<VapourSolver> solver_;
  GraphOrdering ordering_;  // the graph's fill-reducing order, found by the first row-add solver
  std::unique_ptr<CoupledHeatSolver> heat_solver_;
  // the policy of the mode, chosen once: jumps per full solve, ring re-solves, far field
  bool heat_on_ = false, local_ = false, compensated_ = false;
  int batch_ = 1;
  int local_hops_ = 4;
  double held_flux_tolerance_ = 0;
  std::int64_t jumps_since_solve_ = 1 << 30;
  std::vector<std::int64_t> changed_;      // local modes: pores emptied since the last solve
  std::vector<std::int64_t> local_index_;  // local modes: scratch, node -> unknown (-1)
  std::vector<std::int64_t> solved_;       // local modes: the nodes of the last local solve
  // compensated mode: the flux the local re-solves handed to their held rings since the last
  // full solve (kg/s; one sign, measured), the share of it that the wet pores, not the air,
  // took up at the last full solve, and the evaporation rate of the last jump (kg/s)
  double held_flux_ = 0, far_field_share_ = 0, last_rate_ = 0;
  std::int64_t far_field_measures_ = 0;  // full solves that measured the share
  // heat: [heat] held_temperature_tolerance, the rate of the jump after the last coupled
  // solve (kg/s; < 0 until that jump), and the coupled solves made
  double held_temperature_tolerance_ = 0, heat_rate_ = -1;
  std::int64_t coupled_solves_ = 0;
};

}  // namespace poredry::drying
