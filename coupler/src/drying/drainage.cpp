#include "drainage.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "viscous.hpp"

namespace poredry::drying {

std::string nothing_drains(std::int64_t waiting) {
  return waiting ? fmt::format("{} liquid cluster(s) left, none evaporating (no gas access or zero rate)", waiting)
                 : "dry: every pore is empty";
}

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

class EveryCluster final : public Drainage {
 public:
  EveryCluster(Clusters& clusters, Interface& interface, double rho, ViscousFlow* viscous)
      : clusters_(clusters), interface_(interface), rho_(rho), viscous_(viscous) {}

  // Every evaporating cluster drains through its entry pore; the first to empty sets dt.
  bool drain(Ledger& ledger, double& total_rate, std::vector<std::int64_t>& emptied, std::string& stop) override {
    double dt = kInf;
    std::vector<Draining> active;
    std::int64_t waiting = 0;
    collect(ledger, active, dt, waiting);
    if (active.empty() && !interface_.swept()) {  // the end of the drying is decided on swept rates
      DrainMarks none;
      interface_.sweep(clusters_, none);
      waiting = 0;
      collect(ledger, active, dt, waiting);
    }
    std::sort(active.begin(), active.end());
    if (active.empty()) {
      stop = nothing_drains(waiting);
      return false;
    }
    for (std::size_t k = 0; k < active.size(); ++k)
      if (k == 0 || active[k].cluster != active[k - 1].cluster) total_rate += interface_.rate(active[k].cluster);
    for (auto [c, e, r] : active) {
      const double tc = rho_ * ledger.liquid[e] / r;
      const double dv = tc <= dt * (1 + 1e-12) ? ledger.liquid[e] : r * dt / rho_;
      ledger.evaporated.add(rho_ * dv);
      ledger.liquid_total.add(-dv);
      if (dv == ledger.liquid[e]) {
        ledger.liquid[e] = 0.0;
        emptied.push_back(e);
      } else {
        ledger.liquid[e] -= dv;
        if (!viscous_) clusters_[c].partial = e;
      }
    }
    ledger.clock += dt;
    return true;
  }

 private:
  struct Draining {
    std::int64_t cluster, pore;
    double rate;  // kg/s
    bool operator<(const Draining& o) const { return std::tie(cluster, pore) < std::tie(o.cluster, o.pore); }
  };
  void collect(const Ledger& ledger, std::vector<Draining>& active, double& dt, std::int64_t& waiting) {
    for (std::int64_t c : clusters_.alive()) {
      const std::int64_t e = clusters_.entry_pore(c);
      if (e < 0 || !(interface_.rate(c) > 0)) {
        ++waiting;
        continue;
      }
      drains_.clear();
      if (viscous_) viscous_->drainage(c, e, interface_.rates(), drains_);
      else drains_.push_back({e, interface_.rate(c)});
      for (auto [p, r] : drains_) {
        active.push_back({c, p, r});
        dt = std::min(dt, rho_ * ledger.liquid[p] / r);
      }
    }
  }

  Clusters& clusters_;
  Interface& interface_;
  const double rho_;
  ViscousFlow* viscous_;
  std::vector<ViscousFlow::Drain> drains_;
};

class Lazy final : public Drainage {
 public:
  Lazy(Clusters& clusters, Interface& interface, DrainMarks& marks, double rho)
      : clusters_(clusters), interface_(interface), marks_(marks), rho_(rho) {}

  void reset(std::size_t cluster_ids) override {
    emptying_ = {};
    draining_rate_ = {};
    drain_.assign(cluster_ids, {});
  }
  void changed(std::int64_t c, std::size_t cluster_ids) override {
    marks_.mark(c, cluster_ids);
    if (static_cast<std::size_t>(c) >= drain_.size()) drain_.resize(cluster_ids);
  }
  // The liquid as it is now: the drains' volumes so far come out of a copy, so that reading
  // leaves the run's own arithmetic as it was (a run with snapshots dries as without).
  const std::vector<double>& liquid_now(const Ledger& ledger) const override {
    now_ = ledger.liquid;
    const std::array<const std::vector<std::int64_t>*, 2> lists{&clusters_.alive(), &marks_.marked};
    for (const std::vector<std::int64_t>* list : lists)
      for (std::int64_t c : *list) {
        const EntryDrain& d = drain_[c];
        if (d.pore >= 0) now_[d.pore] = d.left(ledger.liquid[d.pore], ledger.clock, rho_);
      }
    return now_;
  }

  // The next pore to empty is the heap's first (with any that empty within 1e-12 of its
  // time); the others drain on, to be settled when their drain ends.
  bool drain(Ledger& ledger, double& total_rate, std::vector<std::int64_t>& emptied, std::string& stop) override {
    redrain(ledger);
    if (!first_valid() && !interface_.swept()) {  // the end of the drying is decided on swept rates
      interface_.sweep(clusters_, marks_);
      redrain(ledger);
    }
    const Emptying* first = first_valid();
    if (!first) {  // no cluster drains: every live one waits
      stop = nothing_drains(clusters_.live());
      return false;
    }
    const double time = ledger.clock;
    const double dt = std::max(0.0, (first->t_hi - time) + first->t_lo);
    const double t_next = time + dt;
    const double step = t_next - time;  // exact: the drains settle by differences of these times
    total_rate = draining_rate_.value();
    NeumaierSum out, emptied_rate;  // m^3 out of the pores in this jump; kg/s of the emptied
    while (const Emptying* t = first_valid()) {
      if (!((t->t_hi - time) + t->t_lo <= dt * (1 + 1e-12))) break;
      const std::int64_t c = t->cluster;
      emptying_.pop();
      EntryDrain& d = drain_[c];
      // what was left at the start of this jump goes whole
      out.add(d.left(ledger.liquid[d.pore], time, rho_));
      emptied_rate.add(d.rate);
      ledger.liquid[d.pore] = 0.0;
      emptied.push_back(d.pore);
      draining_rate_.add(-d.rate);
      d.pore = -1;
      d.rate = 0;
      ++d.stamp;
      changed(c, clusters_.ids());
    }
    out.add((total_rate - emptied_rate.value()) * step / rho_);
    ledger.evaporated.add(rho_ * out.value());
    ledger.liquid_total.add(-out.value());
    ledger.clock = t_next;
    return true;
  }

 private:
  struct EntryDrain {
    std::int64_t pore = -1;  // the entry pore it drains (-1: none)
    double rate = 0;         // kg/s
    double since = 0;        // s: the pore holds its ledger volume at this time
    std::int64_t stamp = 0;  // heap entries of an older stamp are stale
    // what the pore holds at time `now`, had it held v at `since`
    double left(double v, double now, double rho) const { return std::max(0.0, v - rate * (now - since) / rho); }
  };
  struct Emptying {
    // the time the pore empties, as the exact sum t_hi + t_lo of the start time and the
    // draining time: late in a drying t is ~1e4 s and one ulp of it (1e-12 s) is more than
    // the 1e-12 relative tie window of a short jump
    double t_hi, t_lo;
    std::int64_t cluster, stamp;
    bool operator>(const Emptying& o) const {
      return std::tie(t_hi, t_lo, cluster) > std::tie(o.t_hi, o.t_lo, o.cluster);
    }
  };

  const Emptying* first_valid() {
    while (!emptying_.empty()) {
      const Emptying& t = emptying_.top();
      if (t.stamp == drain_[t.cluster].stamp && drain_[t.cluster].pore >= 0) return &t;
      emptying_.pop();
    }
    return nullptr;
  }
  // cluster c's drain written into its pore up to now, and ended
  void stop_draining(Ledger& ledger, std::int64_t c) {
    EntryDrain& d = drain_[c];
    if (d.pore < 0) return;
    ledger.liquid[d.pore] = d.left(ledger.liquid[d.pore], ledger.clock, rho_);
    d.since = ledger.clock;
    draining_rate_.add(-d.rate);
    d.pore = -1;
    d.rate = 0;
    ++d.stamp;
  }
  // cluster c starts to drain its entry pore now, at its rate, if it has both
  void start_draining(const Ledger& ledger, std::int64_t c) {
    if (!clusters_[c].alive || clusters_[c].size == 0) return;
    const std::int64_t e = clusters_.entry_pore(c);
    if (e < 0 || !(interface_.rate(c) > 0)) return;
    clusters_[c].partial = e;  // its entry pore until it is empty
    EntryDrain& d = drain_[c];
    const double time = ledger.clock;
    d = {e, interface_.rate(c), time, d.stamp + 1};
    draining_rate_.add(d.rate);
    const double t = rho_ * ledger.liquid[e] / d.rate;
    const double hi = time + t, z = hi - time;  // Knuth's two-sum: hi + lo = time + t exactly
    const double lo = (time - (hi - z)) + (t - z);
    emptying_.push({hi, lo, c, d.stamp});
  }
  // the clusters marked since the last jump drain anew (all of them after a sweep of the rates)
  void redrain(Ledger& ledger) {
    for (std::int64_t c : marks_.marked) stop_draining(ledger, c);
    if (marks_.all) {
      for (std::int64_t c : clusters_.alive()) stop_draining(ledger, c);
      emptying_ = {};
      draining_rate_ = {};  // afresh, not carried through millions of changes
      for (std::int64_t c : clusters_.alive()) start_draining(ledger, c);
      marks_.all = false;
    } else {
      for (std::int64_t c : marks_.marked) start_draining(ledger, c);
    }
    marks_.clear();
  }

  Clusters& clusters_;
  Interface& interface_;
  DrainMarks& marks_;
  const double rho_;
  std::vector<EntryDrain> drain_;  // per cluster id (marked or rebuilt ones are sized)
  std::priority_queue<Emptying, std::vector<Emptying>, std::greater<>> emptying_;
  NeumaierSum draining_rate_;  // kg/s, the sum of the drains' rates
  mutable std::vector<double> now_;
};
}  // namespace

std::unique_ptr<Drainage> make_every_cluster_drainage(Clusters& clusters, Interface& interface, double rho,
                                                      ViscousFlow* viscous) {
  return std::make_unique<EveryCluster>(clusters, interface, rho, viscous);
}

std::unique_ptr<Drainage> make_lazy_drainage(Clusters& clusters, Interface& interface, DrainMarks& marks, double rho) {
  return std::make_unique<Lazy>(clusters, interface, marks, rho);
}

}  // namespace poredry::drying
