#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "poredry/particles.hpp"

namespace poredry {

PackingStats packing_stats(const ParticleSet& ps, double youngs, double poisson) {
  PackingStats s;
  const std::size_t n = ps.size();
  s.particles = static_cast<std::int64_t>(n);
  if (n == 0) return s;
  s.box_volume = 1;
  for (int d = 0; d < 3; ++d) s.box_volume *= ps.box_hi[d] - ps.box_lo[d];
  s.radius_min = *std::min_element(ps.radius.begin(), ps.radius.end());
  s.radius_max = *std::max_element(ps.radius.begin(), ps.radius.end());
  double sum = 0, sum2 = 0, v1 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double r = ps.radius[i], v = 4.0 / 3.0 * M_PI * r * r * r;
    sum += r;
    sum2 += r * r;
    s.solid_volume += v;
    if (ps.type[i] == 1) v1 += v;
    bool inside = true;
    for (int d = 0; d < 3; ++d) inside = inside && ps.centre[i][d] >= ps.box_lo[d] && ps.centre[i][d] <= ps.box_hi[d];
    if (!inside) ++s.outside_box;
  }
  s.radius_mean = sum / n;
  s.radius_std = std::sqrt(std::max(0.0, sum2 / n - s.radius_mean * s.radius_mean));
  s.solid_fraction = s.solid_volume / s.box_volume;
  s.volume_fraction_type1 = v1 / s.solid_volume;

  const double margin = 2.0 * s.radius_max;
  double inner_volume = 1, inner_solid = 0;
  for (int d = 0; d < 3; ++d) inner_volume *= std::max(0.0, ps.box_hi[d] - ps.box_lo[d] - 2 * margin);
  // uniform grid of cell size 2 r_max: every contact partner is in the 27 neighbouring cells
  const double h = 2.0 * s.radius_max;
  auto cell_of = [&](const Vec3& x, int d) { return static_cast<long>(std::floor((x[d] - ps.box_lo[d]) / h)); };
  auto key = [](long i, long j, long k) { return (i * 73856093L) ^ (j * 19349663L) ^ (k * 83492791L); };
  std::unordered_multimap<long, std::size_t> grid;
  grid.reserve(n * 2);
  for (std::size_t i = 0; i < n; ++i) grid.emplace(key(cell_of(ps.centre[i], 0), cell_of(ps.centre[i], 1), cell_of(ps.centre[i], 2)), i);
  std::int64_t contacts = 0;
  double overlap_sum = 0, force_sum = 0;
  const double estar = youngs / (2.0 * (1.0 - poisson * poisson));
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = ps.centre[i];
    bool inner = true;
    for (int d = 0; d < 3; ++d) inner = inner && x[d] > ps.box_lo[d] + margin && x[d] < ps.box_hi[d] - margin;
    if (inner) inner_solid += 4.0 / 3.0 * M_PI * std::pow(ps.radius[i], 3);
    long ci = cell_of(x, 0), cj = cell_of(x, 1), ck = cell_of(x, 2);
    for (long a = ci - 1; a <= ci + 1; ++a)
      for (long b = cj - 1; b <= cj + 1; ++b)
        for (long c = ck - 1; c <= ck + 1; ++c) {
          auto range = grid.equal_range(key(a, b, c));
          for (auto it = range.first; it != range.second; ++it) {
            std::size_t j = it->second;
            if (j <= i) continue;
            const auto& y = ps.centre[j];
            if (cell_of(y, 0) != a || cell_of(y, 1) != b || cell_of(y, 2) != c) continue;  // hash collision
            double dx = x[0] - y[0], dy = x[1] - y[1], dz = x[2] - y[2];
            double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
            double ov = ps.radius[i] + ps.radius[j] - dist;
            if (ov > 0) {
              double rel = ov / (0.5 * (ps.radius[i] + ps.radius[j]));
              ++contacts;
              overlap_sum += rel;
              const double rstar = ps.radius[i] * ps.radius[j] / (ps.radius[i] + ps.radius[j]);
              if (youngs > 0) force_sum += 4.0 / 3.0 * estar * std::sqrt(rstar) * std::pow(ov, 1.5);
              s.max_overlap = std::max(s.max_overlap, rel);
            }
          }
        }
  }
  s.interior_solid_fraction = inner_volume > 0 ? inner_solid / inner_volume : 0.0;
  s.contacts_per_particle = 2.0 * contacts / n;
  s.mean_overlap = contacts ? overlap_sum / contacts : 0.0;
  s.mean_contact_force_N = contacts ? force_sum / contacts : 0.0;
  return s;
}

}  // namespace poredry
