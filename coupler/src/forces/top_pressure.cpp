// A uniform pressure on the upper surface of a packing (docs/couple.md, the oedometer check).
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/forces.hpp"

namespace poredry {

TopPressureLoad top_pressure_forces(const ParticleSet& ps, double pressure_Pa, double cell_m, double probe_m) {
  if (!std::isfinite(pressure_Pa)) throw Error(fmt::format("top pressure {} Pa: must be finite", pressure_Pa));
  if (!(cell_m > 0) || !std::isfinite(cell_m)) throw Error(fmt::format("top-load cell {} m: must be > 0", cell_m));
  if (!(probe_m >= 0) || !std::isfinite(probe_m))
    throw Error(fmt::format("top-load probe radius {} m: must be >= 0", probe_m));
  TopPressureLoad out;
  out.force.assign(ps.size(), Vec3{0, 0, 0});
  const double lx = ps.box_hi[0] - ps.box_lo[0], ly = ps.box_hi[1] - ps.box_lo[1];
  if (ps.size() == 0 || !(lx > 0) || !(ly > 0)) return out;
  const long nx = std::max(1L, static_cast<long>(std::ceil(lx / cell_m)));
  const long ny = std::max(1L, static_cast<long>(std::ceil(ly / cell_m)));
  if (static_cast<double>(nx) * static_cast<double>(ny) > 1e8)
    throw Error(fmt::format("top-load cell {} m: {} x {} cells over the box section, too many", cell_m, nx, ny));
  const double dx = lx / nx, dy = ly / ny;
  // particles binned by their centre into columns one largest diameter wide: the particles a
  // probe above a cell can touch are within `reach` columns of the cell's
  double rmax = 0;
  for (double r : ps.radius) rmax = std::max(rmax, r);
  const long bx = std::max(1L, static_cast<long>(lx / (2 * rmax))), by = std::max(1L, static_cast<long>(ly / (2 * rmax)));
  const double wx = lx / bx, wy = ly / by;
  const long reach_x = static_cast<long>(std::ceil((rmax + probe_m) / wx)),
             reach_y = static_cast<long>(std::ceil((rmax + probe_m) / wy));
  auto column = [](double v, double lo, double w, long n) {
    return std::clamp(static_cast<long>(std::floor((v - lo) / w)), 0L, n - 1);
  };
  std::vector<std::vector<std::size_t>> bins(bx * by);
  for (std::size_t i = 0; i < ps.size(); ++i)
    bins[column(ps.centre[i][1], ps.box_lo[1], wy, by) * bx + column(ps.centre[i][0], ps.box_lo[0], wx, bx)].push_back(i);
  long covered = 0;
  for (long j = 0; j < ny; ++j)
    for (long k = 0; k < nx; ++k) {
      const double x = ps.box_lo[0] + (k + 0.5) * dx, y = ps.box_lo[1] + (j + 0.5) * dy;
      const long cx = column(x, ps.box_lo[0], wx, bx), cy = column(y, ps.box_lo[1], wy, by);
      double top = -HUGE_VAL;
      std::size_t best = ps.size();
      for (long b = std::max(0L, cy - reach_y); b <= std::min(by - 1, cy + reach_y); ++b)
        for (long a = std::max(0L, cx - reach_x); a <= std::min(bx - 1, cx + reach_x); ++a)
          for (std::size_t i : bins[b * bx + a]) {
            // the height of the probe's centre when it touches particle i, lowered on the cell's centre
            const double ex = x - ps.centre[i][0], ey = y - ps.centre[i][1], rr = ps.radius[i] + probe_m;
            const double h2 = rr * rr - ex * ex - ey * ey;
            if (h2 < 0) continue;
            const double z = ps.centre[i][2] + std::sqrt(h2);
            if (z > top || (z == top && ps.id[i] < ps.id[best])) {  // (a tie by id: any rank order alike)
              top = z;
              best = i;
            }
          }
      if (best == ps.size()) continue;  // the membrane would reach the bottom here
      out.force[best][2] -= pressure_Pa * dx * dy;
      ++covered;
    }
  out.loaded_area_fraction = static_cast<double>(covered) / (static_cast<double>(nx) * static_cast<double>(ny));
  return out;
}

}  // namespace poredry
