#include "viscous.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry::drying {

// The liquid cluster c evaporates flows through Poiseuille throats from its receding
// menisci to the others: at every other pore j sum_k g_jk (p_k - p_j) = e_j / rho (e_j its
// menisci's rate), and a receding meniscus d sits at its threshold, p_d = -T_d (thresholds
// carry the gravity head, so p is the piezometric level). A meniscus holds while
// p_j >= -T_j; a receding one supplies Q_d = e_d + rho sum_k g_dk (p_d - p_k) >= 0. The set of
// receding menisci that satisfies both (a linear complementarity problem with an M-matrix:
// one solution) is found from the inviscid entry pore `first` by adding the worst failing
// meniscus or dropping the most negative supply, one at a time. With vanishing flow it is
// {first} (the inviscid choice, bit for bit); where two menisci cannot each carry the flow
// alone they recede together.
//
// Numerics: one factor per cluster and step, of the network held at `first` alone (a large
// cluster's kept from its last step and updated, LiquidFactors); each
// further receding meniscus s is a unit inflow lambda_s (its supply / rho) whose response
// A^-1 e_s comes from that factor, and the lambdas that put every s at its level solve a
// small dense system. The unknowns are w = p + T_first, the drops themselves, so that
// g (w_d - w_k) keeps its digits when g is huge and the drops tiny (mu -> 0).
void ViscousFlow::drainage(std::int64_t c, std::int64_t first, const std::vector<double>& rates,
                           std::vector<Drain>& out) {
  const std::size_t out_begin = out.size();
  gather(c, first);
  const double base = clusters_.threshold(first);
  if (use_bound_ && !solve_always_ && held_alone(base)) {
    // the receding set is {first} (the inviscid choice, bit for bit); no field is solved
    for (std::int64_t x : members_) level_[x] = std::numeric_limits<double>::quiet_NaN(), index_[x] = -1;
    out.push_back({first, rates[c]});
    ++bound_decisions_;
    return;
  }
  if (!solve_always_) ++flow_solves_;
  w_ = Eigen::VectorXd::Zero(n_);  // w = p + T_first, Pa; index 0 is `first`
  extra_.clear();
  supply_.clear();
  response_.clear();
  if (n_ > 1) {
    Eigen::VectorXd b(n_ - 1);
    factorise(c, b);
    w0_ = solve(b);
    const std::int64_t max_changes = 2 * n_ + 10;
    for (std::int64_t change = 0;; ++change) {
      const Change next = next_change(c, rates, base);
      if (next.restart) {
        // first itself would take liquid in: start again from the extra that supplies most
        const std::int64_t from = members_[extra_[next.restart_from - 1]];
        for (std::int64_t x : members_) index_[x] = -1;
        out.resize(out_begin);
        drainage(c, from, rates, out);
        return;
      }
      if (next.done) break;
      if (next.drop > 0) {
        extra_.erase(extra_.begin() + static_cast<std::ptrdiff_t>(next.drop - 1));
        response_.erase(response_.begin() + static_cast<std::ptrdiff_t>(next.drop - 1));
      } else {
        extra_.push_back(next.add);
        Eigen::VectorXd unit = Eigen::VectorXd::Zero(n_ - 1);
        unit[next.add - 1] = 1.0;
        response_.push_back(solve(unit));
      }
      if (change == max_changes)
        throw Error(fmt::format("the receding menisci of a cluster of {} pores were not found in {} changes "
                                "([physics] viscosity)",
                                n_, max_changes));
    }
  }
  for (std::int64_t k = 0; k < n_; ++k) {
    level_[members_[k]] = -base + w_[k];
    index_[members_[k]] = -1;
  }
  // one receding meniscus carries the cluster's rate exactly (the inviscid rate itself)
  if (extra_.empty()) {
    out.push_back({first, rates[c]});
    return;
  }
  if (supply_[0] > 0) out.push_back({first, supply_[0]});
  for (std::size_t j = 0; j < extra_.size(); ++j)
    if (supply_[j + 1] > 0) out.push_back({members_[extra_[j]], supply_[j + 1]});
}

// the pores of cluster c in breadth-first order from `first`, each with the resistance of
// its path in the breadth-first tree
void ViscousFlow::gather(std::int64_t c, std::int64_t first) {
  members_.assign(1, first);
  path_resistance_.assign(1, 0.0);
  index_[first] = 0;
  for (std::size_t h = 0; h < members_.size(); ++h) {
    const std::int64_t x = members_[h];
    for (std::int64_t e = links_.start[x]; e < links_.start[x + 1]; ++e) {
      const std::int64_t y = links_.adj[e];
      if (clusters_.label(y) == c && index_[y] < 0) {
        index_[y] = static_cast<std::int64_t>(members_.size());
        members_.push_back(y);
        path_resistance_.push_back(path_resistance_[h] + 1.0 / links_.conductance[e]);
      }
    }
  }
  n_ = static_cast<std::int64_t>(members_.size());
}

// Whether the flow provably leaves every other meniscus of the cluster held with `first`
// receding alone, without solving it. With first held, the drop below it at pore j is
// sum_k G_jk e_k / rho, G the Green's function of the network held at first: G_jk <= G_jj,
// the effective resistance between first and j (maximum principle), and that is at most the
// resistance of any one path between them (Rayleigh: removing links only raises it). So
// drop_j <= R_path,j sum_k max(e_k, 0) / rho, and a meniscus whose threshold exceeds first's
// by more than that bound holds. The margin of 1e-9 of the thresholds keeps the round-off
// of a solved field, which the solve's own test would see, away from the decision.
bool ViscousFlow::held_alone(double base) const {
  double sinks = 0;
  for (std::int64_t k = 1; k < n_; ++k) {
    const std::int64_t x = members_[k];
    if (interface_.contains(x)) sinks += std::max(interface_.pore_rate(x), 0.0) / rho_;
  }
  for (std::int64_t k = 1; k < n_; ++k) {
    const double t = clusters_.threshold(members_[k]);
    if (!std::isfinite(t)) continue;  // never recedes
    const double bound = path_resistance_[k] * sinks;
    if (!(bound < (t - base) - 1e-9 * (std::abs(t) + std::abs(base)))) return false;
  }
  return true;
}

std::vector<double> ViscousFlow::current_levels(const std::vector<double>& rates) {
  solve_always_ = true;
  std::fill(level_.begin(), level_.end(), std::numeric_limits<double>::quiet_NaN());
  std::vector<Drain> scratch;
  for (std::int64_t c : clusters_.alive()) {
    const std::int64_t e = clusters_.entry_pore(c);
    if (e >= 0 && rates[c] > 0) drainage(c, e, rates, scratch);
  }
  solve_always_ = false;
  return level_;
}

// The flow network held at `first` alone: unknowns 1..n-1 (member k is unknown k - 1), b the
// evaporation of each pore; its factor is the cluster's last one, updated (LiquidFactors).
void ViscousFlow::factorise(std::int64_t c, Eigen::VectorXd& b) {
  for (std::int64_t k = 1; k < n_; ++k) {
    const std::int64_t x = members_[k];
    b[k - 1] = -(interface_.contains(x) ? interface_.pore_rate(x) : 0.0) / rho_;
  }
  // current_levels solves outside the steps: the kept factors stay as the steps left them,
  // so that a snapshot does not change the run's round-off
  factors_.prepare(c, members_, !solve_always_);
}

Eigen::VectorXd ViscousFlow::solve(const Eigen::VectorXd& rhs) {
  Eigen::VectorXd x = factors_.solve(rhs);
  if (!x.allFinite())
    throw Error(fmt::format("the liquid flow in a cluster of {} pores could not be solved ([physics] viscosity)", n_));
  return x;
}

ViscousFlow::Change ViscousFlow::next_change(std::int64_t c, const std::vector<double>& rates, double base) {
  const std::size_t m = extra_.size();
  if (m > 0) {  // the inflows that hold every extra meniscus at its threshold
    Eigen::MatrixXd cap(m, m);
    Eigen::VectorXd rhs(m);
    for (std::size_t i = 0; i < m; ++i) {
      const std::int64_t ui = extra_[i] - 1;
      rhs[i] = (base - clusters_.threshold(members_[extra_[i]])) - w0_[ui];
      for (std::size_t j = 0; j < m; ++j) cap(i, j) = response_[j][ui];
    }
    lambda_ = cap.ldlt().solve(rhs);
  }
  w_.tail(n_ - 1) = w0_;
  for (std::size_t j = 0; j < m; ++j) w_.tail(n_ - 1) += lambda_[j] * response_[j];
  // supplies: the extras' inflows, first's the rest of the cluster's rate
  supply_.assign(m + 1, 0.0);
  double rest = rates[c];
  for (std::size_t j = 0; j < m; ++j) supply_[j + 1] = rho_ * lambda_[j], rest -= supply_[j + 1];
  supply_[0] = rest;
  std::size_t refill = 0;
  double most_negative = 0;
  for (std::size_t j = 0; j <= m; ++j)
    if (supply_[j] < most_negative) most_negative = supply_[j], refill = j;
  Change next;
  if (most_negative < 0 && refill == 0) {
    next.restart = true;
    std::size_t best = 0;
    for (std::size_t j = 1; j <= m; ++j)
      if (best == 0 || supply_[j] > supply_[best]) best = j;
    next.restart_from = best;
    return next;
  }
  if (most_negative < 0) {
    next.drop = refill;
    return next;
  }
  double worst = 0;
  for (std::int64_t k = 1; k < n_; ++k) {
    const std::int64_t x = members_[k];
    const double t = clusters_.threshold(x);
    if (!std::isfinite(t) || !(-base + w_[k] < -t)) continue;  // p_j < -T_j, as p is
    if (std::find(extra_.begin(), extra_.end(), k) != extra_.end()) continue;
    const double by = -t - (-base + w_[k]);
    if (by > worst) worst = by, next.add = k;
  }
  next.done = next.add < 0;
  return next;
}

}  // namespace poredry::drying
