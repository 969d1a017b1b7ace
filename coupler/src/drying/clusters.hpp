#pragma once
// The liquid clusters of a drying network (docs/theory.md §4.1): which cluster each wet pore
// belongs to, each cluster's invasion thresholds in a heap, its entry pore, and the split of a
// cluster when a pore that held it together empties. Knows nothing of the vapour.
#include <cstdint>
#include <functional>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

#include "poredry/network.hpp"

namespace poredry::drying {

// The pore-to-pore links that carry liquid (the open throats of graph::PoreGraph), with
// each link's invasion threshold (its entry pressure plus, with gravity, the head below the
// top) and, with viscosity, its Poiseuille conductance; the open faces' thresholds.
struct LiquidLinks {
  std::vector<std::int64_t> start, adj;
  std::vector<std::size_t> throat;
  std::vector<double> threshold;      // Pa
  std::vector<double> conductance;    // m^3/(s Pa), empty without viscosity
  std::vector<double> surface_threshold;  // per pore, Pa; inf when not a surface pore
  double z_top = 0;                   // the top face's height, m
  // rho_g: rho_l g (0 without gravity); mu: viscosity (0: no conductances)
  LiquidLinks(const Network& net, double rho_g, double mu);
};

// What the other parts of the drying learn from the clusters as it happens.
struct ClusterEvents {
  virtual ~ClusterEvents() = default;
  // cluster c's entry pore, threshold or size may have changed
  virtual void cluster_changed(std::int64_t c) = 0;
  // the pores `members` left cluster c for the new cluster nc
  virtual void cluster_split(std::int64_t c, std::int64_t nc, const std::vector<std::int64_t>& members) = 0;
};

class Clusters {
 public:
  struct Cluster {
    bool alive = false;
    std::int64_t size = 0;
    std::int64_t partial = -1;  // its partially drained pore, the entry pore until empty
    // (threshold, pore): lowest threshold first, ties on the lower pore index; mutable:
    // dropping stale entries while looking up the entry pore changes nothing visible
    mutable std::priority_queue<std::pair<double, std::int64_t>, std::vector<std::pair<double, std::int64_t>>,
                                std::greater<>>
        heap;
  };

  Clusters(const LiquidLinks& links, ClusterEvents& events) : links_(links), events_(events) {}

  // From the wet flags alone: the clusters, their partial pores (`partial(p)`: p is partly
  // drained and may be its cluster's partial pore) and the thresholds to gas.
  void rebuild(const std::vector<std::uint8_t>& gas, const std::function<bool(std::int64_t)>& partial);
  void lower_threshold(std::int64_t p, double threshold);
  // the pore cluster c drains: its partly drained one, else the one of least threshold; -1: none
  std::int64_t entry_pore(std::int64_t c) const;
  // the pore cluster c would drain after the pores in `taken` empty (a few steps of invasion
  // percolation on, splits ignored); -1: none
  std::int64_t next_entry_after(std::int64_t c, const std::vector<std::int64_t>& taken) const;
  // pore p left cluster c (it emptied): split c into its connected parts
  void relabel(std::int64_t c, std::int64_t p);
  // capillary pressure of every live cluster (its entry threshold), by id; 0 without an entry pore
  void capillary_pressures(std::vector<double>& pc) const;
  // drops dead clusters from the live list
  void compact_alive();

  std::int64_t label(std::int64_t p) const { return label_[p]; }
  const std::vector<std::int64_t>& labels() const { return label_; }
  double threshold(std::int64_t p) const { return threshold_[p]; }
  Cluster& operator[](std::int64_t c) { return clusters_[c]; }
  const Cluster& operator[](std::int64_t c) const { return clusters_[c]; }
  std::size_t ids() const { return clusters_.size(); }  // cluster ids ever used
  const std::vector<std::int64_t>& alive() const { return alive_; }
  std::int64_t live() const { return live_; }  // clusters with pores
  // pore p is gas now: no cluster, no threshold
  void remove(std::int64_t p) {
    label_[p] = -1;
    threshold_[p] = kInfinity;
  }

 private:
  static constexpr double kInfinity = std::numeric_limits<double>::infinity();
  struct PartSearch;
  void search_parts(std::int64_t c, const std::vector<std::int64_t>& seeds, PartSearch& ps);
  void split_off(std::int64_t c, const std::vector<std::int64_t>& members);

  const LiquidLinks& links_;
  ClusterEvents& events_;
  std::vector<std::int64_t> label_;  // cluster per pore, -1 empty
  std::vector<Cluster> clusters_;
  std::vector<double> threshold_;    // current invasion threshold per wet pore (inf: no gas access)
  std::vector<std::int64_t> alive_;  // ids of live clusters (compacted as they die)
  std::int64_t live_ = 0;
  std::vector<std::int64_t> mark_, visited_;  // scratch of the part search
};

}  // namespace poredry::drying
