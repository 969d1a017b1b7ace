// The mechanical state of a packing for the shrinkage curve.
#include <algorithm>
#include <cmath>

#include "poredry/coupling.hpp"

namespace poredry {

namespace {
// 99th percentile of the particle tops z + r, linear between order statistics: one stray
// particle does not set it
double top_percentile(const ParticleSet& ps) {
  std::vector<double> tops(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) tops[i] = ps.centre[i][2] + ps.radius[i];
  std::sort(tops.begin(), tops.end());
  const std::size_t n = tops.size();
  const double x = 0.99 * static_cast<double>(n - 1);
  const std::size_t k = static_cast<std::size_t>(x);
  return k + 1 < n ? tops[k] + (x - k) * (tops[k + 1] - tops[k]) : tops[k];
}
}  // namespace

ParticleSet coupled_sample(const ParticleSet& gathered) {
  if (gathered.size() == 0) return gathered;
  const double top = top_percentile(gathered);
  ParticleSet s;
  s.box_lo = gathered.box_lo;
  s.box_hi = gathered.box_hi;
  s.box_hi[2] = top;
  s.timestep = gathered.timestep;
  for (std::size_t i = 0; i < gathered.size(); ++i) {
    if (gathered.centre[i][2] >= top) continue;  // on the surface, in the air: no pore of the sample
    s.id.push_back(gathered.id[i]);
    s.type.push_back(gathered.type[i]);
    s.centre.push_back(gathered.centre[i]);
    s.radius.push_back(gathered.radius[i]);
  }
  return s;
}

PackingMechanics packing_mechanics(const ParticleSet& ps, double youngs, double poisson) {
  PackingMechanics m;
  const std::size_t n = ps.size();
  if (n == 0) return m;
  const double top = top_percentile(ps);
  m.height_m = top - ps.box_lo[2];
  m.bulk_volume_m3 = m.height_m * (ps.box_hi[0] - ps.box_lo[0]) * (ps.box_hi[1] - ps.box_lo[1]);

  // contacts on a grid of cells of twice the largest radius (all partners in the 27 around)
  const double h = 2.0 * *std::max_element(ps.radius.begin(), ps.radius.end());
  Vec3 lo = ps.centre[0];
  for (const auto& c : ps.centre)
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], c[d]);
  std::array<long, 3> dims{1, 1, 1};
  auto cell = [&](const Vec3& c, int d) { return static_cast<long>((c[d] - lo[d]) / h); };
  for (const auto& c : ps.centre)
    for (int d = 0; d < 3; ++d) dims[d] = std::max(dims[d], cell(c, d) + 1);
  std::vector<std::vector<std::uint32_t>> grid(static_cast<std::size_t>(dims[0] * dims[1] * dims[2]));
  auto flat = [&](long i, long j, long l) { return static_cast<std::size_t>((l * dims[1] + j) * dims[0] + i); };
  for (std::size_t i = 0; i < n; ++i)
    grid[flat(cell(ps.centre[i], 0), cell(ps.centre[i], 1), cell(ps.centre[i], 2))].push_back(static_cast<std::uint32_t>(i));
  const double estar = youngs / (2.0 * (1.0 - poisson * poisson));
  std::int64_t contacts = 0;
  double force_sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = ps.centre[i];
    const long ci = cell(x, 0), cj = cell(x, 1), cl = cell(x, 2);
    for (long a = std::max(0L, ci - 1); a <= std::min(dims[0] - 1, ci + 1); ++a)
      for (long b = std::max(0L, cj - 1); b <= std::min(dims[1] - 1, cj + 1); ++b)
        for (long c = std::max(0L, cl - 1); c <= std::min(dims[2] - 1, cl + 1); ++c)
          for (std::uint32_t j : grid[flat(a, b, c)]) {
            if (j <= i) continue;
            const auto& y = ps.centre[j];
            const double dist = std::sqrt((x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) +
                                          (x[2] - y[2]) * (x[2] - y[2]));
            const double overlap = ps.radius[i] + ps.radius[j] - dist;
            if (overlap <= 0) continue;
            ++contacts;
            const double rstar = ps.radius[i] * ps.radius[j] / (ps.radius[i] + ps.radius[j]);
            force_sum += 4.0 / 3.0 * estar * std::sqrt(rstar) * std::pow(overlap, 1.5);
          }
  }
  m.coordination = 2.0 * static_cast<double>(contacts) / static_cast<double>(n);
  m.mean_contact_force_N = contacts ? force_sum / static_cast<double>(contacts) : 0.0;
  return m;
}

}  // namespace poredry
