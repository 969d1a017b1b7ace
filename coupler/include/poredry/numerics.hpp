#pragma once
// Small numerical tools shared by the stages.
#include <cmath>

namespace poredry {

// Neumaier's compensated sum: millions of small terms (evaporated masses, pore volumes of a
// liquid body) into one total that balances to 1e-12 and better.
struct NeumaierSum {
  double sum = 0, compensation = 0;
  void add(double v) {
    const double t = sum + v;
    compensation += std::abs(sum) >= std::abs(v) ? (sum - t) + v : (v - t) + sum;
    sum = t;
  }
  double value() const { return sum + compensation; }
};

// The point in [lo, hi] where below(x) turns from true to false, by bisection to the last
// bit: it stops when the midpoint rounds to an end (after about 53 halvings of a bracket
// within one binade, 64 across a few), so no iteration count to choose.
template <class Below>
double bisect(double lo, double hi, Below below) {
  for (;;) {
    const double m = 0.5 * (lo + hi);
    if (m <= lo || m >= hi) return m;
    (below(m) ? lo : hi) = m;
  }
}

}  // namespace poredry
