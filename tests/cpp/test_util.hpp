#pragma once
// Small packings made in the tests themselves, so every expected value has a known cause.
#include <cmath>
#include <random>

#include <limits>

#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry::fixtures {

// Random sequential addition of non-overlapping spheres with radii uniform in [rmin, rmax]
// inside the box [0, L]^3, each at least `gap` from every wall and every other sphere.
inline ParticleSet random_packing(int n, double rmin, double rmax, double L, unsigned seed, double gap = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  ParticleSet ps;
  ps.box_lo = {0, 0, 0};
  ps.box_hi = {L, L, L};
  int tries = 0;
  while (static_cast<int>(ps.size()) < n && tries < 1000000) {
    ++tries;
    double r = rmin + (rmax - rmin) * u(rng);
    Vec3 c{r + gap + (L - 2 * (r + gap)) * u(rng), r + gap + (L - 2 * (r + gap)) * u(rng),
           r + gap + (L - 2 * (r + gap)) * u(rng)};
    bool ok = true;
    for (std::size_t j = 0; j < ps.size() && ok; ++j) {
      double dx = c[0] - ps.centre[j][0], dy = c[1] - ps.centre[j][1], dz = c[2] - ps.centre[j][2];
      ok = std::sqrt(dx * dx + dy * dy + dz * dz) > r + ps.radius[j] + gap;
    }
    if (!ok) continue;
    ps.id.push_back(static_cast<std::int64_t>(ps.size()) + 1);
    ps.type.push_back(1);
    ps.centre.push_back(c);
    ps.radius.push_back(r);
  }
  return ps;
}

// Face-centred cubic block of touching spheres of radius R: cells x cells x cells unit cells,
// the box is the lattice's extent plus R on every side.
inline ParticleSet fcc_block(int cells, double R) {
  const double a = 2.0 * std::sqrt(2.0) * R;
  ParticleSet ps;
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  for (int i = 0; i <= cells; ++i)
    for (int j = 0; j <= cells; ++j)
      for (int k = 0; k <= cells; ++k)
        for (const auto& b : basis) {
          double x = (i + b[0]) * a, y = (j + b[1]) * a, z = (k + b[2]) * a;
          if (x > cells * a + 1e-12 || y > cells * a + 1e-12 || z > cells * a + 1e-12) continue;
          ps.id.push_back(static_cast<std::int64_t>(ps.size()) + 1);
          ps.type.push_back(1);
          ps.centre.push_back({x + R, y + R, z + R});
          ps.radius.push_back(R);
        }
  ps.box_lo = {0, 0, 0};
  ps.box_hi = {cells * a + 2 * R, cells * a + 2 * R, cells * a + 2 * R};
  return ps;
}

// A straight chain of n equal pores below the top face: pore 0 is the surface pore.
inline Network stefan_tube(int n, double V, double A, double L, double ds) {
  Network net;
  const double side = std::sqrt(A);
  net.box_lo = {0, 0, 0};
  net.box_hi = {side, side, n * L};
  for (int k = 0; k < n; ++k) {
    net.pore_volume.push_back(V);
    net.pore_centre.push_back({side / 2, side / 2, n * L - ds - k * L});
    net.pore_spheres.push_back({-1, -1, -1, -1});
    net.pore_surface.push_back(k == 0);
    net.pore_surface_area.push_back(k == 0 ? A : 0.0);
    net.pore_surface_distance.push_back(k == 0 ? ds : 0.0);
    net.pore_surface_entry_pressure.push_back(k == 0 ? 1000.0 : std::numeric_limits<double>::infinity());
    if (k > 0) {
      net.throat_conns.push_back({k - 1, k});
      net.throat_area.push_back(A);
      net.throat_radius.push_back(1e-4);
      net.throat_length.push_back(L);
      net.throat_entry_pressure.push_back(1000.0);
    }
  }
  for (double v : net.pore_volume) net.void_volume += v;
  return net;
}

}  // namespace poredry::fixtures
