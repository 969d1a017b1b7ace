#include "liquid_factor.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry::drying {
namespace {
// below this many pores a cluster's factor is made afresh at every step (it costs less than
// the bookkeeping of keeping it); above, up to kKept factors are kept
constexpr std::size_t kKeepFrom = 256;
constexpr std::size_t kKept = 4;
// a kept factor is made afresh after this many updates (the round-off of row deletions and
// downdates grows with their number) or when a step removes more than a quarter of its rows
constexpr std::int64_t kRefreshAfter = 1000;
}  // namespace

LiquidFactors::LiquidFactors(const LiquidLinks& links, std::int64_t n_pores, bool keep)
    : links_(links), n_pores_(n_pores), keep_(keep) {
  cholmod_start(&cm_);
  cm_.supernodal = CHOLMOD_SIMPLICIAL;  // rowadd, rowdel and updown work on simplicial LDL'
  cm_.final_ll = 0;
  cm_.nmethods = 1;
  cm_.method[0].ordering = CHOLMOD_AMD;
  cm_.print = 0;
  // every column keeps the room its analysis gave it: a row addition writes in place
  cm_.final_pack = 0;
  cm_.grow0 = 1.0;
  cm_.grow2 = 0;
}

LiquidFactors::~LiquidFactors() {
  for (Entry& e : kept_) release(e);
  release(scratch_);
  cholmod_finish(&cm_);
}

void LiquidFactors::release(Entry& e) {
  if (e.factor) cholmod_free_factor(&e.factor, &cm_);
}

void LiquidFactors::prepare(std::int64_t c, const std::vector<std::int64_t>& members, bool keep) {
  members_ = &members;
  ++clock_;
  if (!keep_ || !keep || members.size() < kKeepFrom) {
    make(scratch_, c, members);
    current_ = &scratch_;
    return;
  }
  auto it = std::find_if(kept_.begin(), kept_.end(), [&](const Entry& e) { return e.cluster == c; });
  if (it != kept_.end() && update(*it, members)) {
    ++updated_;
  } else {
    if (it == kept_.end()) {
      if (kept_.size() < kKept) it = kept_.emplace(kept_.end());
      else it = std::min_element(kept_.begin(), kept_.end(),
                                 [](const Entry& a, const Entry& b) { return a.last_use < b.last_use; });
    }
    make(*it, c, members);
    ++fresh_;
  }
  it->last_use = clock_;
  current_ = &*it;
}

// The factor of members held at members[0], on the pattern of every link among the members
// (the held row's as explicit zeros, dropped before the numbers): the order a later row
// addition of the held pore fills least.
void LiquidFactors::make(Entry& e, std::int64_t c, const std::vector<std::int64_t>& members) {
  release(e);
  if (e.row.empty()) e.row.assign(static_cast<std::size_t>(n_pores_), -1);
  for (std::int64_t p : e.pores) e.row[p] = -1;
  e.cluster = c;
  e.pores = members;
  e.steps = 0;
  const std::size_t m = members.size();
  for (std::size_t r = 0; r < m; ++r) e.row[members[r]] = static_cast<int>(r);
  e.unknown.assign(m, 1);
  e.unknown[0] = 0;
  e.member.assign(m, 1);
  std::size_t nnz = m;
  for (std::int64_t x : members) nnz += static_cast<std::size_t>(links_.start[x + 1] - links_.start[x]);
  cholmod_triplet* t = cholmod_allocate_triplet(m, m, nnz, -1, CHOLMOD_REAL, &cm_);
  auto* ti = static_cast<int*>(t->i);
  auto* tj = static_cast<int*>(t->j);
  auto* tx = static_cast<double*>(t->x);
  std::size_t k = 0;
  for (std::size_t r = 0; r < m; ++r) {
    const std::int64_t x = members[r];
    double diag = 0;
    for (std::int64_t l = links_.start[x]; l < links_.start[x + 1]; ++l) {
      const int s = e.row[links_.adj[l]];
      if (s < 0) continue;
      diag += links_.conductance[l];
      if (s < static_cast<int>(r)) {
        ti[k] = static_cast<int>(r), tj[k] = s;
        tx[k++] = e.unknown[r] && e.unknown[s] ? -links_.conductance[l] : 0.0;
      }
    }
    ti[k] = tj[k] = static_cast<int>(r);
    tx[k++] = e.unknown[r] ? diag : 1.0;
  }
  t->nnz = k;
  cholmod_sparse* a = cholmod_triplet_to_sparse(t, k, &cm_);
  cholmod_free_triplet(&t, &cm_);
  e.factor = cholmod_analyze(a, &cm_);
  if (!e.factor) {
    cholmod_free_sparse(&a, &cm_);
    throw Error(fmt::format("the liquid flow in a cluster of {} pores could not be analysed ([physics] viscosity)", m));
  }
  cholmod_drop(0.0, a, &cm_);
  cholmod_factorize(a, e.factor, &cm_);
  cholmod_free_sparse(&a, &cm_);
  if (cm_.status != CHOLMOD_OK)
    throw Error(fmt::format("the liquid flow in a cluster of {} pores could not be factorised ([physics] viscosity)", m));
  const int* perm = static_cast<const int*>(e.factor->Perm);
  e.iperm.assign(m, 0);
  for (std::size_t r = 0; r < m; ++r) e.iperm[perm[r]] = static_cast<int>(r);
}

cholmod_sparse* LiquidFactors::column(const std::vector<std::pair<int, double>>& entries, std::size_t n) {
  cholmod_sparse* s = cholmod_allocate_sparse(n, 1, entries.size(), 1, 1, 0, CHOLMOD_REAL, &cm_);
  auto* p = static_cast<int*>(s->p);
  auto* si = static_cast<int*>(s->i);
  auto* sx = static_cast<double*>(s->x);
  p[0] = 0;
  p[1] = static_cast<int>(entries.size());
  for (std::size_t q = 0; q < entries.size(); ++q) si[q] = entries[q].first, sx[q] = entries[q].second;
  return s;
}

// From the factor of the cluster as it was to the factor of `members` (a subset of it) held
// at members[0]: the rows of lost pores and of the new held pore deleted, the diagonals of the
// remaining unknowns lowered by their links to lost pores (one downdate), the old held pore's
// row added with its links to the members now. Each intermediate matrix has every piece held
// by the new or the old held pore: positive definite throughout.
bool LiquidFactors::update(Entry& e, const std::vector<std::int64_t>& members) {
  const std::size_t m = e.pores.size();
  if (e.steps >= kRefreshAfter) return false;
  mark_.assign(m, 0);
  for (std::int64_t x : members) {
    const int r = e.row[x];
    if (r < 0 || !e.member[r]) return false;
    mark_[r] = 1;
  }
  std::vector<int> lost;
  int held_old = -1;
  for (std::size_t r = 0; r < m; ++r) {
    if (e.member[r] && !mark_[r]) lost.push_back(static_cast<int>(r));
    if (e.member[r] && !e.unknown[r]) held_old = static_cast<int>(r);
  }
  if (4 * lost.size() > m) return false;
  const int held = e.row[members[0]];
  std::vector<int> deleted = lost;
  deleted.push_back(held);
  for (int r : deleted)
    if (e.unknown[r]) {
      cholmod_rowdel(e.iperm[r], nullptr, e.factor, &cm_);
      check(members.size(), "row deletion");
      e.unknown[r] = 0;
    }
  downdate_links_to(e, lost, members.size());
  if (held_old >= 0 && held_old != held && mark_[held_old]) add_row(e, held_old, members.size());
  ++e.steps;
  return true;
}

void LiquidFactors::check(std::size_t pores, const char* what) const {
  if (cm_.status != CHOLMOD_OK)
    throw Error(fmt::format("the liquid flow in a cluster of {} pores: CHOLMOD {} failed ([physics] viscosity)",
                            pores, what));
}

// the remaining unknowns' diagonals lose their links to the lost rows
void LiquidFactors::downdate_links_to(Entry& e, const std::vector<int>& lost, std::size_t pores) {
  const std::size_t m = e.pores.size();
  std::vector<double> lower(m, 0.0);
  for (int r : lost) {
    const std::int64_t x = e.pores[r];
    for (std::int64_t l = links_.start[x]; l < links_.start[x + 1]; ++l) {
      const int s = e.row[links_.adj[l]];
      if (s >= 0 && mark_[s] && e.unknown[s]) lower[s] += links_.conductance[l];
    }
    e.member[r] = 0;
  }
  std::vector<std::pair<int, double>> down;
  for (std::size_t s = 0; s < m; ++s)
    if (lower[s] > 0) down.emplace_back(e.iperm[s], std::sqrt(lower[s]));
  if (down.empty()) return;
  std::sort(down.begin(), down.end());
  const std::size_t k = down.size();
  cholmod_sparse* cmat = cholmod_allocate_sparse(m, k, k, 1, 1, 0, CHOLMOD_REAL, &cm_);
  auto* p = static_cast<int*>(cmat->p);
  auto* ci = static_cast<int*>(cmat->i);
  auto* cx = static_cast<double*>(cmat->x);
  for (std::size_t q = 0; q < k; ++q) p[q] = static_cast<int>(q), ci[q] = down[q].first, cx[q] = down[q].second;
  p[k] = static_cast<int>(k);
  cholmod_updown(0, cmat, e.factor, &cm_);
  cholmod_free_sparse(&cmat, &cm_);
  check(pores, "downdate");
}

// row r (an identity row of a member) becomes its Laplacian row over the members now
void LiquidFactors::add_row(Entry& e, int r, std::size_t pores) {
  const std::int64_t x = e.pores[r];
  std::vector<std::pair<int, double>> col;
  double diag = 0;
  for (std::int64_t l = links_.start[x]; l < links_.start[x + 1]; ++l) {
    const int s = e.row[links_.adj[l]];
    if (s < 0 || !mark_[s]) continue;
    diag += links_.conductance[l];
    if (e.unknown[s]) col.emplace_back(e.iperm[s], -links_.conductance[l]);
  }
  col.emplace_back(e.iperm[r], diag);
  std::sort(col.begin(), col.end());
  cholmod_sparse* c = column(col, e.pores.size());
  cholmod_rowadd(e.iperm[r], c, e.factor, &cm_);
  cholmod_free_sparse(&c, &cm_);
  check(pores, "row addition");
  e.unknown[r] = 1;
}

Eigen::VectorXd LiquidFactors::solve(const Eigen::VectorXd& rhs) {
  const Entry& e = *current_;
  const std::vector<std::int64_t>& members = *members_;
  const std::size_t m = e.pores.size();
  cholmod_dense* b = cholmod_zeros(m, 1, CHOLMOD_REAL, &cm_);
  auto* bx = static_cast<double*>(b->x);
  for (std::size_t k = 1; k < members.size(); ++k) bx[e.row[members[k]]] = rhs[static_cast<Eigen::Index>(k - 1)];
  cholmod_dense* x = cholmod_solve(CHOLMOD_A, e.factor, b, &cm_);
  cholmod_free_dense(&b, &cm_);
  Eigen::VectorXd out(static_cast<Eigen::Index>(members.size() - 1));
  if (!x) {
    out.setConstant(std::nan(""));
    return out;
  }
  const auto* xx = static_cast<const double*>(x->x);
  for (std::size_t k = 1; k < members.size(); ++k) out[static_cast<Eigen::Index>(k - 1)] = xx[e.row[members[k]]];
  cholmod_free_dense(&x, &cm_);
  return out;
}

}  // namespace poredry::drying
