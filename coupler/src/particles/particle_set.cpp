#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_set>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/particles.hpp"

namespace poredry {

void validate(const ParticleSet& ps, const std::string& source) {
  const std::size_t n = ps.size();
  if (ps.id.size() != n || ps.centre.size() != n || ps.type.size() != n)
    throw Error(fmt::format("{}: {} ids, {} types, {} centres and {} radii: one per particle each", source,
                            ps.id.size(), ps.type.size(), ps.centre.size(), n));
  if (n == 0) throw Error(fmt::format("{}: no particles", source));
  for (int a = 0; a < 3; ++a)
    if (!(std::isfinite(ps.box_lo[a]) && std::isfinite(ps.box_hi[a]) && ps.box_hi[a] > ps.box_lo[a]))
      throw Error(fmt::format("{}: empty or non-finite box along {}: lo {}, hi {}", source, "xyz"[a], ps.box_lo[a],
                              ps.box_hi[a]));
  std::unordered_set<std::int64_t> ids;
  ids.reserve(2 * n);
  double r_min = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    if (!ids.insert(ps.id[i]).second) throw Error(fmt::format("{}: duplicate atom id {}", source, ps.id[i]));
    if (!(ps.radius[i] > 0) || !std::isfinite(ps.radius[i]))
      throw Error(fmt::format("{}: atom {} has radius {} (radii must be positive and finite)", source, ps.id[i],
                              ps.radius[i]));
    r_min = std::min(r_min, ps.radius[i]);
    for (int a = 0; a < 3; ++a) {
      const double x = ps.centre[i][a], tol = 1e-9 * (ps.box_hi[a] - ps.box_lo[a]);
      if (!std::isfinite(x))
        throw Error(fmt::format("{}: atom {} has a non-finite coordinate {} = {}", source, ps.id[i], "xyz"[a], x));
      // the box walls close the sample: a centre beyond one is a particle that left it
      if (x < ps.box_lo[a] - tol || x > ps.box_hi[a] + tol)
        throw Error(fmt::format("{}: atom {} lies outside the box: {} = {} not in [{}, {}] (a particle that left the "
                                "sample, or box bounds of another snapshot)",
                                source, ps.id[i], "xyz"[a], x, ps.box_lo[a], ps.box_hi[a]));
    }
  }
  for (int a = 0; a < 3; ++a)
    if (ps.box_hi[a] - ps.box_lo[a] < r_min)
      throw Error(fmt::format("{}: the box is {} m along {}, thinner than the smallest particle radius {} m: no pore "
                              "fits between its walls",
                              source, ps.box_hi[a] - ps.box_lo[a], "xyz"[a], r_min));
}

}  // namespace poredry
