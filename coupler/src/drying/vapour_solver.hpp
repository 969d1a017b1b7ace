#pragma once
// Linear solvers of the vapour balance sum_j g_ij (u_j - u_i) = 0 over the gas nodes.
// The matrix over all nodes has the Laplacian rows of gas nodes and identity rows for the
// wet (Dirichlet) ones, so that a node turning to gas changes exactly one row and column.
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "poredry/drying.hpp"

namespace poredry::drying {

// Graph of the vapour problem in compressed rows: neighbours of node i are
// adj[start[i] .. start[i+1]), with conductances g; bulk[i] links node i to the bulk air.
// With the meniscus in the throat ([vapour] meniscus = "throat") a link between a gas and a
// wet node is shorter than between two gas nodes (from the gas node's centre to the
// meniscus): per directed edge e = (i, j), g_gas_wet[e] when i is gas and j wet, g_wet_gas[e]
// when i is wet and j gas, and bulk_wet[i] for a wet node's link to the air. Empty: the
// meniscus at the pore centre, every link g (and bulk) whatever the state.
struct VapourGraph {
  std::int64_t n = 0;
  std::vector<std::int64_t> start, adj;
  std::vector<double> g, bulk;
  std::vector<double> g_gas_wet, g_wet_gas, bulk_wet;
  // node i gas, its neighbour along e wet; node i wet, its neighbour gas; node i wet, the air
  double to_wet(std::int64_t e) const { return g_gas_wet.empty() ? g[e] : g_gas_wet[e]; }
  double from_wet(std::int64_t e) const { return g_wet_gas.empty() ? g[e] : g_wet_gas[e]; }
  double bulk_from_wet(std::int64_t i) const { return bulk_wet.empty() ? bulk[i] : bulk_wet[i]; }
  // the conductance of e = (i, j) as the states of i and j make it
  double link(std::int64_t e, bool i_gas, bool j_gas) const {
    return i_gas == j_gas ? g[e] : i_gas ? to_wet(e) : from_wet(e);
  }
};

class VapourSolver {
 public:
  virtual ~VapourSolver() = default;
  virtual SolverStats stats() const { return {}; }
  // Node k turns from Dirichlet to gas (solved).
  virtual void set_gas(std::int64_t k) = 0;
  // The Dirichlet values in u changed (Kelvin): the next solve rebuilds its right-hand side.
  virtual void invalidate_rhs() {}
  // Solves for u on gas nodes; u holds the Dirichlet values on entry for wet nodes.
  virtual void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) = 0;
  // Lookahead: the wet nodes likeliest to turn to gas next, at most `count` of them, asked
  // for when a solve cannot reuse the last one's.
  using Forecast = std::function<std::vector<std::int64_t>(int count)>;
  virtual void set_lookahead(Forecast /*forecast*/, int /*count*/) {}
};

// reference: assembles and factorises the gas submatrix from scratch at every solve.
std::unique_ptr<VapourSolver> make_reference_solver(const VapourGraph& graph, const std::vector<std::uint8_t>& gas);
// exact: one symbolic analysis of the whole graph (nested dissection); a node turning to gas
// is a CHOLMOD row-add on the simplicial LDL' factor, and a solve after it is an update
// from the few rows that changed. threads: of the backward solve, 0 for every core.
// whole_field = false: between full solves the values of gas nodes that neither touch a wet
// node nor neighbour one that does are left stale (nothing reads them again: the rates
// read the first kind, the residuals of changed rows the second); true for a caller that
// reads the whole field (the local mode's ring).
// ordering: the fill-reducing order of this graph's pattern from an earlier solver of it
// (reused: METIS's nested dissection is most of a fresh solver's cost, and a drying that is
// restored, as every network a coupled run rebuilds, makes its solver twice), or an empty
// order that receives the one found here.
// A given order that is not postordered (mapped from the graph of an earlier network) is
// postordered by the analysis and kept only if its factor holds at most kMappedFillLimit times
// the entries per node of the nested dissection it descends from; else a fresh one is found.
struct GraphOrdering {
  std::vector<std::int32_t> perm;  // empty: none yet
  int method = 0;                  // what CHOLMOD found it with (CHOLMOD_NESDIS, ...)
  bool postordered = true;         // as an analysis left it (reused as is: the same factor)
  double nd_entries_per_node = 0;  // the factor's of the last nested dissection (0: unknown)
  double entries_per_node = 0;     // the factor's of this order
};
constexpr double kMappedFillLimit = 1.25;
std::unique_ptr<VapourSolver> make_rowadd_solver(const VapourGraph& graph, const std::vector<std::uint8_t>& gas,
                                                 int threads = 0, bool whole_field = true,
                                                 GraphOrdering* ordering = nullptr);

// amg: conjugate gradients preconditioned with algebraic multigrid (hypre's BoomerAMG) to a
// relative residual of `tolerance`, or until the flux imbalance they leave is at most
// `flux_tolerance` of the evaporation rate and of the imbalance they started from (0: the
// residual alone), without a factor (set_gas costs nothing), its rows in METIS's nested-
// dissection order; the hierarchy is kept over solves while it still converges in no more
// than twice its first iterations. For the full solves of the approximate modes on large
// networks.
// comm: the processes of the solve, this one rank 0 (the others in serve_amg_solves).
std::unique_ptr<VapourSolver> make_amg_solver(const VapourGraph& graph, double tolerance, double flux_tolerance = 0,
                                              MPI_Comm comm = MPI_COMM_SELF);

// local mode: re-solves the gas nodes within `hops` links of the `changed` pores, holding
// every other node at its value in u (a Dirichlet ring around the neighbourhood).
// local_index: scratch of graph.n entries, -1 on entry and on return. solved: if given, the
// nodes whose values were solved (the others are unchanged).
void local_solve(const VapourGraph& graph, const std::vector<std::uint8_t>& gas, double u_bulk,
                 const std::vector<std::int64_t>& changed, int hops, std::vector<std::int64_t>& local_index,
                 std::vector<double>& u, std::vector<std::int64_t>* solved = nullptr, double* held_flux = nullptr);

}  // namespace poredry::drying
