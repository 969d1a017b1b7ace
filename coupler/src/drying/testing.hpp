#pragma once
// Switches the tests turn to compare a drying's shortcuts with the plain computation they
// replace; not options (the two agree to round-off, tested). Read when a Drying is constructed.
namespace poredry::drying::testing {

struct Switches {
  // local and batched without Kelvin: between full solves the cluster rates are carried and
  // only the pores the last jump touched are summed again; false sums every rate afresh
  bool incremental_rates = true;
  // with incremental rates and no viscosity, a heap of the times the entry pores empty, not
  // a pass over every live cluster at every jump; false drains every cluster at every jump
  bool lazy_draining = true;
  // viscosity: a cluster whose receding set a resistance bound proves is its entry pore alone
  // is not solved; false solves every cluster's flow at every jump
  bool viscous_bound = true;
  // viscosity: a large cluster's flow factor kept and updated from step to step; false
  // factorises afresh at every step
  bool keep_liquid_factors = true;
};
Switches& switches();

// sets the switches for the Dryings constructed in its scope
class ScopedSwitches {
 public:
  explicit ScopedSwitches(Switches s) : saved_(switches()) { switches() = s; }
  ~ScopedSwitches() { switches() = saved_; }
  ScopedSwitches(const ScopedSwitches&) = delete;
  ScopedSwitches& operator=(const ScopedSwitches&) = delete;

 private:
  Switches saved_;
};

}  // namespace poredry::drying::testing
