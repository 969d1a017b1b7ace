#include "vapour_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cholmod.h>

#include <Eigen/Sparse>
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
  ~Common() { cholmod_finish(&c); }
};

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

class RowAdd : public VapourSolver {
 public:
  RowAdd(const VapourGraph& gr, const std::vector<std::uint8_t>& gas) : gr_(gr), gas_(gas) {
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
    l_ = cholmod_analyze(a_, &cm_.c);
    // Factorise without the explicit zeros: the factor holds only what the gas nodes fill
    // in and grows with every row-add, so early solves (mostly wet network) stay cheap.
    // The fill-reducing order is still that of the whole graph.
    cholmod_sparse* m0 = cholmod_copy_sparse(a_, &cm_.c);
    cholmod_drop(0.0, m0, &cm_.c);
    cholmod_factorize(m0, l_, &cm_.c);
    cholmod_free_sparse(&m0, &cm_.c);
    if (cm_.c.status != CHOLMOD_OK) throw Error("vapour system: CHOLMOD factorisation failed");
    const int* perm = static_cast<int*>(l_->Perm);
    iperm_.resize(n);
    for (std::int64_t i = 0; i < n; ++i) iperm_[perm[i]] = i;
    b_ = cholmod_zeros(n, 1, CHOLMOD_REAL, &cm_.c);
    work_.assign(n, 0.0);
  }
  ~RowAdd() override {
    cholmod_free_dense(&x_, &cm_.c);
    cholmod_free_dense(&y_, &cm_.c);
    cholmod_free_dense(&e_, &cm_.c);
    cholmod_free_dense(&b_, &cm_.c);
    cholmod_free_factor(&l_, &cm_.c);
    cholmod_free_sparse(&a_, &cm_.c);
  }

  void set_gas(std::int64_t k) override {
    if (gas_[k]) return;
    gas_[k] = 1;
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
  }

  void solve(const std::vector<std::uint8_t>& gas, double u_bulk, std::vector<double>& u) override {
    if (!rhs_ready_) {  // first solve: the right-hand side from scratch, then kept up to date
      u_star_ = wet_value(gas, u);
      u_bulk_ = u_bulk;
      build_rhs(gr_, gas, u_bulk, u, static_cast<double*>(b_->x), nullptr);
      rhs_ready_ = true;
    }
    cholmod_solve2(CHOLMOD_A, l_, b_, nullptr, &x_, nullptr, &y_, &e_, &cm_.c);
    if (cm_.c.status != CHOLMOD_OK) throw Error("vapour system: CHOLMOD solve failed");
    // identity rows return their right-hand side (u*) exactly: x is the whole field
    std::copy_n(static_cast<const double*>(x_->x), gr_.n, u.begin());
    // A factor carried through thousands of row-adds can lose digits: every 64 solves the
    // residual is computed from the graph itself; once it exceeds 1e-13 of the right-hand
    // side, every later solve gets one step of iterative refinement.
    if (refine_always_ || ++solves_ % 64 == 0) {
      if (!refine_always_ && relative_residual(gas, u) > 1e-13) refine_always_ = true;
      if (refine_always_) refine_once(gas, u);
    }
  }
  std::int64_t solves_ = 0;
  bool refine_always_ = false;
  void invalidate_rhs() { rhs_ready_ = false; }

 private:
  static double wet_value(const std::vector<std::uint8_t>& gas, const std::vector<double>& u) {
    for (std::size_t i = 0; i < gas.size(); ++i)
      if (!gas[i]) return u[i];
    return 0.0;
  }
  double relative_residual(const std::vector<std::uint8_t>& gas, const std::vector<double>& u) {
    residual(gr_, gas, u_bulk_, u, work_.data());
    double rmax = 0, bmax = 0;
    const double* b = static_cast<const double*>(b_->x);
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) {
        rmax = std::max(rmax, std::abs(work_[i]));
        bmax = std::max(bmax, std::abs(b[i]));
      }
    return bmax > 0 ? rmax / bmax : 0.0;
  }
  void refine_once(const std::vector<std::uint8_t>& gas, std::vector<double>& u) {
    residual(gr_, gas, u_bulk_, u, work_.data());
    cholmod_dense* r = cholmod_zeros(gr_.n, 1, CHOLMOD_REAL, &cm_.c);
    std::copy(work_.begin(), work_.end(), static_cast<double*>(r->x));
    cholmod_dense* dx = cholmod_solve(CHOLMOD_A, l_, r, &cm_.c);
    const double* dv = static_cast<double*>(dx->x);
    for (std::int64_t i = 0; i < gr_.n; ++i)
      if (gas[i]) u[i] += dv[i];
    cholmod_free_dense(&dx, &cm_.c);
    cholmod_free_dense(&r, &cm_.c);
  }
  // the edge from j to k (k a neighbour of j)
  std::int64_t edge(std::int64_t j, std::int64_t k) const {
    for (std::int64_t e = gr_.start[j]; e < gr_.start[j + 1]; ++e)
      if (gr_.adj[e] == k) return e;
    throw Error(fmt::format("internal: vapour graph node {} does not list its neighbour {}", j, k));
  }
  // node k turned to gas: its row of the right-hand side, and its gas neighbours lose it
  // as a Dirichlet neighbour
  void update_rhs(std::int64_t k) {
    if (!rhs_ready_) return;
    double* b = static_cast<double*>(b_->x);
    double bk = gr_.bulk[k] * u_bulk_;
    for (std::int64_t e = gr_.start[k]; e < gr_.start[k + 1]; ++e) {
      std::int64_t j = gr_.adj[e];
      if (gas_[j])
        b[j] -= (gr_.g_gas_wet.empty() ? gr_.g[e] : gr_.to_wet(edge(j, k))) * u_star_;
      else
        bk += gr_.to_wet(e) * u_star_;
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

  bool rhs_ready_ = false;
  double u_star_ = 0, u_bulk_ = 0;
  cholmod_dense *x_ = nullptr, *y_ = nullptr, *e_ = nullptr;
  std::vector<double> work_;

  const VapourGraph& gr_;
  std::vector<std::uint8_t> gas_;
  Common cm_{true};
  cholmod_sparse* a_ = nullptr;
  cholmod_factor* l_ = nullptr;
  cholmod_dense* b_ = nullptr;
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
  Owning(const VapourGraph& g, const std::vector<std::uint8_t>& gas) : graph_(scaled(g)), solver_(graph_, gas) {}
  void set_gas(std::int64_t k) override { solver_.set_gas(k); }
  void invalidate_rhs() override { solver_.invalidate_rhs(); }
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
std::unique_ptr<VapourSolver> make_rowadd_solver(const VapourGraph& g, const std::vector<std::uint8_t>& gas) {
  return std::make_unique<Owning<RowAdd>>(g, gas);
}

}  // namespace poredry::drying

namespace poredry::drying {

void local_solve(const VapourGraph& graph, const std::vector<std::uint8_t>& gas, double u_bulk,
                 const std::vector<std::int64_t>& changed, int hops, std::vector<std::int64_t>& local_index,
                 std::vector<double>& u) {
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
  for (std::int64_t r = 0; r < k; ++r) {
    u[nodes[r]] = x[r];
    local_index[nodes[r]] = -1;
  }
}

}  // namespace poredry::drying
