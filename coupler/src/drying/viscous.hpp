#pragma once
// Viscous drainage (docs/theory.md §5.5): which menisci of a liquid cluster recede, and how much
// each supplies, when the evaporated liquid flows through Poiseuille throats.
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>

#include "clusters.hpp"
#include "interface.hpp"

namespace poredry::drying {

class ViscousFlow {
 public:
  struct Drain {
    std::int64_t pore;
    double rate;  // kg/s
  };
  ViscousFlow(const LiquidLinks& links, const Clusters& clusters, const Interface& interface, double rho,
              std::int64_t n_pores)
      : links_(links), clusters_(clusters), interface_(interface), rho_(rho),
        level_(n_pores, std::numeric_limits<double>::quiet_NaN()), index_(n_pores, -1) {}

  // Appends (pore, supply in kg/s) of the receding menisci of cluster c, starting from its
  // inviscid entry pore `first`; rates: the clusters' evaporation rates, kg/s.
  void drainage(std::int64_t c, std::int64_t first, const std::vector<double>& rates, std::vector<Drain>& out);
  // each pore's piezometric liquid level in the last flow solve of its cluster, Pa (NaN: none)
  const std::vector<double>& levels() const { return level_; }

 private:
  using Solver = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>;
  void gather(std::int64_t c, std::int64_t first);
  void factorise(std::int64_t c, Eigen::VectorXd& b);
  Eigen::VectorXd solve(const Eigen::VectorXd& rhs) const;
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
  std::vector<double> level_;
  std::vector<std::int64_t> members_, index_;  // the cluster's pores (first at 0), pore -> member
  Solver ldlt_;
  std::int64_t n_ = 0;
  Eigen::VectorXd w0_, w_, lambda_;
  std::vector<Eigen::VectorXd> response_;  // A^-1 e_s per extra s
  std::vector<std::int64_t> extra_;        // receding besides first: member indices
  std::vector<double> supply_;             // kg/s of first, then of each extra
};

}  // namespace poredry::drying
