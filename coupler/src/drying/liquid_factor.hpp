#pragma once
// The factor of a liquid cluster's flow network (docs/theory.md §5.5), kept from one drainage
// step to the next. Between two steps a cluster loses the pores that emptied (and any piece
// split off) and is held at another entry pore: row deletions, one row addition and a
// downdate of the diagonals that lost a link (CHOLMOD's rowdel, rowadd and updown on a
// simplicial LDL'), where a new factor of a large cluster costs many times more.
#include <cstdint>
#include <vector>

#include <Eigen/Dense>
#include <cholmod.h>

#include "clusters.hpp"

namespace poredry::drying {

class LiquidFactors {
 public:
  // keep = false: every factor made afresh (the tests' comparison)
  LiquidFactors(const LiquidLinks& links, std::int64_t n_pores, bool keep = true);
  ~LiquidFactors();
  LiquidFactors(const LiquidFactors&) = delete;
  LiquidFactors& operator=(const LiquidFactors&) = delete;

  // The flow network of cluster c (the pores labelled c): members[0] held, the others
  // unknown; every link to a member counts in a member's diagonal. keep = false: a new
  // factor that leaves the kept ones as they are (a solve outside the drying's steps)
  void prepare(std::int64_t c, const std::vector<std::int64_t>& members, bool keep = true);
  // x = A^-1 rhs, both over members 1..n-1 in the order of prepare's members
  Eigen::VectorXd solve(const Eigen::VectorXd& rhs);
  // factors made afresh, and steps that updated a kept one
  std::int64_t fresh() const { return fresh_; }
  std::int64_t updated() const { return updated_; }

 private:
  struct Entry {
    std::int64_t cluster = -1;
    std::vector<std::int64_t> pores;    // the factor's rows
    std::vector<int> row;               // per pore: its row, -1 for none
    std::vector<std::uint8_t> unknown;  // per row: a Laplacian row (1) or an identity row (0)
    std::vector<std::uint8_t> member;   // per row: in the cluster the factor is of
    std::vector<int> iperm;             // row -> position in the factor's order
    cholmod_factor* factor = nullptr;
    std::int64_t steps = 0, last_use = 0;
  };
  void make(Entry& e, std::int64_t c, const std::vector<std::int64_t>& members);
  bool update(Entry& e, const std::vector<std::int64_t>& members);
  void release(Entry& e);
  void downdate_links_to(Entry& e, const std::vector<int>& lost, std::size_t pores);
  void add_row(Entry& e, int r, std::size_t pores);
  void check(std::size_t pores, const char* what) const;
  cholmod_sparse* column(const std::vector<std::pair<int, double>>& entries, std::size_t n);

  const LiquidLinks& links_;
  const std::int64_t n_pores_;
  const bool keep_;
  cholmod_common cm_;
  std::vector<Entry> kept_;  // factors of large clusters, least recently used replaced
  Entry scratch_;            // a small cluster's factor, made at every step
  Entry* current_ = nullptr;
  const std::vector<std::int64_t>* members_ = nullptr;
  std::vector<std::uint8_t> mark_;  // per row of the entry being updated
  std::int64_t clock_ = 0, fresh_ = 0, updated_ = 0;
};

}  // namespace poredry::drying
