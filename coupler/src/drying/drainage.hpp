#pragma once
// How the clusters drain through their entry pores in one Haines jump (docs/theory.md §4.2): a
// pass over every live cluster (with viscosity, through every receding meniscus at its share
// of the rate), or lazily, from a heap of the times the entry pores empty.
#include <cstdint>
#include <memory>
#include <queue>
#include <string>
#include <tuple>
#include <vector>

#include "poredry/numerics.hpp"
#include "clusters.hpp"
#include "drain_marks.hpp"
#include "interface.hpp"

namespace poredry::drying {

// The liquid and the time of a drying: what the drainage changes.
struct Ledger {
  std::vector<double> liquid;  // per pore, m^3; with lazy draining, at each drain's start
  // the clock the drains run on (the drying time but in the compensated mode, whose drains
  // run on the local re-solves' rates)
  double clock = 0;
  NeumaierSum evaporated;    // kg: millions of small terms
  // m^3, kept up to date (saturation every jump without a sum); compensated: a large drying
  // subtracts ~1e10 partial drains from it, and a plain double drifts from the pores' own sum
  NeumaierSum liquid_total;
};

// Why a drying stops when no cluster drains: `waiting` live clusters without gas access or rate.
std::string nothing_drains(std::int64_t waiting);

class ViscousFlow;

class Drainage {
 public:
  virtual ~Drainage() = default;
  // One jump: drains every evaporating cluster by the shortest emptying time, appends the
  // pores that empty, sets the total rate (kg/s). False: nothing drains (`stop` says why).
  virtual bool drain(Ledger& ledger, double& total_rate, std::vector<std::int64_t>& emptied, std::string& stop) = 0;
  // the clusters and rates were rebuilt from the states
  virtual void reset(std::size_t cluster_ids) { (void)cluster_ids; }
  // cluster c changed (lazy: its drain starts anew at the next jump)
  virtual void changed(std::int64_t c, std::size_t cluster_ids) {
    (void)c;
    (void)cluster_ids;
  }
  // the liquid as it is now (lazy: with the running drains taken out of a copy)
  virtual const std::vector<double>& liquid_now(const Ledger& ledger) const { return ledger.liquid; }
};

// A pass over every live cluster at every jump (inviscid, or with the viscous flow).
std::unique_ptr<Drainage> make_every_cluster_drainage(Clusters& clusters, Interface& interface, double rho,
                                                      ViscousFlow* viscous);
// The lazy drains (incremental rates, inviscid): a cluster drains its entry pore at one rate
// until that rate or its entry pore changes.
std::unique_ptr<Drainage> make_lazy_drainage(Clusters& clusters, Interface& interface, DrainMarks& marks, double rho);

}  // namespace poredry::drying
