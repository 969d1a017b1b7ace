// The vapour balance by conjugate gradients preconditioned with algebraic multigrid
// (hypre's BoomerAMG), without a factor: a node turning to gas costs nothing, and a solve
// costs a few passes over the graph. For the approximate modes' full solves on networks
// whose row-adds alone would cost more than the drying may take (docs/benchmarks.md).
#include <HYPRE.h>
#include <HYPRE_parcsr_ls.h>
#include <_hypre_parcsr_mv.h>
#include <cholmod.h>
#include <mpi.h>

#include <algorithm>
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
// wet then). Built straight into hypre's compressed rows, one process's whole matrix in its
// diagonal block: through the IJ interface (hashed and sorted) the assembly took 8 % of a
// 20,000-particle drying.
struct Matrix {
  hypre_ParCSRMatrix* par = nullptr;
  Matrix(HYPRE_BigInt n, HYPRE_Int nonzeros) {
    HYPRE_BigInt starts[2] = {0, n};
    par = hypre_ParCSRMatrixCreate(MPI_COMM_SELF, n, n, starts, starts, 0, nonzeros, 0);
    check(hypre_ParCSRMatrixInitialize(par), "ParCSRMatrixInitialize");
  }
  Matrix(const Matrix&) = delete;
  Matrix& operator=(const Matrix&) = delete;
  ~Matrix() { hypre_ParCSRMatrixDestroy(par); }
  HYPRE_Int* row_start() const { return hypre_CSRMatrixI(hypre_ParCSRMatrixDiag(par)); }
  HYPRE_Int* column() const { return hypre_CSRMatrixJ(hypre_ParCSRMatrixDiag(par)); }
  double* value() const { return hypre_CSRMatrixData(hypre_ParCSRMatrixDiag(par)); }
  HYPRE_ParCSRMatrix handle() const { return reinterpret_cast<HYPRE_ParCSRMatrix>(par); }
};

struct Vector {
  hypre_ParVector* par = nullptr;
  explicit Vector(HYPRE_BigInt n) {
    HYPRE_BigInt starts[2] = {0, n};
    par = hypre_ParVectorCreate(MPI_COMM_SELF, n, starts);
    check(hypre_ParVectorInitialize(par), "ParVectorInitialize");
  }
  Vector(const Vector&) = delete;
  Vector& operator=(const Vector&) = delete;
  ~Vector() { hypre_ParVectorDestroy(par); }
  double* value() const { return hypre_VectorData(hypre_ParVectorLocalVector(par)); }
  HYPRE_ParVector handle() const { return reinterpret_cast<HYPRE_ParVector>(par); }
};

class Amg : public VapourSolver {
 public:
  Amg(const VapourGraph& g, double tolerance, double flux_tolerance)
      : g_(g), tolerance_(tolerance), flux_tolerance_(flux_tolerance) {
    ensure_hypre();
    if (g.n + g.start[g.n] > std::numeric_limits<HYPRE_Int>::max())
      throw Error(fmt::format("vapour system: {} nodes and {} links are more than this hypre build indexes "
                              "(32-bit): use full_solver = \"factor\"", g.n, g.start[g.n] / 2));
    order_rows();
  }
  // The rows in nested-dissection order (METIS through CHOLMOD, postordered): neighbours in
  // the network are then near in memory, where the network's own numbering scatters them
  // (median 878 rows apart at 20,000 particles, a third of the links more than n/20). At
  // 100,000 particles, whose vectors and matrix do not fit in the cache, a drying's solves
  // took 268.5 s instead of 318.1 s (setups 63.4 against 85.2 s); at 20,000 the same time.
  // The ordering costs 5.7 s there, once. Without METIS, the network's order.
  void order_rows() {
    const std::int64_t n = g_.n;
    order_.resize(n);
    for (std::int64_t i = 0; i < n; ++i) order_[i] = i;
    cholmod_common c;
    cholmod_start(&c);
    c.print = 0;
    // the pattern of the whole graph, each column's entries on and below the diagonal
    cholmod_sparse* a = cholmod_allocate_sparse(n, n, g_.start[n] / 2 + n, 1, 1, -1, CHOLMOD_PATTERN, &c);
    if (a) {
      auto* ap = static_cast<int*>(a->p);
      auto* ai = static_cast<int*>(a->i);
      int k = 0;
      for (std::int64_t j = 0; j < n; ++j) {
        ap[j] = k;
        ai[k++] = static_cast<int>(j);
        for (std::int64_t e = g_.start[j]; e < g_.start[j + 1]; ++e)
          if (g_.adj[e] > j) ai[k++] = static_cast<int>(g_.adj[e]);
      }
      ap[n] = k;
      std::vector<int> perm(n);
      if (cholmod_metis(a, nullptr, 0, 1, perm.data(), &c)) order_.assign(perm.begin(), perm.end());
      cholmod_free_sparse(&a, &c);
    }
    cholmod_finish(&c);
    place_.resize(n);
    for (std::int64_t r = 0; r < n; ++r) place_[order_[r]] = r;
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
    HYPRE_Int nonzeros = 0;  // a gas row holds its gas neighbours, a wet row its diagonal alone
    for (std::int64_t i = 0; i < n; ++i) {
      ++nonzeros;
      if (gas[i])
        for (std::int64_t e = g_.start[i]; e < g_.start[i + 1]; ++e) nonzeros += gas[g_.adj[e]] != 0;
    }
    auto a = std::make_unique<Matrix>(n, nonzeros);
    Vector bv(n), xv(n);
    HYPRE_Int* row = a->row_start();
    HYPRE_Int* col = a->column();
    double* val = a->value();
    double* b = bv.value();
    double* x = xv.value();
    HYPRE_Int k = 0;
    wet_conductance_.assign(n, 0.0);
    wet_drive_.assign(n, 0.0);
    for (std::int64_t r = 0; r < n; ++r) {  // row r is node order_[r]
      const std::int64_t i = order_[r];
      row[r] = k;
      const HYPRE_Int diagonal = k++;  // hypre's smoothers read a row's diagonal first
      double diag = g_.bulk[i], rhs = g_.bulk[i] * (u_bulk - ref);
      for (std::int64_t e = g_.start[i]; e < g_.start[i + 1]; ++e) {
        const std::int64_t j = g_.adj[e];
        if (!gas[i]) {
          diag += g_.link(e, false, gas[j] != 0);
        } else if (gas[j]) {
          diag += g_.g[e];
          col[k] = static_cast<HYPRE_Int>(place_[j]);
          val[k++] = -g_.g[e];
        } else {
          diag += g_.to_wet(e);
          rhs += g_.to_wet(e) * (u[j] - ref);
          wet_conductance_[r] += g_.to_wet(e);
          wet_drive_[r] += g_.to_wet(e) * (u[j] - ref);
        }
      }
      if (!gas[i]) {
        diag = diag > 0 ? diag : 1.0;  // an isolated wet pore
        rhs = diag * (u[i] - ref);
      }
      col[diagonal] = static_cast<HYPRE_Int>(r);
      val[diagonal] = diag;
      b[r] = rhs;
      x[r] = u[i] - ref;  // the last field: a start close to the answer
    }
    row[n] = k;
    hypre_ParCSRMatrixSetNumNonzeros(a->par);
    hypre_MatvecCommPkgCreate(a->par);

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
      // symmetric Gauss-Seidel keeps CG's preconditioner SPD; in one process its l1 variant (8)
      // takes the same iterations, each 9 % slower (20,000 particles)
      HYPRE_BoomerAMGSetRelaxType(amg_, 6);
      HYPRE_BoomerAMGSetStrongThreshold(amg_, 0.25);
      hierarchy_matrix_ = std::move(a);
    }
    hypre_ParCSRMatrix* current = setup ? hierarchy_matrix_->par : a->par;
    HYPRE_ParCSRMatrix handle = reinterpret_cast<HYPRE_ParCSRMatrix>(current);
    if (setup) {
      const auto t1 = std::chrono::steady_clock::now();
      check(HYPRE_BoomerAMGSetup(amg_, handle, bv.handle(), xv.handle()), "BoomerAMGSetup");
      setup_s_ += seconds_since(t1), ++setups_;
    }
    const HYPRE_Int its = conjugate_gradients(current, bv, xv);
    iterations_ = its;
    if (setup) fresh_iterations_ = its;
    for (std::int64_t i = 0; i < n; ++i)
      if (gas[i]) u[i] = ref + x[place_[i]];
    ++solves_;
    solve_s_ += seconds_since(t0);
  }

 private:
  // Conjugate gradients preconditioned with one V-cycle of the hierarchy, from the last field.
  // They stop at a residual of `tolerance` of the drive, or once the flux imbalance left
  // (the sum of |residual| over the nodes, the vapour a node gains or loses that it should
  // not, kg/s) is at most flux_tolerance of both the evaporation rate and the imbalance the
  // solve started from. The full solve only has to remove what the local re-solves held (a
  // tenth of the rate or so, compensated) and the imbalance bounds the error of the rates it
  // leaves: at 0.1, 8 iterations instead of 14 at 20,000 particles and 100,000, the drying
  // time moved by 7e-5 of itself.
  HYPRE_Int conjugate_gradients(hypre_ParCSRMatrix* a, Vector& bv, Vector& xv) {
    const std::int64_t n = g_.n;
    const double* b = bv.value();
    double* x = xv.value();
    Vector rv(n), zv(n), pv(n), qv(n);
    double *r = rv.value(), *z = zv.value(), *p = pv.value(), *q = qv.value();
    std::copy(b, b + n, r);
    hypre_ParCSRMatrixMatvec(-1.0, a, xv.par, 1.0, rv.par);
    double bb = 0;
    for (std::int64_t i = 0; i < n; ++i) bb += b[i] * b[i];
    if (bb == 0) {  // no drive (every node gas and the air at the reference): a uniform field
      std::fill(x, x + n, 0.0);
      return 0;
    }
    const double residual_stop = tolerance_ * std::sqrt(bb);
    // x += alpha p and r -= alpha q, then the imbalance (sum of |r|), the residual's norm and
    // the evaporation rate at the new iterate from every gas node's wet links (both 0 on a wet
    // node's row), in one pass
    double imbalance = 0, residual = 0, evaporation = 0;
    auto step = [&](double alpha) {
      imbalance = residual = evaporation = 0;
      for (std::int64_t i = 0; i < n; ++i) {
        if (alpha != 0) x[i] += alpha * p[i], r[i] -= alpha * q[i];
        imbalance += std::abs(r[i]);
        residual += r[i] * r[i];
        evaporation += wet_drive_[i] - wet_conductance_[i] * x[i];
      }
      residual = std::sqrt(residual);
      evaporation = std::abs(evaporation);
    };
    step(0.0);
    const double start_imbalance = imbalance;
    auto done = [&] {
      return residual <= residual_stop ||
             (flux_tolerance_ > 0 && imbalance <= flux_tolerance_ * std::min(start_imbalance, evaporation));
    };
    HYPRE_Int its = 0;
    double rz = 0;
    // no more progress (the iteration limit, or round-off at convergence): near enough, or an
    // error that says how far the solve got
    auto stalled = [&] {
      if (residual <= 100 * residual_stop) return;
      throw Error(fmt::format("vapour system: conjugate gradients stopped at a relative residual of {:.3g} after {} "
                              "iterations (asked {:.3g})",
                              residual / std::sqrt(bb), its, tolerance_));
    };
    HYPRE_ParCSRMatrix handle = reinterpret_cast<HYPRE_ParCSRMatrix>(a);
    for (; !done(); ++its) {
      if (its == kMaxIterations) {
        stalled();
        break;
      }
      std::fill(z, z + n, 0.0);  // a V-cycle from zero: the preconditioner is then a fixed linear map
      check(HYPRE_BoomerAMGSolve(amg_, handle, rv.handle(), zv.handle()), "BoomerAMGSolve");
      double rz_next = 0;
      for (std::int64_t i = 0; i < n; ++i) rz_next += r[i] * z[i];
      const double beta = its == 0 ? 0.0 : rz_next / rz;
      for (std::int64_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
      rz = rz_next;
      hypre_ParCSRMatrixMatvec(1.0, a, pv.par, 0.0, qv.par);
      double pq = 0;
      for (std::int64_t i = 0; i < n; ++i) pq += p[i] * q[i];
      if (!(pq > 0)) {  // a direction without energy: the matrix is positive definite, so round-off
        stalled();
        break;
      }
      step(rz / pq);
    }
    HYPRE_ClearAllErrors();  // a V-cycle reports that it did not converge on its own
    return its;
  }
  static constexpr HYPRE_Int kMaxIterations = 1000;
  static double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  void drop_hierarchy() {
    if (amg_) HYPRE_BoomerAMGDestroy(amg_);
    amg_ = nullptr;
    hierarchy_matrix_.reset();
  }
  const VapourGraph& g_;
  double tolerance_, flux_tolerance_;
  std::vector<double> wet_conductance_, wet_drive_;  // per row of a gas node: its wet links' sum, and their drive
  std::vector<std::int64_t> order_, place_;        // node of each row, row of each node
  HYPRE_Solver amg_ = nullptr;
  std::unique_ptr<Matrix> hierarchy_matrix_;  // the matrix the hierarchy was built from
  HYPRE_Int iterations_ = 0, fresh_iterations_ = 0;
  double solve_s_ = 0, setup_s_ = 0;
  std::int64_t solves_ = 0, setups_ = 0;
};

}  // namespace

std::unique_ptr<VapourSolver> make_amg_solver(const VapourGraph& graph, double tolerance, double flux_tolerance) {
  return std::make_unique<Amg>(graph, tolerance, flux_tolerance);
}

}  // namespace poredry::drying
