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

}  // namespace poredry
