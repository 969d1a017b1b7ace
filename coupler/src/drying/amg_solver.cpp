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
#include <thread>
#include <type_traits>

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

// One process's rows of the vapour graph in the solve's numbering (nested dissection):
// rows [first, end) of n, each with its links to other rows (global numbers) and their
// conductances as the states of the two ends make them, and for the links that leave the
// block the place of their row among the block's outside neighbours (halo, sorted; -1 for
// a link inside). Made once; a solve then reads it front to back (through the network's
// numbering, the assembly was a large part of a drying).
struct RowGraph {
  std::int64_t n = 0, first = 0, end = 0;
  std::vector<std::int64_t> start{0};
  std::vector<HYPRE_Int> column, halo_place, halo;
  std::vector<double> g, to_wet, from_wet, bulk;  // per link: both gas, this gas and that wet, this wet and that gas
  std::int64_t rows() const { return end - first; }
};

// A block of hypre's compressed rows: the columns inside the block in its diagonal part, the
// others in its off-diagonal part (with one process, all of them in the diagonal part),
// filled in place by the caller.
struct Matrix {
  hypre_ParCSRMatrix* par = nullptr;
  Matrix(MPI_Comm comm, const RowGraph& blk, HYPRE_Int n_outside, HYPRE_Int n_diag, HYPRE_Int n_off) {
    HYPRE_BigInt starts[2] = {static_cast<HYPRE_BigInt>(blk.first), static_cast<HYPRE_BigInt>(blk.end)};
    par = hypre_ParCSRMatrixCreate(comm, static_cast<HYPRE_BigInt>(blk.n), static_cast<HYPRE_BigInt>(blk.n), starts,
                                   starts, n_outside, n_diag, n_off);
    check(hypre_ParCSRMatrixInitialize(par), "ParCSRMatrixInitialize");
  }
  Matrix(const Matrix&) = delete;
  Matrix& operator=(const Matrix&) = delete;
  ~Matrix() { hypre_ParCSRMatrixDestroy(par); }
  HYPRE_ParCSRMatrix handle() const { return reinterpret_cast<HYPRE_ParCSRMatrix>(par); }
};

struct Vector {
  hypre_ParVector* par = nullptr;
  explicit Vector(MPI_Comm comm, const RowGraph& blk) {
    HYPRE_BigInt starts[2] = {static_cast<HYPRE_BigInt>(blk.first), static_cast<HYPRE_BigInt>(blk.end)};
    par = hypre_ParVectorCreate(comm, static_cast<HYPRE_BigInt>(blk.n), starts);
    check(hypre_ParVectorInitialize(par), "ParVectorInitialize");
  }
  Vector(const Vector&) = delete;
  Vector& operator=(const Vector&) = delete;
  ~Vector() { hypre_ParVectorDestroy(par); }
  double* value() const { return hypre_VectorData(hypre_ParVectorLocalVector(par)); }
  HYPRE_ParVector handle() const { return reinterpret_cast<HYPRE_ParVector>(par); }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The state a solve starts from, in the solve's numbering, the same on every process: which
// rows are gas, and every row's value relative to the reference (a wet row's is its
// Dirichlet value, a gas row's the start), and the air's.
struct SolveState {
  std::vector<std::uint8_t> gas;
  std::vector<double> value;
  double air = 0;
};

// What every process of the solve holds and does: its rows of the graph, matrix and
// multigrid hierarchy, and its share of the conjugate gradients (their sums over all
// processes). Rank 0 decides when the hierarchy is rebuilt and tells the others.
class AmgPart {
 public:
  AmgPart(MPI_Comm comm, RowGraph graph)
      : comm_(comm), blk_(std::move(graph)), b_(comm, blk_), x_(comm, blk_), wet_conductance_(blk_.rows()),
        wet_drive_(blk_.rows()), used_(blk_.halo.size()) {}
  ~AmgPart() { drop_hierarchy(); }
  AmgPart(const AmgPart&) = delete;
  AmgPart& operator=(const AmgPart&) = delete;
  const RowGraph& graph() const { return blk_; }
  const double* solution() const { return x_.value(); }

  // Solves this process's rows (solution()); returns the iterations. setup: a new hierarchy
  // from this matrix first.
  HYPRE_Int solve(const SolveState& s, bool setup, double tolerance, double flux_tolerance, double* setup_s) {
    auto a = assemble(s);
    if (setup || !amg_) {
      drop_hierarchy();
      HYPRE_BoomerAMGCreate(&amg_);
      HYPRE_BoomerAMGSetPrintLevel(amg_, 0);
      HYPRE_BoomerAMGSetMaxIter(amg_, 1);  // one V-cycle per preconditioning
      HYPRE_BoomerAMGSetTol(amg_, 0.0);
      HYPRE_BoomerAMGSetCoarsenType(amg_, 10);  // HMIS, with extended+i interpolation
      HYPRE_BoomerAMGSetInterpType(amg_, 6);
      HYPRE_BoomerAMGSetPMaxElmts(amg_, 4);
      // aggressive coarsening on the first two levels: cheaper setups, needed less often, for
      // the same errors against exact (docs/benchmarks.md)
      HYPRE_BoomerAMGSetAggNumLevels(amg_, 2);
      // symmetric Gauss-Seidel keeps CG's preconditioner SPD (across processes: Jacobi
      // between their blocks, still symmetric); in one process its l1 variant (8) takes the
      // same iterations, each slower
      HYPRE_BoomerAMGSetRelaxType(amg_, 6);
      HYPRE_BoomerAMGSetStrongThreshold(amg_, 0.25);
      hierarchy_matrix_ = std::move(a);
      const auto t1 = std::chrono::steady_clock::now();
      check(HYPRE_BoomerAMGSetup(amg_, hierarchy_matrix_->handle(), b_.handle(), x_.handle()), "BoomerAMGSetup");
      if (setup_s) *setup_s += seconds_since(t1);
    }
    const Matrix& current = a ? *a : *hierarchy_matrix_;
    return conjugate_gradients(current.par, tolerance, flux_tolerance);
  }

 private:
  // This process's rows of the matrix over every node, as the row-add factor's: a gas
  // node's Laplacian row, an identity row (scaled by the node's own conductance sum, so that
  // every row has the same scale) for a wet one. Its dimension never changes, so a hierarchy
  // built for an earlier gas region still preconditions a later one (it only grows: a wet
  // node of now was wet then). Straight into hypre's arrays: the IJ interface hashes and
  // sorts every entry, at every solve.
  std::unique_ptr<Matrix> assemble(const SolveState& s) {
    const std::int64_t rows = blk_.rows();
    const std::uint8_t* gas = s.gas.data();
    const double* v = s.value.data();
    HYPRE_Int n_diag = 0, n_off = 0;  // a gas row holds its gas neighbours, a wet row its diagonal alone
    std::fill(used_.begin(), used_.end(), -1);
    for (std::int64_t r = 0; r < rows; ++r) {
      ++n_diag;
      if (!gas[blk_.first + r]) continue;
      for (std::int64_t k = blk_.start[r]; k < blk_.start[r + 1]; ++k)
        if (gas[blk_.column[k]]) {
          if (blk_.halo_place[k] < 0) {
            ++n_diag;
          } else {
            ++n_off;
            used_[blk_.halo_place[k]] = 0;
          }
        }
    }
    HYPRE_Int n_outside = 0;  // the outside rows a gas link reaches, numbered in order
    for (auto& u : used_)
      if (u == 0) u = n_outside++;
    auto a = std::make_unique<Matrix>(comm_, blk_, n_outside, n_diag, n_off);
    hypre_CSRMatrix* d = hypre_ParCSRMatrixDiag(a->par);
    hypre_CSRMatrix* o = hypre_ParCSRMatrixOffd(a->par);
    HYPRE_Int *di = hypre_CSRMatrixI(d), *dj = hypre_CSRMatrixJ(d), *oi = hypre_CSRMatrixI(o);
    HYPRE_Int* oj = hypre_CSRMatrixJ(o);
    double *dv = hypre_CSRMatrixData(d), *ov = hypre_CSRMatrixData(o);
    HYPRE_BigInt* map = hypre_ParCSRMatrixColMapOffd(a->par);
    for (std::size_t h = 0; h < used_.size(); ++h)
      if (used_[h] >= 0) map[used_[h]] = blk_.halo[h];
    double *b = b_.value(), *x = x_.value();
    HYPRE_Int kd = 0, ko = 0;
    for (std::int64_t r = 0; r < rows; ++r) {
      const std::int64_t row = blk_.first + r;
      di[r] = kd, oi[r] = ko;
      const HYPRE_Int diagonal = kd++;  // hypre's smoothers read a row's diagonal first
      double diag = blk_.bulk[r], rhs = blk_.bulk[r] * s.air, wet_g = 0, wet_drive = 0;
      for (std::int64_t k = blk_.start[r]; k < blk_.start[r + 1]; ++k) {
        const HYPRE_Int c = blk_.column[k];
        if (!gas[row]) {
          diag += gas[c] ? blk_.from_wet[k] : blk_.g[k];
        } else if (gas[c]) {
          diag += blk_.g[k];
          if (blk_.halo_place[k] < 0) {
            dj[kd] = static_cast<HYPRE_Int>(c - blk_.first), dv[kd++] = -blk_.g[k];
          } else {
            oj[ko] = used_[blk_.halo_place[k]], ov[ko++] = -blk_.g[k];
          }
        } else {
          diag += blk_.to_wet[k];
          rhs += blk_.to_wet[k] * v[c];
          wet_g += blk_.to_wet[k];
          wet_drive += blk_.to_wet[k] * v[c];
        }
      }
      if (!gas[row]) {
        diag = diag > 0 ? diag : 1.0;  // an isolated wet pore
        rhs = diag * v[row];
      }
      dj[diagonal] = static_cast<HYPRE_Int>(r);
      dv[diagonal] = diag;
      b[r] = rhs;
      x[r] = v[row];  // the last field: a start close to the answer
      wet_conductance_[r] = wet_g;
      wet_drive_[r] = wet_drive;
    }
    di[rows] = kd, oi[rows] = ko;
    hypre_ParCSRMatrixSetNumNonzeros(a->par);
    hypre_MatvecCommPkgCreate(a->par);
    return a;
  }

  // Conjugate gradients preconditioned with one V-cycle of the hierarchy, from the last field.
  // They stop at a residual of `tolerance` of the drive, or once the flux imbalance left
  // (the sum of |residual| over the nodes, the vapour a node gains or loses that it should
  // not, kg/s) is at most flux_tolerance of both the evaporation rate and the imbalance the
  // solve started from. The full solve only has to remove what the local re-solves held (a
  // tenth of the rate or so, compensated) and the imbalance bounds the error of the rates it
  // leaves: at 0.1 about half the iterations of the full tolerance, the drying time moved by
  // less than 1e-4 of itself (docs/benchmarks.md).
  HYPRE_Int conjugate_gradients(hypre_ParCSRMatrix* a, double tolerance, double flux_tolerance) {
    const std::int64_t n = blk_.rows();
    const double* b = b_.value();
    double* x = x_.value();
    Vector rv(comm_, blk_), zv(comm_, blk_), pv(comm_, blk_), qv(comm_, blk_);
    double *r = rv.value(), *z = zv.value(), *p = pv.value(), *q = qv.value();
    std::copy(b, b + n, r);
    hypre_ParCSRMatrixMatvec(-1.0, a, x_.par, 1.0, rv.par);
    auto sum = [&](double* values, int count) {
      MPI_Allreduce(MPI_IN_PLACE, values, count, MPI_DOUBLE, MPI_SUM, comm_);
    };
    double bb = 0;
    for (std::int64_t i = 0; i < n; ++i) bb += b[i] * b[i];
    sum(&bb, 1);
    if (bb == 0) {  // no drive (every node gas and the air at the reference): a uniform field
      std::fill(x, x + n, 0.0);
      return 0;
    }
    const double residual_stop = tolerance * std::sqrt(bb);
    // x += alpha p and r -= alpha q, then the imbalance (sum of |r|), the residual's norm and
    // the evaporation rate at the new iterate from every gas node's wet links (both 0 on a wet
    // node's row), in one pass
    double imbalance = 0, residual = 0, evaporation = 0;
    auto step = [&](double alpha) {
      double s[3] = {0, 0, 0};
      for (std::int64_t i = 0; i < n; ++i) {
        if (alpha != 0) x[i] += alpha * p[i], r[i] -= alpha * q[i];
        s[0] += std::abs(r[i]);
        s[1] += r[i] * r[i];
        s[2] += wet_drive_[i] - wet_conductance_[i] * x[i];
      }
      sum(s, 3);
      imbalance = s[0], residual = std::sqrt(s[1]), evaporation = std::abs(s[2]);
    };
    step(0.0);
    const double start_imbalance = imbalance;
    auto done = [&] {
      return residual <= residual_stop ||
             (flux_tolerance > 0 && imbalance <= flux_tolerance * std::min(start_imbalance, evaporation));
    };
    HYPRE_Int its = 0;
    double rz = 0;
    // no more progress (the iteration limit, or round-off at convergence): near enough, or an
    // error that says how far the solve got (every process decides alike, on the same sums)
    auto stalled = [&] {
      if (residual <= 100 * residual_stop) return;
      throw Error(fmt::format("vapour system: conjugate gradients stopped at a relative residual of {:.3g} after {} "
                              "iterations (asked {:.3g})",
                              residual / std::sqrt(bb), its, tolerance));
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
      sum(&rz_next, 1);
      const double beta = its == 0 ? 0.0 : rz_next / rz;
      for (std::int64_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
      rz = rz_next;
      hypre_ParCSRMatrixMatvec(1.0, a, pv.par, 0.0, qv.par);
      double pq = 0;
      for (std::int64_t i = 0; i < n; ++i) pq += p[i] * q[i];
      sum(&pq, 1);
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
  void drop_hierarchy() {
    if (amg_) HYPRE_BoomerAMGDestroy(amg_);
    amg_ = nullptr;
    hierarchy_matrix_.reset();
  }
  MPI_Comm comm_;
  RowGraph blk_;
  Vector b_, x_;  // this process's rows of the right-hand side and of the field
  std::vector<double> wet_conductance_, wet_drive_;  // per gas row: its wet links' sum, and their drive
  std::vector<HYPRE_Int> used_;  // per halo row: its column in the off-diagonal part, -1 unused
  HYPRE_Solver amg_ = nullptr;
  std::unique_ptr<Matrix> hierarchy_matrix_;  // the matrix the hierarchy was built from
};

// Rank 0 and the processes that serve its solves. Once: each one's rows of the graph. Per
// solve: a command with the tolerances and the air's value, then the state (every row's
// gas flag and value); back: the process's rows of the field.
enum Command : int { kStop = 0, kSolve = 1, kSolveSetup = 2, kGraph = 3 };
constexpr int kTagCommand = 7300, kTagData = 7301;

template <class T>
MPI_Datatype mpi_type() {
  if constexpr (std::is_same_v<T, double>) return MPI_DOUBLE;
  else if constexpr (std::is_same_v<T, std::int64_t>) return MPI_INT64_T;
  else if constexpr (std::is_same_v<T, std::uint8_t>) return MPI_UINT8_T;
  else return MPI_INT;
}
template <class T>
void send_all(const std::vector<T>& v, int to, MPI_Comm comm) {
  const std::int64_t size = static_cast<std::int64_t>(v.size());
  MPI_Send(&size, 1, MPI_INT64_T, to, kTagData, comm);
  MPI_Send(v.data(), static_cast<int>(size), mpi_type<T>(), to, kTagData, comm);
}
template <class T>
void receive_all(std::vector<T>& v, MPI_Comm comm) {
  std::int64_t size = 0;
  MPI_Recv(&size, 1, MPI_INT64_T, 0, kTagData, comm, MPI_STATUS_IGNORE);
  v.resize(size);
  MPI_Recv(v.data(), static_cast<int>(size), mpi_type<T>(), 0, kTagData, comm, MPI_STATUS_IGNORE);
}

void send_graph(const RowGraph& blk, int to, MPI_Comm comm) {
  const std::int64_t head[3] = {blk.n, blk.first, blk.end};
  MPI_Send(head, 3, MPI_INT64_T, to, kTagData, comm);
  send_all(blk.start, to, comm);
  for (const auto* v : {&blk.column, &blk.halo_place, &blk.halo}) send_all(*v, to, comm);
  for (const auto* v : {&blk.g, &blk.to_wet, &blk.from_wet, &blk.bulk}) send_all(*v, to, comm);
}
RowGraph receive_graph(MPI_Comm comm) {
  RowGraph blk;
  std::int64_t head[3];
  MPI_Recv(head, 3, MPI_INT64_T, 0, kTagData, comm, MPI_STATUS_IGNORE);
  blk.n = head[0], blk.first = head[1], blk.end = head[2];
  receive_all(blk.start, comm);
  for (auto* v : {&blk.column, &blk.halo_place, &blk.halo}) receive_all(*v, comm);
  for (auto* v : {&blk.g, &blk.to_wet, &blk.from_wet, &blk.bulk}) receive_all(*v, comm);
  return blk;
}

// A message from rank 0, waited for asleep: between solves (rank 0's jumps and local
// re-solves, most of the wall time early in a drying) a blocking receive would spin a core
// at 100 % all along.
void wait_for_command(double* message, MPI_Comm comm) {
  MPI_Request pending;
  MPI_Irecv(message, 4, MPI_DOUBLE, 0, kTagCommand, comm, &pending);
  for (int arrived = 0;;) {
    MPI_Test(&pending, &arrived, MPI_STATUS_IGNORE);
    if (arrived) return;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}

class Amg : public VapourSolver {
 public:
  Amg(const VapourGraph& g, double tolerance, double flux_tolerance, MPI_Comm comm)
      : g_(g), tolerance_(tolerance), flux_tolerance_(flux_tolerance), comm_(comm) {
    ensure_hypre();
    if (g.n + g.start[g.n] > std::numeric_limits<HYPRE_Int>::max())
      throw Error(fmt::format("vapour system: {} nodes and {} links are more than this hypre build indexes "
                              "(32-bit): use full_solver = \"factor\"", g.n, g.start[g.n] / 2));
    MPI_Comm_size(comm_, &ranks_);
    order_rows();
    // consecutive rows of the nested-dissection order to each process (the first cut of the
    // graph in two falls between the halves)
    for (int w = ranks_ - 1; w >= 0; --w) {
      RowGraph blk = row_graph(g_.n * w / ranks_, g_.n * (w + 1) / ranks_);
      if (w > 0) {
        const double message[4] = {static_cast<double>(kGraph), 0, 0, 0};
        MPI_Send(message, 4, MPI_DOUBLE, w, kTagCommand, comm_);
        send_graph(blk, w, comm_);
      } else {
        part_ = std::make_unique<AmgPart>(comm_, std::move(blk));
      }
    }
    state_.gas.resize(g_.n);
    state_.value.resize(g_.n);
  }

  // The rows in nested-dissection order (METIS through CHOLMOD, postordered): neighbours in
  // the network are then near in memory, where the network's own numbering scatters them
  // (a third of the links more than n/20 rows apart). It pays once the vectors and the matrix
  // no longer fit in the cache (docs/benchmarks.md); the ordering is made once. Without METIS,
  // the network's order.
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

  RowGraph row_graph(std::int64_t first, std::int64_t end) const {
    RowGraph blk;
    blk.n = g_.n, blk.first = first, blk.end = end;
    for (std::int64_t r = first; r < end; ++r) {
      const std::int64_t i = order_[r];
      blk.bulk.push_back(g_.bulk[i]);
      for (std::int64_t e = g_.start[i]; e < g_.start[i + 1]; ++e) {
        const std::int64_t c = place_[g_.adj[e]];
        blk.column.push_back(static_cast<HYPRE_Int>(c));
        blk.g.push_back(g_.g[e]);
        blk.to_wet.push_back(g_.to_wet(e));
        blk.from_wet.push_back(g_.from_wet(e));
        if (c < first || c >= end) blk.halo.push_back(static_cast<HYPRE_Int>(c));
      }
      blk.start.push_back(static_cast<std::int64_t>(blk.column.size()));
    }
    std::sort(blk.halo.begin(), blk.halo.end());
    blk.halo.erase(std::unique(blk.halo.begin(), blk.halo.end()), blk.halo.end());
    blk.halo_place.resize(blk.column.size());
    for (std::size_t k = 0; k < blk.column.size(); ++k) {
      const HYPRE_Int c = blk.column[k];
      blk.halo_place[k] = c >= first && c < end ? -1
                          : static_cast<HYPRE_Int>(std::lower_bound(blk.halo.begin(), blk.halo.end(), c) -
                                                   blk.halo.begin());
    }
    return blk;
  }

  SolverStats stats() const override {
    SolverStats s;
    s.ordering = "amg";
    s.solve_s = solve_s_;
    s.factorise_s = setup_s_;  // the multigrid hierarchies' setups
    s.solves = solves_;
    s.updates = setups_;
    s.threads = ranks_;  // the processes of the solve
    return s;
  }
  void set_gas(std::int64_t) override {}

  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t n = g_.n;
    // unknowns relative to a wet node's value (u* without Kelvin): the right-hand side is then
    // the drive itself, not u* on every wet row, and the tolerance is relative to that drive
    // (relative to u*, a residual tolerance far below the drive's size still moved a drying time
  // by several per cent)
    double ref = u_bulk;
    for (std::int64_t i = 0; i < n; ++i)
      if (!gas[i]) {
        ref = u[i];
        break;
      }
    for (std::int64_t r = 0; r < n; ++r) {
      const std::int64_t i = order_[r];
      state_.gas[r] = gas[i];
      state_.value[r] = u[i] - ref;
    }
    state_.air = u_bulk - ref;
    // a new hierarchy when the last solve took twice the iterations of the first solve on
    // its hierarchy (the gas region has moved on from the one it was built for)
    const bool setup = solves_ == 0 || iterations_ > 2 * fresh_iterations_ + 2;
    const double message[4] = {static_cast<double>(setup ? kSolveSetup : kSolve), tolerance_, flux_tolerance_,
                               state_.air};
    for (int to = 1; to < ranks_; ++to) {
      MPI_Send(message, 4, MPI_DOUBLE, to, kTagCommand, comm_);
      MPI_Send(state_.gas.data(), static_cast<int>(n), MPI_UINT8_T, to, kTagData, comm_);
      MPI_Send(state_.value.data(), static_cast<int>(n), MPI_DOUBLE, to, kTagData, comm_);
    }
    double setup_s = 0;
    const HYPRE_Int its = part_->solve(state_, setup, tolerance_, flux_tolerance_, &setup_s);
    if (setup) setup_s_ += setup_s, ++setups_;
    iterations_ = its;
    if (setup) fresh_iterations_ = its;
    const RowGraph& own = part_->graph();
    std::copy(part_->solution(), part_->solution() + own.rows(), state_.value.begin() + own.first);
    for (int from = 1; from < ranks_; ++from) {
      const std::int64_t first = n * from / ranks_, end = n * (from + 1) / ranks_;
      MPI_Recv(state_.value.data() + first, static_cast<int>(end - first), MPI_DOUBLE, from, kTagData, comm_,
               MPI_STATUS_IGNORE);
    }
    for (std::int64_t r = 0; r < n; ++r) {
      const std::int64_t i = order_[r];
      if (gas[i]) u[i] = ref + state_.value[r];
    }
    ++solves_;
    solve_s_ += seconds_since(t0);
  }

 private:
  const VapourGraph& g_;
  double tolerance_, flux_tolerance_;
  MPI_Comm comm_;
  int ranks_ = 1;
  std::unique_ptr<AmgPart> part_;             // this process's rows
  std::vector<std::int64_t> order_, place_;  // node of each row, row of each node
  SolveState state_;
  HYPRE_Int iterations_ = 0, fresh_iterations_ = 0;
  double solve_s_ = 0, setup_s_ = 0;
  std::int64_t solves_ = 0, setups_ = 0;
};

}  // namespace

std::unique_ptr<VapourSolver> make_amg_solver(const VapourGraph& graph, double tolerance, double flux_tolerance,
                                              MPI_Comm comm) {
  return std::make_unique<Amg>(graph, tolerance, flux_tolerance, comm);
}

void serve_amg_solves(MPI_Comm comm) {
  ensure_hypre();
  // the graph comes when rank 0 makes its solver; a drying that fails before that sends the
  // stop alone. A new graph may come at any time: rank 0 makes its solver again when it
  // restores a checkpoint (the gas region of the saved state), and this rank follows it;
  // the new part is made before the old one goes, in rank 0's order
  std::unique_ptr<AmgPart> part;
  SolveState state;
  for (double message[4];;) {
    wait_for_command(message, comm);
    const int command = static_cast<int>(message[0]);
    if (command == kStop) return;
    if (command == kGraph) {
      auto next = std::make_unique<AmgPart>(comm, receive_graph(comm));
      part = std::move(next);
      continue;
    }
    if (!part) throw Error("amg: a solve was asked for before the graph came");
    state.air = message[3];
    state.gas.resize(part->graph().n);
    state.value.resize(part->graph().n);
    MPI_Recv(state.gas.data(), static_cast<int>(state.gas.size()), MPI_UINT8_T, 0, kTagData, comm, MPI_STATUS_IGNORE);
    MPI_Recv(state.value.data(), static_cast<int>(state.value.size()), MPI_DOUBLE, 0, kTagData, comm,
             MPI_STATUS_IGNORE);
    try {
      part->solve(state, command == kSolveSetup, message[1], message[2], nullptr);
    } catch (const Error&) {
      continue;  // rank 0 met the same (the stop is decided on sums every process shares) and reports it
    }
    MPI_Send(part->solution(), static_cast<int>(part->graph().rows()), MPI_DOUBLE, 0, kTagData, comm);
  }
}

void stop_amg_solves(MPI_Comm comm) {
  int ranks = 1;
  MPI_Comm_size(comm, &ranks);
  const double message[4] = {static_cast<double>(kStop), 0, 0, 0};
  for (int to = 1; to < ranks; ++to) MPI_Send(message, 4, MPI_DOUBLE, to, kTagCommand, comm);
}

}  // namespace poredry::drying
