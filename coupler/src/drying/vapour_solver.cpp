#include "vapour_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
#include <cholmod.h>

#include <Eigen/Sparse>
#include <Eigen/Dense>
#include <Eigen/SparseCholesky>

#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry::drying {
namespace {

struct Common {
  cholmod_common c;
  // simplicial: row-add works on simplicial LDL' only; otherwise CHOLMOD's own choice
  explicit Common(bool simplicial) {
    cholmod_start(&c);
    if (simplicial) {
      c.supernodal = CHOLMOD_SIMPLICIAL;
      c.final_ll = 0;
    }
    c.print = 0;
  }
  // CHOLMOD's nested dissection (METIS separators, CAMD within): on the vapour graphs of
  // packings it leaves fewer factor entries than CHOLMOD's default AMD, and the row-adds and
  // solves touch fewer columns (docs/benchmarks.md); postordered, as the multithreaded solve needs
  void nested_dissection() {
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_NESDIS;
    c.postorder = 1;
  }
  // back to CHOLMOD's own choice (a CHOLMOD built without METIS)
  void default_ordering() { c.nmethods = 0; }
  ~Common() { cholmod_finish(&c); }
};

const char* ordering_name(int o) {
  switch (o) {
    case CHOLMOD_NATURAL: return "natural";
    case CHOLMOD_GIVEN: return "given";
    case CHOLMOD_AMD: return "amd";
    case CHOLMOD_METIS: return "metis";
    case CHOLMOD_NESDIS: return "nesdis";
    case CHOLMOD_COLAMD: return "colamd";
    case CHOLMOD_POSTORDERED: return "postordered";
    default: return "unknown";
  }
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Right-hand side: wet neighbours and the bulk air are the Dirichlet values.
void build_rhs(const VapourGraph& gr, const std::vector<std::uint8_t>& gas, double u_bulk, const std::vector<double>& u,
               double* b, const std::vector<std::int64_t>* compact) {
  for (std::int64_t i = 0; i < gr.n; ++i) {
    if (!gas[i]) {
      if (!compact) b[i] = u[i];
      continue;
    }
    double s = gr.bulk[i] * u_bulk;
    for (std::int64_t e = gr.start[i]; e < gr.start[i + 1]; ++e)
      if (!gas[gr.adj[e]]) s += gr.to_wet(e) * u[gr.adj[e]];
    b[compact ? (*compact)[i] : i] = s;
  }
}

// residual r = b - A u over the gas nodes (A from the graph), for iterative refinement
void residual(const VapourGraph& gr, const std::vector<std::uint8_t>& gas, double u_bulk, const std::vector<double>& u,
              double* r) {
  for (std::int64_t i = 0; i < gr.n; ++i) {
    if (!gas[i]) {
      r[i] = 0.0;
      continue;
    }
    double s = gr.bulk[i] * (u_bulk - u[i]);
    for (std::int64_t e = gr.start[i]; e < gr.start[i + 1]; ++e)
      s += (gas[gr.adj[e]] ? gr.g[e] : gr.to_wet(e)) * (u[gr.adj[e]] - u[i]);
    r[i] = s;
  }
}

// of a gas node's row: its links to gas neighbours and to the menisci of wet ones
double diagonal(const VapourGraph& gr, const std::vector<std::uint8_t>& gas, std::int64_t i) {
  double d = gr.bulk[i];
  for (std::int64_t e = gr.start[i]; e < gr.start[i + 1]; ++e) d += gas[gr.adj[e]] ? gr.g[e] : gr.to_wet(e);
  // a gas node with no link at all (a pore behind closed throats only, which a rebuilt
  // network of moved particles can leave dry) exchanges nothing: a unit row keeps the system
  // definite and holds it at the bulk value (its right-hand side is 0)
  return d > 0 ? d : 1.0;
}

class Reference : public VapourSolver {
 public:
  Reference(const VapourGraph& gr, const std::vector<std::uint8_t>&) : gr_(gr) {}
  void set_gas(std::int64_t) override {}
  SolverStats stats() const { return {}; }
  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    std::vector<std::int64_t> compact(gr_.n, -1);
    std::int64_t m = 0;
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) compact[i] = m++;
    if (m == 0) return;
    std::int64_t nnz = 0;
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) nnz += 1 + (gr_.start[i + 1] - gr_.start[i]);
    cholmod_triplet* t = cholmod_allocate_triplet(m, m, nnz, -1, CHOLMOD_REAL, &cm_.c);
    auto* ti = static_cast<int*>(t->i);
    auto* tj = static_cast<int*>(t->j);
    auto* tx = static_cast<double*>(t->x);
    std::size_t k = 0;
    for (std::int64_t i = 0; i < gr_.n; ++i) {
      if (!gas[i]) continue;
      ti[k] = tj[k] = static_cast<int>(compact[i]);
      tx[k++] = diagonal(gr_, gas, i);
      for (std::int64_t e = gr_.start[i]; e < gr_.start[i + 1]; ++e) {
        std::int64_t j = gr_.adj[e];
        if (gas[j] && j < i) {  // lower triangle
          ti[k] = static_cast<int>(compact[i]);
          tj[k] = static_cast<int>(compact[j]);
          tx[k++] = -gr_.g[e];
        }
      }
    }
    t->nnz = k;
    cholmod_sparse* a = cholmod_triplet_to_sparse(t, k, &cm_.c);
    cholmod_free_triplet(&t, &cm_.c);
    cholmod_factor* l = cholmod_analyze(a, &cm_.c);
    cholmod_factorize(a, l, &cm_.c);
    if (cm_.c.status != CHOLMOD_OK) throw Error("vapour system: CHOLMOD factorisation failed (not positive definite?)");
    cholmod_dense* b = cholmod_zeros(m, 1, CHOLMOD_REAL, &cm_.c);
    build_rhs(gr_, gas, u_bulk, u, static_cast<double*>(b->x), &compact);
    cholmod_dense* x = cholmod_solve(CHOLMOD_A, l, b, &cm_.c);
    const double* xv = static_cast<double*>(x->x);
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) u[i] = xv[compact[i]];
    cholmod_free_dense(&x, &cm_.c);
    cholmod_free_dense(&b, &cm_.c);
    cholmod_free_factor(&l, &cm_.c);
    cholmod_free_sparse(&a, &cm_.c);
  }

 private:
  const VapourGraph& gr_;
  Common cm_{false};  // the baseline: CHOLMOD's own choice of method and ordering
};


// Triangular solves with a simplicial LDL' factor of CHOLMOD (column j: the diagonal D_jj
// first, then the entries of L below it, rows sorted), in the factor's permuted order.
// Two things CHOLMOD's own solve cannot do:
// - a right-hand side nonzero at a few rows only (the residual after one node turned to
//   gas) needs the forward solve only on their etree paths to the root;
// - the backward solve splits below the top separators into subtrees that need nothing of
//   each other, solved on two threads.
class FactorSolve {
 public:
  // parent: the elimination tree of the whole pattern (every future factor is a part of
  // it), weight: each column's count in the symbolic factor; the ordering is postordered.
  void plan(const std::vector<std::int64_t>& parent, const std::vector<double>& weight, unsigned threads) {
    const std::int64_t n = static_cast<std::int64_t>(parent.size());
    seen_.assign(n, 0);
    top_.clear();
    bins_.clear();
    parent_ = parent;
    need_.assign(n, 0);
    size_.assign(n, 1);
    auto& size = size_;
    std::vector<std::int64_t> first_child(n, -1), next_sibling(n, -1);
    std::vector<double> w(weight);
    std::vector<std::int64_t> roots;
    for (std::int64_t j = 0; j < n; ++j) {  // children have smaller indices than parents
      if (parent[j] >= 0) {
        size[parent[j]] += size[j];
        w[parent[j]] += w[j];
        next_sibling[j] = first_child[parent[j]];
        first_child[parent[j]] = j;
      } else {
        roots.push_back(j);
      }
    }
    postordered_ = true;
    for (std::int64_t j = 0; j < n; ++j)  // postordered: a subtree is a contiguous range
      if (parent[j] >= 0 && (j < parent[j] - size[parent[j]] + 1)) postordered_ = false;
    if (!postordered_) return;  // serial, and no subtree is skipped
    if (threads < 2) return;
    // Peel the heaviest subtree into the serial top set until the remaining subtrees,
    // largest first into the lightest bin, balance the bins to 10 %.
    std::vector<std::int64_t> open = roots;
    // (a top separator is a chain of single children in the tree, thousands long at 20,000
    // particles: the rounds are bounded by the tree, not by a count)
    while (!open.empty()) {
      std::sort(open.begin(), open.end(), [&](auto a, auto b) { return w[a] > w[b] || (w[a] == w[b] && a < b); });
      std::vector<double> load(threads, 0.0);
      std::vector<std::vector<std::int64_t>> bins(threads);
      for (auto r : open) {
        const auto k = std::min_element(load.begin(), load.end()) - load.begin();
        load[k] += w[r];
        bins[k].push_back(r);
      }
      if (*std::min_element(load.begin(), load.end()) >= 0.9 * *std::max_element(load.begin(), load.end())) {
        bins_.assign(threads, {});
        for (unsigned k = 0; k < threads; ++k) {
          for (auto r : bins[k]) bins_[k].push_back({r - size[r] + 1, r + 1});
          std::sort(bins_[k].begin(), bins_[k].end());
        }
        std::sort(top_.begin(), top_.end());
        return;
      }
      const std::int64_t heavy = open.front();
      open.erase(open.begin());
      top_.push_back(heavy);
      for (auto c = first_child[heavy]; c >= 0; c = next_sibling[c]) open.push_back(c);
    }
    top_.clear();  // no balanced split: serial
    bins_.clear();
  }

  int threads() const { return bins_.empty() ? 1 : static_cast<int>(bins_.size()); }

  // Column j (factor order) is needed (+1) or no longer needed (-1): the count of needed
  // columns in every subtree on its path to the root follows. An update's backward solve
  // skips the subtrees that hold none: their values are exact only after a full solve.
  void need(std::int64_t j, int change) {
    for (; j >= 0; j = parent_[j]) need_[j] += change;
  }
  // Column j is needed from now on, for good (a gas node of the whole field): its path is
  // marked up to the first ancestor already marked, so that marking every column costs
  // one pass over the tree. Not to be mixed with need() on the same solver.
  void need_for_good(std::int64_t j) {
    for (; j >= 0 && need_[j] == 0; j = parent_[j]) need_[j] = 1;
  }

  // y (permuted order) holds b on entry and x = (L D L')^-1 b on return. rows: where b can
  // be nonzero, or nullptr for a dense b.
  void solve(const cholmod_factor* l, double* y, const std::vector<std::int64_t>* rows, bool skip_unneeded = false) {
    const bool skip = skip_unneeded && postordered_;
    const int* p = static_cast<const int*>(l->p);
    const int* nz = static_cast<const int*>(l->nz);
    const int* li = static_cast<const int*>(l->i);
    const double* lx = static_cast<const double*>(l->x);
    const std::int64_t n = static_cast<std::int64_t>(l->n);
    auto forward_column = [&](std::int64_t j) {
      const double yj = y[j];
      if (yj != 0.0)
        for (int q = p[j] + 1; q < p[j] + nz[j]; ++q) y[li[q]] -= lx[q] * yj;
      y[j] = yj / lx[p[j]];
    };
    if (rows) {
      const std::int64_t top = find_reach(l, *rows);
      for (std::int64_t t = top; t < n; ++t) {
        forward_column(reach_[t]);
        seen_[reach_[t]] = 0;
      }
    } else {
      for (std::int64_t j = 0; j < n; ++j) forward_column(j);
    }
    auto backward = [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t j = end - 1; j >= begin; --j) {
        if (skip && need_[j] == 0) {  // the subtree below j is [j - size + 1, j]
          j -= size_[j] - 1;
          continue;
        }
        // four partial sums: the gathers of a long column overlap instead of waiting on
        // one chain of additions
        double s0 = y[j], s1 = 0, s2 = 0, s3 = 0;
        int q = p[j] + 1;
        const int q_end = p[j] + nz[j];
        for (; q + 3 < q_end; q += 4) {
          s0 -= lx[q] * y[li[q]];
          s1 -= lx[q + 1] * y[li[q + 1]];
          s2 -= lx[q + 2] * y[li[q + 2]];
          s3 -= lx[q + 3] * y[li[q + 3]];
        }
        for (; q < q_end; ++q) s0 -= lx[q] * y[li[q]];
        y[j] = (s0 + s1) + (s2 + s3);
      }
    };
    run_backward(n, backward);
  }

  // solve() for K right-hand sides at once, y row-major (n x K, node j's K values
  // together): the factor, which bounds the cost, is read once for all of them. rows: where
  // some column of b can be nonzero. Unneeded subtrees are always skipped (update solves).
  template <int K>
  void solve_block(const cholmod_factor* l, double* y, const std::vector<std::int64_t>& rows) {
    const bool skip = postordered_;
    const int* p = static_cast<const int*>(l->p);
    const int* nz = static_cast<const int*>(l->nz);
    const int* li = static_cast<const int*>(l->i);
    const double* lx = static_cast<const double*>(l->x);
    const std::int64_t n = static_cast<std::int64_t>(l->n);
    const std::int64_t top = find_reach(l, rows);
    for (std::int64_t t = top; t < n; ++t) {
      const std::int64_t j = reach_[t];
      seen_[j] = 0;
      double* yj = y + j * K;
      bool any = false;
      for (int k = 0; k < K; ++k) any |= yj[k] != 0.0;
      if (any)
        for (int q = p[j] + 1; q < p[j] + nz[j]; ++q) {
          double* yi = y + static_cast<std::int64_t>(li[q]) * K;
          const double v = lx[q];
          for (int k = 0; k < K; ++k) yi[k] -= v * yj[k];
        }
      const double d = 1.0 / lx[p[j]];
      for (int k = 0; k < K; ++k) yj[k] *= d;
    }
    auto backward = [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t j = end - 1; j >= begin; --j) {
        if (skip && need_[j] == 0) {
          j -= size_[j] - 1;
          continue;
        }
        double s[K];
        double* yj = y + j * K;
        for (int k = 0; k < K; ++k) s[k] = yj[k];
        for (int q = p[j] + 1; q < p[j] + nz[j]; ++q) {
          const double* yi = y + static_cast<std::int64_t>(li[q]) * K;
          const double v = lx[q];
          for (int k = 0; k < K; ++k) s[k] -= v * yi[k];
        }
        for (int k = 0; k < K; ++k) yj[k] = s[k];
      }
    };
    run_backward(n, backward);
  }

 private:
  // The reach of the rows on the factor's etree (a column's parent is its first off-diagonal
  // row: CHOLMOD keeps the rows of a column sorted), in a topological order without a sort:
  // each new path segment goes before those found earlier. It is reach_[top, n); returns top.
  std::int64_t find_reach(const cholmod_factor* l, const std::vector<std::int64_t>& rows) {
    const int* p = static_cast<const int*>(l->p);
    const int* nz = static_cast<const int*>(l->nz);
    const int* li = static_cast<const int*>(l->i);
    const std::int64_t n = static_cast<std::int64_t>(l->n);
    reach_.resize(n);
    std::int64_t top = n;
    for (auto r : rows) {
      segment_.clear();
      for (std::int64_t j = r; j >= 0 && !seen_[j]; j = nz[j] > 1 ? li[p[j] + 1] : -1) {
        seen_[j] = 1;
        segment_.push_back(j);
      }
      while (!segment_.empty()) {
        reach_[--top] = segment_.back();
        segment_.pop_back();
      }
    }
    return top;
  }
  // The backward solve's schedule: the top separators serially, then each thread's subtrees.
  template <class Backward>
  void run_backward(std::int64_t n, const Backward& backward) {
    if (top_.empty()) {
      backward(0, n);
      return;
    }
    for (auto it = top_.rbegin(); it != top_.rend(); ++it) backward(*it, *it + 1);
    auto bin = [&](std::size_t k) {
      for (auto it = bins_[k].rbegin(); it != bins_[k].rend(); ++it) backward(it->first, it->second);
    };
    std::vector<std::thread> helpers;
    for (std::size_t k = 1; k < bins_.size(); ++k) helpers.emplace_back(bin, k);
    bin(0);
    for (auto& t : helpers) t.join();
  }

  std::vector<std::int64_t> top_;                                   // solved first, serially
  std::vector<std::vector<std::pair<std::int64_t, std::int64_t>>> bins_;  // column ranges, one list per thread
  std::vector<std::uint8_t> seen_;
  std::vector<std::int64_t> reach_, segment_;
  std::vector<std::int64_t> parent_, size_;  // the elimination tree of the whole pattern
  std::vector<std::int32_t> need_;           // needed columns in each subtree
  bool postordered_ = false;
};

class RowAdd : public VapourSolver {
 public:
  RowAdd(const VapourGraph& gr, const std::vector<std::uint8_t>& gas, int threads, bool skip_unread,
         GraphOrdering* ordering)
      : gr_(gr), gas_(gas), skip_unread_(skip_unread) {
    // Analyse the pattern of the whole graph once (the fill of every future state), then
    // factorise the initial matrix: Laplacian rows for gas nodes, identity for wet ones.
    const std::int64_t n = gr.n;
    std::int64_t nnz = n + gr.adj.size() / 2 + 1;
    cholmod_triplet* t = cholmod_allocate_triplet(n, n, nnz, -1, CHOLMOD_REAL, &cm_.c);
    auto* ti = static_cast<int*>(t->i);
    auto* tj = static_cast<int*>(t->j);
    auto* tx = static_cast<double*>(t->x);
    std::size_t k = 0;
    for (std::int64_t i = 0; i < n; ++i) {
      ti[k] = tj[k] = static_cast<int>(i);
      tx[k++] = gas_[i] ? diagonal(gr, gas_, i) : 1.0;
      for (std::int64_t e = gr.start[i]; e < gr.start[i + 1]; ++e) {
        std::int64_t j = gr.adj[e];
        if (j < i) {
          ti[k] = static_cast<int>(i);
          tj[k] = static_cast<int>(j);
          tx[k++] = (gas_[i] && gas_[j]) ? -gr.g[e] : 0.0;  // explicit zeros keep the full pattern
        }
      }
    }
    t->nnz = k;
    a_ = cholmod_triplet_to_sparse(t, k, &cm_.c);
    cholmod_free_triplet(&t, &cm_.c);
    const auto t0 = std::chrono::steady_clock::now();
    analyse(n, ordering);
    // Factorise without the explicit zeros: the factor holds only what the gas nodes fill
    // in and grows with every row-add, so early solves (mostly wet network) stay cheap.
    // The fill-reducing order is still that of the whole graph.
    // Each column is given room for its fill in the whole graph (the analysis's column
    // count, which bounds every gas region's): a row-add then writes in place, where a
    // packed factor moves every column it lengthens to the end of L and leaves the factor's
    // columns scattered in memory for the solves to walk.
    cm_.c.final_pack = 0;
    cm_.c.grow0 = 1.0;  // no slack beyond that bound, in L or in its columns
    cm_.c.grow2 = 0;
    cholmod_sparse* m0 = cholmod_copy_sparse(a_, &cm_.c);
    cholmod_drop(0.0, m0, &cm_.c);
    cholmod_factorize(m0, l_, &cm_.c);
    cholmod_free_sparse(&m0, &cm_.c);
    if (cm_.c.status != CHOLMOD_OK) throw Error("vapour system: CHOLMOD factorisation failed");
    stats_.ordering = ordering_name(l_->ordering == CHOLMOD_GIVEN && ordering ? ordering->method : l_->ordering);
    stats_.factorise_s = seconds_since(t0);
    const int* perm = static_cast<int*>(l_->Perm);
    iperm_.resize(n);
    for (std::int64_t i = 0; i < n; ++i) iperm_[perm[i]] = i;
    b_.assign(n, 0.0);
    x_.assign(n, 0.0);
    y_.assign(n, 0.0);
    work_.assign(n, 0.0);
    dirty_mark_.assign(n, 0);
    unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    for (std::int64_t i = 0; i < n; ++i)
      if (gas_[i]) gas_nodes_.push_back(i);
    plan_parallel_solve(n, threads > 0 ? static_cast<unsigned>(threads) : hw);
    if (skip_unread_) {
      init_read_set();
    } else {
      // the whole field: every gas node is read, but a subtree of wet nodes alone (most of
      // the tree early in a drying) has nothing to solve, since a wet node's column and row hold its diagonal alone
      for (std::int64_t i : gas_nodes_) fs_.need_for_good(iperm_[i]);
    }
  }
  ~RowAdd() override {
    cholmod_free_factor(&l_, &cm_.c);
    cholmod_free_sparse(&a_, &cm_.c);
  }

  SolverStats stats() const {
    SolverStats s = stats_;
    const int* nz = static_cast<const int*>(l_->nz);
    s.factor_nonzeros = 0;
    s.threads = fs_.threads();
    for (std::size_t j = 0; j < l_->n; ++j) s.factor_nonzeros += nz[j];
    return s;
  }

  void set_gas(std::int64_t k) override {
    if (gas_[k]) return;
    const auto t0 = std::chrono::steady_clock::now();
    ++stats_.updates;
    gas_nodes_.push_back(k);
    if (skip_unread_) update_read_set(k);
    else fs_.need_for_good(iperm_[k]);
    gas_[k] = 1;
    mark_dirty(k);
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e)
      if (gas_[gr_.adj[e]]) mark_dirty(gr_.adj[e]);
    update_rhs(k);
    if (!gr_.g_gas_wet.empty()) shorten_links_to(k);
    // column k of the new matrix, in the factor's permuted order
    std::vector<std::pair<int, double>> col;
    col.emplace_back(static_cast<int>(iperm_[k]), diagonal(gr_, gas_, k));
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e)
      if (gas_[gr_.adj[e]]) col.emplace_back(static_cast<int>(iperm_[gr_.adj[e]]), -gr_.g[e]);
    std::sort(col.begin(), col.end());
    cholmod_sparse* r = cholmod_allocate_sparse(gr_.n, 1, col.size(), 1, 1, 0, CHOLMOD_REAL, &cm_.c);
    auto* p = static_cast<int*>(r->p);
    auto* ri = static_cast<int*>(r->i);
    auto* rx = static_cast<double*>(r->x);
    p[0] = 0;
    p[1] = static_cast<int>(col.size());
    for (std::size_t q = 0; q < col.size(); ++q) {
      ri[q] = col[q].first;
      rx[q] = col[q].second;
    }
    cholmod_rowadd(iperm_[k], r, l_, &cm_.c);
    cholmod_free_sparse(&r, &cm_.c);
    if (cm_.c.status != CHOLMOD_OK) throw Error(fmt::format("vapour system: CHOLMOD row-add of node {} failed", k));
    stats_.update_s += seconds_since(t0);
  }

  void set_lookahead(Forecast forecast, int count) override {
    // the Schur complement below assumes links that do not change with the states (the
    // meniscus at the pore centre) and one Dirichlet value u* on every wet node (no Kelvin)
    if (!gr_.g_gas_wet.empty()) return;
    forecast_ = count > 0 ? std::move(forecast) : Forecast{};
    la_count_ = std::min(count, kMaxLookahead);
    la_width_ = la_count_ < 4 ? 4 : la_count_ < 8 ? 8 : 16;  // the residual and Z's columns
    la_open_ = false;
  }
  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    const auto t0 = std::chrono::steady_clock::now();
    ++stats_.solves;
    const std::int64_t n = gr_.n;
    const int* perm = static_cast<const int*>(l_->Perm);
    if (!rhs_ready_) {  // first solve: the right-hand side from scratch, then kept up to date
      u_star_ = wet_value(gas, u);
      wet_u_ = u;  // each wet node's own value (Kelvin, heat): what its row-adds take out of b
      u_bulk_ = u_bulk;
      build_rhs(gr_, gas, u_bulk, u, b_.data(), nullptr);
      full_due_ = true;
      rhs_ready_ = true;
    }
    // full solves at every 64th gas node: a run restored from a checkpoint (a fresh solver
    // of the same state) keeps the same cadence
    const auto gas_count = static_cast<std::int64_t>(gas_nodes_.size());
    if (gas_count / kFullEvery != gas_count_at_full_ / kFullEvery) full_due_ = true;
    if (full_due_) {
      // The whole field from the right-hand side: identity rows return u* exactly. Updates
      // in between add their round-off; this resets it, and a factor carried through
      // thousands of row-adds that has lost digits gets one step of iterative refinement.
      for (std::int64_t k = 0; k < n; ++k) y_[k] = b_[perm[k]];
      // the whole field may skip its wet subtrees here too: their backward solve would
      // return u* unchanged (the read set's skip, on the other hand, would leave values stale)
      fs_.solve(l_, y_.data(), nullptr, !skip_unread_);
      for (std::int64_t k = 0; k < n; ++k) {
        x_[perm[k]] = y_[k];
        y_[k] = 0.0;  // the updates expect y = 0 off their rows
      }
      if (relative_residual(gas_, x_) > 1e-13) refine_once(gas_, x_);
      full_due_ = false;
      gas_count_at_full_ = static_cast<std::int64_t>(gas_nodes_.size());
      std::copy(x_.begin(), x_.end(), u.begin());
      la_open_ = false;
    } else if (lookahead_hit()) {
      apply_lookahead(u);
    } else if (forecast_) {
      block_update(u);
    } else {
      // Only the rows of the nodes turned to gas since the last solve and of their gas
      // neighbours changed: x += A^-1 r with r = b - A x nonzero there alone.
      rows_.clear();
      for (std::int64_t i : dirty_) {
        if (!gas_[i]) continue;
        y_[iperm_[i]] = row_residual(i);
        rows_.push_back(iperm_[i]);
      }
      fs_.solve(l_, y_.data(), &rows_, true);  // unneeded (read set) or wet-only subtrees
      // the update is zero on wet nodes (identity columns): only the gas nodes change, in u too
      for (std::int64_t i : gas_nodes_) {
        double& yi = y_[iperm_[i]];
        x_[i] += yi;
        yi = 0.0;
        u[i] = x_[i];
      }
    }
    for (std::int64_t i : dirty_) dirty_mark_[i] = 0;
    dirty_.clear();
    stats_.solve_s += seconds_since(t0);
  }
  void invalidate_rhs() override {
    rhs_ready_ = false;
    la_open_ = false;
  }

 private:
  // The symbolic analysis of the whole graph's pattern: with the order of an earlier analysis
  // of it if there is one (as it was, postordered then: the same factor, bit for bit), else
  // nested dissection, whose order `ordering` then keeps.
  void analyse(std::int64_t n, GraphOrdering* ordering) {
    if (ordering && static_cast<std::int64_t>(ordering->perm.size()) == n) {
      cm_.c.nmethods = 1;
      cm_.c.method[0].ordering = CHOLMOD_GIVEN;
      cm_.c.postorder = ordering->postordered ? 0 : 1;
      l_ = cholmod_analyze_p(a_, ordering->perm.data(), nullptr, 0, &cm_.c);
      if (l_ && !ordering->postordered) {
        const double per_node = cm_.c.lnz / static_cast<double>(n);
        if (ordering->nd_entries_per_node > 0 && per_node > kMappedFillLimit * ordering->nd_entries_per_node) {
          cholmod_free_factor(&l_, &cm_.c);
          ordering->perm.clear();
        } else {
          keep(n, ordering, ordering->nd_entries_per_node);
        }
      }
    }
    if (!l_) {
      cm_.nested_dissection();
      l_ = cholmod_analyze(a_, &cm_.c);
      if (!l_ && cm_.c.status == CHOLMOD_NOT_INSTALLED) {
        cm_.default_ordering();
        l_ = cholmod_analyze(a_, &cm_.c);
      }
      if (l_ && ordering) keep(n, ordering, cm_.c.lnz / static_cast<double>(n));
    }
    if (!l_) throw Error("vapour system: CHOLMOD analysis failed (out of memory?)");
  }
  // the analysis's order, postordered, for the next solver of this pattern to reuse as is
  void keep(std::int64_t n, GraphOrdering* ordering, double nd_entries_per_node) {
    const int* p = static_cast<int*>(l_->Perm);
    ordering->perm.assign(p, p + n);
    if (l_->ordering != CHOLMOD_GIVEN) ordering->method = l_->ordering;
    ordering->postordered = true;
    ordering->nd_entries_per_node = nd_entries_per_node;
    ordering->entries_per_node = cm_.c.lnz / static_cast<double>(n);
  }

  // Lookahead (exact mode). A solve that starts a block also solves for Z = A^-1 W, one
  // column per pore forecast to turn to gas next (W: its links to the gas nodes), in one
  // pass over the factor for all columns. While the nodes turned to gas since are among the
  // forecast ones (the set Q), the field of the new gas region follows without a solve:
  // with d = x_Q - u*, the old gas nodes hold x = x0 + Z d, and Q's own rows give the small
  // symmetric system S d = r, S = D - G_QQ - W_Q' Z_Q (the Schur complement of the old gas
  // region), r = bulk (u_bulk - u*) + W_Q' (x0 - u*). It is exact to round-off: a wrong
  // forecast costs the next solve, not accuracy.
  bool lookahead_hit() const {
    if (!la_open_) return false;
    for (std::size_t i = la_start_; i < gas_nodes_.size(); ++i)
      if (std::find(la_p_.begin(), la_p_.end(), gas_nodes_[i]) == la_p_.end()) return false;
    return true;
  }
  void block_update(std::vector<double>& u) {
    ++stats_.lookahead_blocks;
    la_p_.clear();
    for (std::int64_t p : forecast_(la_count_))
      if (p >= 0 && p < gr_.n && !gas_[p] && static_cast<int>(la_p_.size()) < la_count_ &&
          std::find(la_p_.begin(), la_p_.end(), p) == la_p_.end())
        la_p_.push_back(p);
    const int width = la_width_;
    const std::size_t n = static_cast<std::size_t>(gr_.n);
    if (yk_.size() != n * static_cast<std::size_t>(width)) yk_.assign(n * static_cast<std::size_t>(width), 0.0);
    rows_.clear();
    for (std::int64_t i : dirty_) {
      if (!gas_[i]) continue;
      yk_[iperm_[i] * width] = row_residual(i);
      rows_.push_back(iperm_[i]);
    }
    for (std::size_t c = 0; c < la_p_.size(); ++c) {
      const std::int64_t p = la_p_[c];
      for (std::int64_t e = gr_.start[p]; e < gr_.start[p + 1]; ++e) {
        const std::int64_t i = gr_.adj[e];
        if (i == p || !gas_[i]) continue;
        yk_[iperm_[i] * width + 1 + static_cast<std::int64_t>(c)] += gr_.g[e];
        rows_.push_back(iperm_[i]);
      }
    }
    if (width == 4) fs_.solve_block<4>(l_, yk_.data(), rows_);
    else if (width == 8) fs_.solve_block<8>(l_, yk_.data(), rows_);
    else fs_.solve_block<16>(l_, yk_.data(), rows_);
    // The nodes whose values are read again (exact mode: the read set; it only loses nodes
    // while Q's gain theirs directly), compact with their x0 and Z rows.
    const std::size_t m = la_p_.size();
    if (la_index_.size() != n) la_index_.assign(n, -1);
    for (std::int64_t i : la_nodes_) la_index_[i] = -1;
    la_nodes_.clear();
    la_x0_.clear();
    la_z_.clear();
    for (std::int64_t i : gas_nodes_) {
      double* yi = &yk_[iperm_[i] * width];
      x_[i] += yi[0];
      u[i] = x_[i];
      if (skip_unread_ && !read_[i]) {
        std::fill(yi, yi + width, 0.0);
        continue;
      }
      la_index_[i] = static_cast<std::int64_t>(la_nodes_.size());
      la_nodes_.push_back(i);
      la_x0_.push_back(x_[i]);
      la_z_.insert(la_z_.end(), yi + 1, yi + 1 + m);
      std::fill(yi, yi + width, 0.0);  // the next block expects zeros (wet rows stay zero: identity)
    }
    // the parts of the small system that do not depend on which of the pores turn to gas
    la_s_.assign(m * m, 0.0);
    la_r_.assign(m, 0.0);
    for (std::size_t c = 0; c < m; ++c) {
      const std::int64_t p = la_p_[c];
      double d = gr_.bulk[p];
      la_r_[c] = gr_.bulk[p] * (u_bulk_ - u_star_);
      for (std::int64_t e = gr_.start[p]; e < gr_.start[p + 1]; ++e) {
        const std::int64_t i = gr_.adj[e];
        if (i == p) continue;
        d += gr_.g[e];
        if (gas_[i]) {
          const std::int64_t k = la_index_[i];  // next to wet p: read
          if (k < 0) throw Error(fmt::format("internal: gas node {} next to wet node {} is not read", i, p));
          la_r_[c] += gr_.g[e] * (la_x0_[k] - u_star_);
          for (std::size_t b = 0; b < m; ++b) la_s_[c * m + b] -= gr_.g[e] * la_z_[k * m + b];
        } else {
          const auto at = std::find(la_p_.begin(), la_p_.end(), i);
          if (at != la_p_.end()) la_s_[c * m + static_cast<std::size_t>(at - la_p_.begin())] -= gr_.g[e];
        }
      }
      la_s_[c * m + c] += d > 0 ? d : 1.0;  // as diagonal(): a node without links holds a unit row
    }
    la_start_ = gas_nodes_.size();
    la_open_ = true;
  }
  void apply_lookahead(std::vector<double>& u) {
    ++stats_.lookahead_hits;
    const std::size_t m = la_p_.size();
    std::vector<std::size_t> q;  // Q, as indices into the forecast
    for (std::size_t i = la_start_; i < gas_nodes_.size(); ++i)
      q.push_back(static_cast<std::size_t>(std::find(la_p_.begin(), la_p_.end(), gas_nodes_[i]) - la_p_.begin()));
    const auto nq = static_cast<Eigen::Index>(q.size());
    Eigen::MatrixXd s(nq, nq);
    Eigen::VectorXd r(nq);
    for (Eigen::Index a = 0; a < nq; ++a) {
      r[a] = la_r_[q[a]];
      for (Eigen::Index b = 0; b < nq; ++b) s(a, b) = la_s_[q[a] * m + q[b]];
    }
    const Eigen::VectorXd d = s.llt().solve(r);  // S is definite: a Schur complement of A
    for (std::size_t k = 0; k < la_nodes_.size(); ++k) {
      const double* z = &la_z_[k * m];
      double v = la_x0_[k];
      for (Eigen::Index a = 0; a < nq; ++a) v += z[q[a]] * d[a];
      x_[la_nodes_[k]] = v;
      u[la_nodes_[k]] = v;
    }
    for (Eigen::Index a = 0; a < nq; ++a) {
      const std::int64_t p = la_p_[q[a]];
      x_[p] = u_star_ + d[a];
      u[p] = x_[p];
    }
  }
  static double wet_value(const std::vector<std::uint8_t>& gas, const std::vector<double>& u) {
    for (std::size_t i = 0; i < gas.size(); ++i)
      if (!gas[i]) return u[i];
    return 0.0;
  }
  double relative_residual(const std::vector<std::uint8_t>& gas, const std::vector<double>& u) {
    residual(gr_, gas, u_bulk_, u, work_.data());
    double rmax = 0, bmax = 0;
    const double* b = b_.data();
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) {
        rmax = std::max(rmax, std::abs(work_[i]));
        bmax = std::max(bmax, std::abs(b[i]));
      }
    return bmax > 0 ? rmax / bmax : 0.0;
  }
  void refine_once(const std::vector<std::uint8_t>& gas, std::vector<double>& u) {
    residual(gr_, gas, u_bulk_, u, work_.data());
    const int* perm = static_cast<const int*>(l_->Perm);
    for (std::int64_t k = 0; k < gr_.n; ++k) y_[k] = work_[perm[k]];
    fs_.solve(l_, y_.data(), nullptr);
    for (std::int64_t k = 0; k < gr_.n; ++k) {
      if (gas[perm[k]]) u[perm[k]] += y_[k];
      y_[k] = 0.0;
    }
  }
  // b_i - (A x)_i of gas node i
  double row_residual(std::int64_t i) const {
    double s = b_[i] - diagonal(gr_, gas_, i) * x_[i];
    for (std::int64_t e = gr_.start[i]; e < gr_.start[i + 1]; ++e)
      if (gas_[gr_.adj[e]]) s += gr_.g[e] * x_[gr_.adj[e]];
    return s;
  }
  // The elimination tree of the whole graph in the factor's order (Liu's algorithm with
  // path compression) and the symbolic column counts plan the two-thread backward solve.
  void plan_parallel_solve(std::int64_t n, unsigned threads) {
    const int* perm = static_cast<const int*>(l_->Perm);
    std::vector<std::int64_t> parent(n, -1), ancestor(n, -1);
    for (std::int64_t i = 0; i < n; ++i) {
      const std::int64_t v = perm[i];
      for (std::int64_t e = gr_.start[v]; e < gr_.start[v + 1]; ++e) {
        std::int64_t r = iperm_[gr_.adj[e]];
        if (r >= i) continue;
        while (ancestor[r] >= 0 && ancestor[r] != i) {
          const std::int64_t next = ancestor[r];
          ancestor[r] = i;
          r = next;
        }
        if (ancestor[r] < 0) {
          ancestor[r] = i;
          parent[r] = i;
        }
      }
    }
    std::vector<double> weight(n, 1.0);
    if (l_->ColCount) {
      const int* cc = static_cast<const int*>(l_->ColCount);
      for (std::int64_t j = 0; j < n; ++j) weight[j] = cc[j];
    }
    fs_.plan(parent, weight, threads);
  }
  // The gas nodes whose values are read again: R1, those with a wet neighbour (the rates
  // and the residual of the row of a pore that empties), and R2, the gas neighbours of R1
  // nodes (the residuals of R1 rows that change). Wet nodes only ever turn to gas, so a gas
  // node outside both never re-enters: an update's backward solve skips the subtrees of
  // such nodes alone (late in a drying most of the dry region), and their values are
  // exact again only after a full solve.
  void init_read_set() {
    const std::int64_t n = gr_.n;
    wet_links_.assign(n, 0);
    r1_links_.assign(n, 0);
    read_.assign(n, 0);
    for (std::int64_t i = 0; i < n; ++i)
      for (std::int64_t e = gr_.start[i]; e < gr_.start[i + 1]; ++e)
        if (!gas_[gr_.adj[e]] && gr_.adj[e] != i) ++wet_links_[i];
    for (std::int64_t i = 0; i < n; ++i) {
      if (!gas_[i]) continue;
      for (std::int64_t e = gr_.start[i]; e < gr_.start[i + 1]; ++e) {
        const std::int64_t j = gr_.adj[e];
        if (j != i && gas_[j] && wet_links_[j] > 0) ++r1_links_[i];
      }
      reassess(i);
    }
  }
  void reassess(std::int64_t i) {
    const bool now = gas_[i] && (wet_links_[i] > 0 || r1_links_[i] > 0);
    if (now == static_cast<bool>(read_[i])) return;
    read_[i] = now;
    fs_.need(iperm_[i], now ? 1 : -1);
  }
  // node k turns to gas (called before gas_[k] is set)
  void update_read_set(std::int64_t k) {
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e) {
      const std::int64_t j = gr_.adj[e];
      if (j == k) continue;
      if (--wet_links_[j] == 0 && gas_[j])  // j leaves R1: its gas neighbours lose a link to R1
        for (std::int64_t f = gr_.start[j]; f < gr_.start[j + 1]; ++f) {
          const std::int64_t m = gr_.adj[f];
          if (m != j && gas_[m]) {
            --r1_links_[m];
            reassess(m);
          }
        }
      reassess(j);
    }
    gas_[k] = 1;
    r1_links_[k] = 0;
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e) {
      const std::int64_t j = gr_.adj[e];
      if (j == k || !gas_[j]) continue;
      if (wet_links_[j] > 0) ++r1_links_[k];
      if (wet_links_[k] > 0) {
        ++r1_links_[j];
        reassess(j);
      }
    }
    reassess(k);
  }
  void mark_dirty(std::int64_t i) {
    if (!dirty_mark_[i]) {
      dirty_mark_[i] = 1;
      dirty_.push_back(i);
    }
  }
  // the edge from j to k (k a neighbour of j)
  std::int64_t edge(std::int64_t j, std::int64_t k) const {
    for (std::int64_t e = gr_.start[j]; e < gr_.start[j + 1]; ++e)
      if (gr_.adj[e] == k) return e;
    throw Error(fmt::format("internal: vapour graph node {} does not list its neighbour {}", j, k));
  }
  // node k turned to gas: its row of the right-hand side, and its gas neighbours lose it
  // as a Dirichlet neighbour (at the wet values the right-hand side was built with: one u*,
  // or each meniscus' own with Kelvin or held temperatures)
  void update_rhs(std::int64_t k) {
    if (!rhs_ready_) return;
    double* b = b_.data();
    double bk = gr_.bulk[k] * u_bulk_;
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e) {
      std::int64_t j = gr_.adj[e];
      if (gas_[j])
        b[j] -= (gr_.g_gas_wet.empty() ? gr_.g[e] : gr_.to_wet(edge(j, k))) * wet_u_[k];
      else
        bk += gr_.to_wet(e) * wet_u_[j];
    }
    b[k] = bk;
  }
  // Meniscus in the throat: a gas neighbour j of k had the short link to k's meniscus in its
  // diagonal and has the full one to k's centre now; the change of j's diagonal is a rank-one
  // downdate of the factor (CHOLMOD's updown, rows in the factor's order), made before k's
  // row is added. The matrix stays diagonally dominant in between: definite.
  void shorten_links_to(std::int64_t k) {
    std::vector<std::pair<int, double>> down, up;
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e) {
      const std::int64_t j = gr_.adj[e];
      if (!gas_[j] || j == k) continue;
      const std::int64_t f = edge(j, k);
      const double change = gr_.g[f] - gr_.to_wet(f);
      if (change < 0) down.emplace_back(static_cast<int>(iperm_[j]), std::sqrt(-change));
      else if (change > 0) up.emplace_back(static_cast<int>(iperm_[j]), std::sqrt(change));
    }
    for (auto* part : {&down, &up}) {
      if (part->empty()) continue;
      std::sort(part->begin(), part->end());
      const std::size_t m = part->size();
      cholmod_sparse* c = cholmod_allocate_sparse(gr_.n, m, m, 1, 1, 0, CHOLMOD_REAL, &cm_.c);
      auto* p = static_cast<int*>(c->p);
      auto* ci = static_cast<int*>(c->i);
      auto* cx = static_cast<double*>(c->x);
      for (std::size_t q = 0; q < m; ++q) {
        p[q] = static_cast<int>(q);
        ci[q] = (*part)[q].first;
        cx[q] = (*part)[q].second;
      }
      p[m] = static_cast<int>(m);
      cholmod_updown(part == &up ? 1 : 0, c, l_, &cm_.c);
      cholmod_free_sparse(&c, &cm_.c);
      if (cm_.c.status != CHOLMOD_OK)
        throw Error(fmt::format("vapour system: CHOLMOD update of the links to node {} failed", k));
    }
  }

  static constexpr int kFullEvery = 64;  // gas nodes between solves from the whole right-hand side
  static constexpr int kMaxLookahead = 15;  // the widest block solve holds 16 columns
  SolverStats stats_;
  FactorSolve fs_;
  bool rhs_ready_ = false;
  bool full_due_ = true;
  Forecast forecast_;
  int la_count_ = 0, la_width_ = 4;
  bool la_open_ = false;
  std::size_t la_start_ = 0;
  std::vector<std::int64_t> la_p_;
  std::vector<double> yk_;  // a block's right-hand sides and solutions, factor order, row-major
  std::vector<std::int64_t> la_nodes_, la_index_;  // the block's read nodes; node -> their index (-1)
  std::vector<double> la_x0_, la_z_, la_s_, la_r_;  // x0 and Z on them (row-major); S and r over the forecast
  std::vector<std::int64_t> gas_nodes_;  // in the order they turned to gas
  bool skip_unread_ = false;
  std::vector<std::int32_t> wet_links_, r1_links_;  // per node: wet neighbours, gas neighbours in R1
  std::vector<std::uint8_t> read_;                  // gas node in R1 or R2
  std::int64_t gas_count_at_full_ = 0;   // gas nodes at the last full solve
  double u_star_ = 0, u_bulk_ = 0;
  std::vector<double> wet_u_;  // per node: the Dirichlet values b was built with
  std::vector<double> work_, b_, x_, y_;  // b, x in the graph's order; y in the factor's
  std::vector<std::int64_t> dirty_, rows_;
  std::vector<std::uint8_t> dirty_mark_;

  const VapourGraph& gr_;
  std::vector<std::uint8_t> gas_;
  Common cm_{true};
  cholmod_sparse* a_ = nullptr;
  cholmod_factor* l_ = nullptr;
  std::vector<std::int64_t> iperm_;
};

// The same graph with conductances divided by their mean: Laplacian rows of order one next
// to the identity rows of the wet nodes (the solution u does not change).
VapourGraph scaled(const VapourGraph& g) {
  VapourGraph s = g;
  double mean = 0;
  for (double v : g.g) mean += v;
  mean = g.g.empty() ? 1.0 : mean / g.g.size();
  if (!(mean > 0)) mean = 1.0;
  for (auto* a : {&s.g, &s.bulk, &s.g_gas_wet, &s.g_wet_gas, &s.bulk_wet})
    for (double& v : *a) v /= mean;
  return s;
}

template <class Solver>
class Owning : public VapourSolver {
 public:
  template <class... Extra>
  Owning(const VapourGraph& g, const std::vector<std::uint8_t>& gas, Extra... extra)
      : graph_(scaled(g)), solver_(graph_, gas, extra...) {}
  void set_gas(std::int64_t k) override { solver_.set_gas(k); }
  void invalidate_rhs() override { solver_.invalidate_rhs(); }
  void set_lookahead(Forecast forecast, int count) override { solver_.set_lookahead(std::move(forecast), count); }
  SolverStats stats() const override { return solver_.stats(); }
  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    solver_.solve(gas, u_bulk, u);
  }

 private:
  VapourGraph graph_;
  Solver solver_;
};

}  // namespace

std::unique_ptr<VapourSolver> make_reference_solver(const VapourGraph& g, const std::vector<std::uint8_t>& gas) {
  return std::make_unique<Owning<Reference>>(g, gas);
}
std::unique_ptr<VapourSolver> make_rowadd_solver(const VapourGraph& g, const std::vector<std::uint8_t>& gas,
                                                 int threads, bool whole_field, GraphOrdering* ordering) {
  return std::make_unique<Owning<RowAdd>>(g, gas, threads, !whole_field, ordering);
}

}  // namespace poredry::drying

namespace poredry::drying {

void local_solve(const VapourGraph& graph, const std::vector<std::uint8_t>& gas, double u_bulk,
                 const std::vector<std::int64_t>& changed, int hops, std::vector<std::int64_t>& local_index,
                 std::vector<double>& u, std::vector<std::int64_t>* solved, double* held_flux) {
  if (local_index.size() != static_cast<std::size_t>(graph.n)) local_index.assign(graph.n, -1);
  std::vector<std::int64_t> nodes, frontier;
  for (auto p : changed)
    if (gas[p] && local_index[p] < 0) {
      local_index[p] = static_cast<std::int64_t>(nodes.size());
      nodes.push_back(p);
      frontier.push_back(p);
    }
  for (int h = 0; h < hops && !frontier.empty(); ++h) {
    std::vector<std::int64_t> next;
    for (auto i : frontier)
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const std::int64_t j = graph.adj[e];
        if (gas[j] && local_index[j] < 0) {
          local_index[j] = static_cast<std::int64_t>(nodes.size());
          nodes.push_back(j);
          next.push_back(j);
        }
      }
    frontier.swap(next);
  }
  const std::int64_t k = static_cast<std::int64_t>(nodes.size());
  // the ring is held at its values: the change of an emptied pore, which decays only like
  // 1/r in 3-D, is cut off there until the next full solve (measured in
  // benchmarks/tradeoff.py; a ring that follows the inner change by the 1/r ratio was tried
  // and is less accurate)
  std::vector<Eigen::Triplet<double>> t;
  Eigen::VectorXd b = Eigen::VectorXd::Zero(k);
  for (std::int64_t r = 0; r < k; ++r) {
    const std::int64_t i = nodes[r];
    double diag = graph.bulk[i];
    b[r] += graph.bulk[i] * u_bulk;
    for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
      const std::int64_t j = graph.adj[e];
      if (local_index[j] >= 0) {
        diag += graph.g[e];
        t.emplace_back(r, local_index[j], -graph.g[e]);
      } else {  // held: wet (u*), or gas outside the neighbourhood
        const double g = gas[j] ? graph.g[e] : graph.to_wet(e);
        diag += g;
        b[r] += g * u[j];
      }
    }
    t.emplace_back(r, r, diag);
  }
  Eigen::SparseMatrix<double> a(k, k);
  a.setFromTriplets(t.begin(), t.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
  if (ldlt.info() != Eigen::Success) throw Error("vapour system: the local factorisation failed");
  Eigen::VectorXd x = ldlt.solve(b);
  if (held_flux) {
    // the change of the flux into the held gas ring: where the true change would spread on
    double f = 0;
    for (std::int64_t r = 0; r < k; ++r) {
      const std::int64_t i = nodes[r];
      for (std::int64_t e = graph.start[i]; e < graph.start[i + 1]; ++e) {
        const std::int64_t j = graph.adj[e];
        if (local_index[j] < 0 && gas[j]) f += graph.g[e] * (x[r] - u[i]);
      }
    }
    *held_flux = f;
  }
  for (std::int64_t r = 0; r < k; ++r) {
    u[nodes[r]] = x[r];
    local_index[nodes[r]] = -1;
  }
  if (solved) solved->swap(nodes);
}

}  // namespace poredry::drying
