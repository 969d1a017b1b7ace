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

  const PackingStats st = packing_stats(ps, youngs, poisson);
  m.coordination = st.contacts_per_particle;
  m.mean_contact_force_N = st.mean_contact_force_N;
  return m;
}

}  // namespace poredry
