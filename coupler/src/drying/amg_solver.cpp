// The vapour balance by conjugate gradients preconditioned with algebraic multigrid
// (hypre's BoomerAMG), without a factor: a node turning to gas costs nothing, and a solve
// costs a few passes over the graph. For the approximate modes' full solves on networks
// whose row-adds alone would cost more than the drying may take (docs/benchmarks.md).
#include <HYPRE.h>
#include <HYPRE_krylov.h>
#include <HYPRE_parcsr_ls.h>
#include <mpi.h>

#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "vapour_solver.hpp"

namespace poredry::drying {
namespace {

// hypre runs on an MPI communicator even in one process: the CLI has initialised MPI, a
// library caller (the unit tests) may not have
void ensure_hypre() {
  static const bool ready = [] {
    int up = 0;
    MPI_Initialized(&up);
    if (!up) {
      int provided = 0;
      MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
    }
    HYPRE_Init();
    return true;
  }();
  (void)ready;
}

void check(HYPRE_Int rc, const char* what) {
  if (rc != 0 && !(HYPRE_CheckError(rc, HYPRE_ERROR_CONV))) {
    char msg[256] = {};
    HYPRE_DescribeError(rc, msg);
    HYPRE_ClearAllErrors();
    throw Error(fmt::format("vapour system: {} failed in hypre ({})", what, msg));
  }
}

// The matrix over every node, as the row-add factor's: a gas node's Laplacian row, an
// identity row (scaled by the node's own conductance sum, so that every row has the same
// scale) for a wet one. Its dimension never changes, so a multigrid hierarchy built for an
// earlier gas region still preconditions a later one (it only grows: a wet node of now was
// wet then).
struct Matrix {
  HYPRE_IJMatrix ij = nullptr;
  HYPRE_ParCSRMatrix par = nullptr;
  Matrix() = default;
  Matrix(const Matrix&) = delete;
  Matrix& operator=(const Matrix&) = delete;
  ~Matrix() {
    if (ij) HYPRE_IJMatrixDestroy(ij);
  }
};

struct Vector {
  HYPRE_IJVector ij = nullptr;
  HYPRE_ParVector par = nullptr;
  Vector(HYPRE_BigInt n, const double* values) {
    check(HYPRE_IJVectorCreate(MPI_COMM_SELF, 0, n - 1, &ij), "IJVectorCreate");
    HYPRE_IJVectorSetObjectType(ij, HYPRE_PARCSR);
    HYPRE_IJVectorInitialize(ij);
    std::vector<HYPRE_BigInt> rows(static_cast<std::size_t>(n));
    for (HYPRE_BigInt i = 0; i < n; ++i) rows[static_cast<std::size_t>(i)] = i;
    check(HYPRE_IJVectorSetValues(ij, static_cast<HYPRE_Int>(n), rows.data(), values), "IJVectorSetValues");
    check(HYPRE_IJVectorAssemble(ij), "IJVectorAssemble");
    HYPRE_IJVectorGetObject(ij, reinterpret_cast<void**>(&par));
  }
  Vector(const Vector&) = delete;
  Vector& operator=(const Vector&) = delete;
  ~Vector() { HYPRE_IJVectorDestroy(ij); }
};

HYPRE_Int keep_hierarchy(HYPRE_Solver, HYPRE_Matrix, HYPRE_Vector, HYPRE_Vector) { return 0; }

class Amg : public VapourSolver {
 public:
  Amg(const VapourGraph& g, double tolerance) : g_(g), tolerance_(tolerance) {
    ensure_hypre();
    if (g.n > std::numeric_limits<HYPRE_Int>::max())
      throw Error(fmt::format("vapour system: {} nodes is more than this hypre build indexes", g.n));
  }
  ~Amg() override { drop_hierarchy(); }

  SolverStats stats() const override {
    SolverStats s;
    s.ordering = "amg";
    s.solve_s = solve_s_;
    s.factorise_s = setup_s_;  // the multigrid hierarchies' setups
    s.solves = solves_;
    s.updates = setups_;
    return s;
  }
  void set_gas(std::int64_t) override {}

  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t n = g_.n;
    // unknowns relative to a wet node's value (u* without Kelvin): the right-hand side is then
    // the drive itself, not u* on every wet row, and the tolerance is relative to that drive
    // (relative to u*, a residual of 1e-10 moved a 20,000-particle drying time by 14 %)
    double ref = u_bulk;
    for (std::int64_t i = 0; i < n; ++i)
      if (!gas[i]) {
        ref = u[i];
        break;
      }
    auto a = std::make_unique<Matrix>();
    check(HYPRE_IJMatrixCreate(MPI_COMM_SELF, 0, n - 1, 0, n - 1, &a->ij), "IJMatrixCreate");
    HYPRE_IJMatrixSetObjectType(a->ij, HYPRE_PARCSR);
    std::vector<HYPRE_Int> sizes(static_cast<std::size_t>(n));
    for (std::int64_t i = 0; i < n; ++i)
      sizes[static_cast<std::size_t>(i)] = gas[i] ? static_cast<HYPRE_Int>(g_.start[i + 1] - g_.start[i] + 1) : 1;
    HYPRE_IJMatrixSetRowSizes(a->ij, sizes.data());
    HYPRE_IJMatrixInitialize(a->ij);
    std::vector<double> b(static_cast<std::size_t>(n)), x(static_cast<std::size_t>(n));
    std::vector<HYPRE_BigInt> cols, rows(static_cast<std::size_t>(n));
    std::vector<double> vals;
    cols.reserve(static_cast<std::size_t>(n + g_.start[n]));
    vals.reserve(cols.capacity());
    for (std::int64_t i = 0; i < n; ++i) {
      const std::size_t row_start = cols.size();
      rows[static_cast<std::size_t>(i)] = i;
      double diag = g_.bulk[i], rhs = g_.bulk[i] * (u_bulk - ref);
      for (std::int64_t e = g_.start[i]; e < g_.start[i + 1]; ++e) {
        const std::int64_t j = g_.adj[e];
        if (!gas[i]) {
          diag += g_.link(e, false, gas[j] != 0);
        } else if (gas[j]) {
          diag += g_.g[e];
          cols.push_back(j);
          vals.push_back(-g_.g[e]);
        } else {
          diag += g_.to_wet(e);
          rhs += g_.to_wet(e) * (u[j] - ref);
        }
      }
      if (!gas[i]) {
        diag = diag > 0 ? diag : 1.0;  // an isolated wet pore
        rhs = diag * (u[i] - ref);
      }
      cols.push_back(i);
      vals.push_back(diag);
      sizes[static_cast<std::size_t>(i)] = static_cast<HYPRE_Int>(cols.size() - row_start);
      b[static_cast<std::size_t>(i)] = rhs;
      x[static_cast<std::size_t>(i)] = u[i] - ref;  // the last field: a start close to the answer
    }
    check(HYPRE_IJMatrixSetValues(a->ij, static_cast<HYPRE_Int>(n), sizes.data(), rows.data(), cols.data(), vals.data()),
          "IJMatrixSetValues");
    check(HYPRE_IJMatrixAssemble(a->ij), "IJMatrixAssemble");
    HYPRE_IJMatrixGetObject(a->ij, reinterpret_cast<void**>(&a->par));
    Vector bv(n, b.data()), xv(n, x.data());

    // a new hierarchy when the last solve took twice the iterations of the first solve on
    // its hierarchy (the gas region has moved on from the one it was built for)
    const bool setup = !amg_ || iterations_ > 2 * fresh_iterations_ + 2;
    if (setup) {
      drop_hierarchy();
      HYPRE_BoomerAMGCreate(&amg_);
      HYPRE_BoomerAMGSetPrintLevel(amg_, 0);
      HYPRE_BoomerAMGSetMaxIter(amg_, 1);  // one V-cycle per preconditioning
      HYPRE_BoomerAMGSetTol(amg_, 0.0);
      HYPRE_BoomerAMGSetCoarsenType(amg_, 10);  // HMIS, with extended+i interpolation
      HYPRE_BoomerAMGSetInterpType(amg_, 6);
      HYPRE_BoomerAMGSetPMaxElmts(amg_, 4);
      HYPRE_BoomerAMGSetAggNumLevels(amg_, 1);
      HYPRE_BoomerAMGSetRelaxType(amg_, 8);  // symmetric l1 Gauss-Seidel: keeps CG's preconditioner SPD
      HYPRE_BoomerAMGSetStrongThreshold(amg_, 0.25);
      hierarchy_matrix_ = std::move(a);
    }
    HYPRE_ParCSRMatrix current = setup ? hierarchy_matrix_->par : a->par;
    HYPRE_Solver pcg = nullptr;
    HYPRE_ParCSRPCGCreate(MPI_COMM_SELF, &pcg);
    HYPRE_PCGSetTol(pcg, tolerance_);
    HYPRE_PCGSetMaxIter(pcg, 1000);
    HYPRE_PCGSetTwoNorm(pcg, 1);
    HYPRE_PCGSetPrecond(pcg, reinterpret_cast<HYPRE_PtrToSolverFcn>(HYPRE_BoomerAMGSolve),
                        setup ? reinterpret_cast<HYPRE_PtrToSolverFcn>(HYPRE_BoomerAMGSetup)
                              : reinterpret_cast<HYPRE_PtrToSolverFcn>(keep_hierarchy),
                        amg_);
    const auto t1 = std::chrono::steady_clock::now();
    HYPRE_ParCSRPCGSetup(pcg, current, bv.par, xv.par);
    if (setup) setup_s_ += seconds_since(t1), ++setups_;
    HYPRE_Int rc = HYPRE_ParCSRPCGSolve(pcg, current, bv.par, xv.par);
    HYPRE_Int its = 0;
    double residual = 0;
    HYPRE_PCGGetNumIterations(pcg, &its);
    HYPRE_PCGGetFinalRelativeResidualNorm(pcg, &residual);
    HYPRE_ParCSRPCGDestroy(pcg);
    if (rc != 0 && !(residual <= 100 * tolerance_)) {
      HYPRE_ClearAllErrors();
      throw Error(fmt::format("vapour system: conjugate gradients stopped at a relative residual of {:.3g} after {} "
                              "iterations (asked {:.3g})",
                              residual, its, tolerance_));
    }
    HYPRE_ClearAllErrors();
    iterations_ = its;
    if (setup) fresh_iterations_ = its;
    HYPRE_IJVectorGetValues(xv.ij, static_cast<HYPRE_Int>(n), rows.data(), x.data());
    for (std::int64_t i = 0; i < n; ++i)
      if (gas[i]) u[i] = ref + x[static_cast<std::size_t>(i)];
    ++solves_;
    solve_s_ += seconds_since(t0);
  }

 private:
  static double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  void drop_hierarchy() {
    if (amg_) HYPRE_BoomerAMGDestroy(amg_);
    amg_ = nullptr;
    hierarchy_matrix_.reset();
  }
  const VapourGraph& g_;
  double tolerance_;
  HYPRE_Solver amg_ = nullptr;
  std::unique_ptr<Matrix> hierarchy_matrix_;  // the matrix the hierarchy was built from
  HYPRE_Int iterations_ = 0, fresh_iterations_ = 0;
  double solve_s_ = 0, setup_s_ = 0;
  std::int64_t solves_ = 0, setups_ = 0;
};

}  // namespace

std::unique_ptr<VapourSolver> make_amg_solver(const VapourGraph& graph, double tolerance) {
  return std::make_unique<Amg>(graph, tolerance);
}

}  // namespace poredry::drying
