// The mechanical state of a packing for the shrinkage curve.
#include <algorithm>
#include <cmath>

#include "poredry/coupling.hpp"
#include "poredry/network.hpp"

namespace poredry {

PackingMechanics packing_mechanics(const ParticleSet& ps, double youngs, double poisson) {
  PackingMechanics m;
  const std::size_t n = ps.size();
  if (n == 0) return m;
  const double top = aggregate_surface(ps);
  m.height_m = top - ps.box_lo[2];
  m.bulk_volume_m3 = m.height_m * (ps.box_hi[0] - ps.box_lo[0]) * (ps.box_hi[1] - ps.box_lo[1]);

  const PackingStats st = packing_stats(ps, youngs, poisson);
  m.coordination = st.contacts_per_particle;
  m.mean_contact_force_N = st.mean_contact_force_N;
  return m;
}

}  // namespace poredry
