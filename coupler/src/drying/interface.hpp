#pragma once
// The wet pores at the gas and what they evaporate (docs/theory.md §3.4): the interface pores,
// their vapour links to gas nodes, and the evaporation rate of every cluster, summed from
// the field afresh or carried between full solves (incremental rates).
#include <cstdint>
#include <vector>

#include "clusters.hpp"
#include "drain_marks.hpp"
#include "vapour_solver.hpp"

namespace poredry::drying {

class Interface {
 public:
  // graph, gas and u are the vapour field's, read as they are at each call
  Interface(const VapourGraph& graph, const std::vector<std::uint8_t>& gas, const std::vector<double>& u,
            double u_bulk, std::int64_t n_pores)
      : graph_(graph), gas_(gas), u_(u), u_bulk_(u_bulk), np_(n_pores) {}

  // Incremental rates (local and batched modes without Kelvin). Between full solves the
  // field changes only in the local ring (or not at all), so only the interface pores next
  // to a re-solved gas node, a new gas node or a new meniscus are summed again, and their
  // change goes into their cluster's rate; the sweep over the whole interface runs after
  // full solves only. Every flux is >= 0 (u* <= u <= u_bulk: no Kelvin), so a cluster's
  // rate is zero exactly when none of its pores has a positive flux (counted), whatever the
  // round-off. `per_pore`: keep each pore's flux (incremental rates, viscosity).
  void configure(bool incremental, bool per_pore);
  // every wet pore that touches gas or the air, from the states alone
  void rebuild(const Clusters& clusters);
  void add(std::int64_t p);
  // gas node k is new: the interface pores already linked to it gain the link
  void link_to(std::int64_t k, const Clusters& clusters);
  // wet pore p of cluster c empties: its flux leaves its cluster's rate
  void remove(std::int64_t p, std::int64_t c);
  // the pores `members` left cluster c for nc: their fluxes go with them
  void split(std::int64_t c, std::int64_t nc, const std::vector<std::int64_t>& members, std::size_t ids);
  // the wet pore's evaporation flux, kg/s (as the sweep sums it: air, then gas links)
  double flux(std::int64_t p) const;
  // the rates of every live cluster, kg/s (the live list compacted first when swept)
  void cluster_rates(Clusters& clusters, DrainMarks& marks);
  void sweep(const Clusters& clusters, DrainMarks& marks);
  // the evaporation rate of the current field summed over every interface pore, kg/s
  double total_rate(const Clusters& clusters) const;
  // wet pore p's neighbours in the field changed: sum its flux again at the next rates
  void touch(std::int64_t p) {
    if (incremental_ && !touched_mark_[p]) {
      touched_mark_[p] = 1;
      touched_.push_back(p);
    }
  }

  bool contains(std::int64_t p) const { return in_interface_[p] != 0; }
  const std::vector<std::int64_t>& pores() const { return list_; }
  double rate(std::int64_t c) const { return rate_[c]; }
  const std::vector<double>& rates() const { return rate_; }
  double pore_rate(std::int64_t p) const { return pore_rate_[p]; }
  bool incremental() const { return incremental_; }
  bool swept() const { return swept_; }        // the rates are a sweep's, not sums carried since one
  void field_changed() { rates_due_ = true; }  // the whole field changed: the next rates sweep
  bool rates_due() const { return rates_due_; }

 private:
  struct Edge {
    std::int64_t wet, gas;
    double g;  // the link's conductance, from the wet pore's meniscus
  };
  const VapourGraph& graph_;
  const std::vector<std::uint8_t>& gas_;
  const std::vector<double>& u_;
  const double u_bulk_;
  const std::int64_t np_;
  bool incremental_ = false;
  bool rates_due_ = true, swept_ = true;
  std::vector<std::int64_t> list_;
  std::vector<std::uint8_t> in_interface_;
  // the links to gas nodes, one flat list that the rates run through at every jump (scanning
  // each interface pore's neighbours instead costs more); an edge leaves when its wet pore empties
  std::vector<Edge> edges_;
  std::vector<double> rate_;            // per cluster id, kg/s
  std::vector<std::int64_t> positive_;  // per cluster id: its interface pores with a flux > 0
  std::vector<double> pore_rate_;       // per pore, kg/s (empty unless kept)
  std::vector<std::int64_t> touched_;
  std::vector<std::uint8_t> touched_mark_;
};

}  // namespace poredry::drying
