#pragma once
// Viscous drainage (docs/theory.md §5.5): which menisci of a liquid cluster recede, and how much
// each supplies, when the evaporated liquid flows through Poiseuille throats.
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Dense>

#include "clusters.hpp"
#include "interface.hpp"
#include "liquid_factor.hpp"

namespace poredry::drying {

class ViscousFlow {
 public:
  struct Drain {
    std::int64_t pore;
    double rate;  // kg/s
  };
  ViscousFlow(const LiquidLinks& links, const Clusters& clusters, const Interface& interface, double rho,
              std::int64_t n_pores, bool use_bound = true, bool keep_factors = true)
      : links_(links), clusters_(clusters), interface_(interface), rho_(rho), use_bound_(use_bound),
        factors_(links, n_pores, keep_factors),
        level_(n_pores, std::numeric_limits<double>::quiet_NaN()), index_(n_pores, -1) {}

  // Appends (pore, supply in kg/s) of the receding menisci of cluster c, starting from its
  // inviscid entry pore `first`; rates: the clusters' evaporation rates, kg/s.
  void drainage(std::int64_t c, std::int64_t first, const std::vector<double>& rates, std::vector<Drain>& out);
  // Each pore's piezometric liquid level in the flow of the current state, Pa (NaN: a pore
  // of no cluster that drains): every live cluster's flow solved afresh (a drainage step
  // skips the solve where it can prove the receding set without it)
  std::vector<double> current_levels(const std::vector<double>& rates);
  // drainage steps of a cluster solved, and decided by the bound alone (not counting
  // current_levels)
  std::int64_t flow_solves() const { return flow_solves_; }
  std::int64_t bound_decisions() const { return bound_decisions_; }

 private:
  void gather(std::int64_t c, std::int64_t first);
  bool held_alone(double base) const;
  void factorise(std::int64_t c, Eigen::VectorXd& b);
  Eigen::VectorXd solve(const Eigen::VectorXd& rhs);
  // the levels and supplies for the current receding set; which change it needs next
  struct Change {
    bool done = false, restart = false;
    std::int64_t add = -1;     // a member index to recede
    std::size_t drop = 0;      // 1 + index into extra_ to hold again (0: none)
    std::size_t restart_from = 0;
  };
  Change next_change(std::int64_t c, const std::vector<double>& rates, double base);

  const LiquidLinks& links_;
  const Clusters& clusters_;
  const Interface& interface_;
  const double rho_;
  const bool use_bound_;
  std::vector<double> level_;
  std::vector<std::int64_t> members_, index_;  // the cluster's pores (first at 0), pore -> member
  std::vector<double> path_resistance_;       // per member: its breadth-first path's, Pa s/m^3
  bool solve_always_ = false;
  std::int64_t flow_solves_ = 0, bound_decisions_ = 0;
  LiquidFactors factors_;
  std::int64_t n_ = 0;
  Eigen::VectorXd w0_, w_, lambda_;
  std::vector<Eigen::VectorXd> response_;  // A^-1 e_s per extra s
  std::vector<std::int64_t> extra_;        // receding besides first: member indices
  std::vector<double> supply_;             // kg/s of first, then of each extra
};

}  // namespace poredry::drying
