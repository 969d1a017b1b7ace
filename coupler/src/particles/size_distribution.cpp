#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/particles.hpp"

namespace poredry {

double SizeDistribution::mean_volume() const {
  double v = 0;
  for (const auto& c : classes) v += c.number_fraction * (4.0 / 3.0) * M_PI * std::pow(c.radius, 3);
  return v;
}

double SizeDistribution::volume_fraction_of_type(int t) const {
  double vt = 0;
  for (const auto& c : classes)
    if (c.atom_type == t) vt += c.number_fraction * (4.0 / 3.0) * M_PI * std::pow(c.radius, 3);
  return vt / mean_volume();
}

std::vector<std::string> preset_names() { return {"mono", "bi30", "bi70", "poly"}; }

std::string preset_descriptions() {
  return "mono  one radius r_v\n"
         "bi30  coarse:fine radius 2:1, coarse particles 30 % of the solid volume\n"
         "bi70  coarse:fine radius 2:1, coarse particles 70 % of the solid volume\n"
         "poly  uniform by number on [r_min, 3 r_min], 21 equally spaced classes\n";
}

namespace {

// Rescales all radii so that the mean particle volume is (4/3) pi rv^3.
void scale_to_volume_equivalent(SizeDistribution& d, double rv) {
  double m3 = 0;
  for (const auto& c : d.classes) m3 += c.number_fraction * std::pow(c.radius, 3);
  double s = rv / std::cbrt(m3);
  for (auto& c : d.classes) c.radius *= s;
}

}  // namespace

SizeDistribution preset_distribution(const std::string& preset, double rv) {
  if (!(rv > 0) || !std::isfinite(rv))
    throw Error(fmt::format("volume-equivalent radius {} m: must be a positive length in metres", rv));
  SizeDistribution d;
  d.preset = preset;
  if (preset == "mono") {
    d.classes = {{rv, 1.0, 1}};
  } else if (preset == "bi30" || preset == "bi70") {
    // coarse:fine radius 2:1, so a coarse particle has 8 fine volumes; number fraction of
    // coarse n_c from the coarse volume fraction X: 8 n_c / (8 n_c + 1 - n_c) = X.
    double x = preset == "bi30" ? 0.30 : 0.70;
    double nc = x / (8.0 * (1.0 - x) + x);
    d.classes = {{2.0, nc, 1}, {1.0, 1.0 - nc, 2}};
    scale_to_volume_equivalent(d, rv);
  } else if (preset == "poly") {
    // continuous uniform-by-number radii on [a, 3a], discretised into 21 equally spaced,
    // equally likely classes (LIGGGHTS templates have constant radii)
    const int k = 21;
    for (int i = 0; i < k; ++i) d.classes.push_back({1.0 + 2.0 * i / (k - 1), 1.0 / k, 1});
    scale_to_volume_equivalent(d, rv);
  } else {
    throw Error(fmt::format("unknown preset '{}': choose one of {}", preset, fmt::join(preset_names(), ", ")));
  }
  return d;
}

}  // namespace poredry
