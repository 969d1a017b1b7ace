#include "boundary_layer.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/numerics.hpp"

namespace poredry::drying {

// 2e7 nodes is about 6 GiB of factor; a finer grid is a mistake in cell_size_m or in the
// box, not a model choice.
constexpr double kMaxBoundaryLayerNodes = 2e7;

std::vector<double> layer_thicknesses(double s_bl, double hz) {
  std::vector<double> dz;
  if (s_bl <= kMaxLayers * hz) {
    std::int64_t nz = std::max<std::int64_t>(1, std::llround(s_bl / hz));
    dz.assign(nz, s_bl / nz);
    return dz;
  }
  // the ratio r of hz (1 + r + ... + r^(n-1)) = s_bl: above 1 (the layer is thicker than n
  // cubes) and below 2 (2^60 cubes would be thicker than any layer)
  const int nz = kMaxLayers;
  const double r = bisect(1.0, 2.0, [&](double q) { return (std::pow(q, nz) - 1) / (q - 1) * hz < s_bl; });
  const double z0 = s_bl * (r - 1) / (std::pow(r, nz) - 1);
  for (int k = 0; k < nz; ++k) dz.push_back(z0 * std::pow(r, k));
  return dz;
}

void add_boundary_layer_columns(const Network& net, const std::vector<std::uint8_t>& open, double c, double s_bl,
                                VapourLinks& g) {
  for (std::size_t p = 0; p < net.n_pores(); ++p)
    if (open[p]) g.bulk[p] = c * net.pore_surface_area[p] / (net.pore_surface_distance[p] + s_bl);
}

BoundaryLayerGrid add_boundary_layer_grid(const Network& net, const std::vector<std::uint8_t>& open, double c, double s_bl,
                                     double h, VapourLinks& g) {
  const std::int64_t np = static_cast<std::int64_t>(net.n_pores());
  const double lx = net.box_hi[0] - net.box_lo[0], ly = net.box_hi[1] - net.box_lo[1];
  // the grid is the one allocation a config value sizes: bound it before allocating
  const double cols_x = std::max(1.0, std::round(lx / h)), cols_y = std::max(1.0, std::round(ly / h));
  const double layers = std::min(double(kMaxLayers), std::max(1.0, std::round(s_bl / std::sqrt(lx / cols_x * ly / cols_y))));
  if (!(cols_x * cols_y * layers <= kMaxBoundaryLayerNodes))
    throw Error(fmt::format("[boundary_layer] the grid over the {:.4g} x {:.4g} m top face would have {:.4g} x {:.4g} "
                            "columns x {:.0f} layers = {:.4g} nodes, more than the limit {:.0e}: raise cell_size_m "
                            "(now {:.4g} m) or use model = \"column\"",
                            lx, ly, cols_x, cols_y, layers, cols_x * cols_y * layers, kMaxBoundaryLayerNodes, h));
  const std::int64_t nx = static_cast<std::int64_t>(cols_x);
  const std::int64_t ny = static_cast<std::int64_t>(cols_y);
  const double hx = lx / nx, hy = ly / ny;
  const std::vector<double> dz = layer_thicknesses(s_bl, std::sqrt(hx * hy));
  const std::int64_t nz = static_cast<std::int64_t>(dz.size());
  const std::int64_t nodes = nx * ny * nz;
  g.links.resize(np + nodes);
  g.bulk.resize(np + nodes, 0.0);
  auto node = [&](std::int64_t i, std::int64_t j, std::int64_t k) { return np + (k * ny + j) * nx + i; };
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        std::int64_t a = node(i, j, k);
        if (i + 1 < nx) g.link(a, node(i + 1, j, k), c * hy * dz[k] / hx);
        if (j + 1 < ny) g.link(a, node(i, j + 1, k), c * hx * dz[k] / hy);
        if (k + 1 < nz) g.link(a, node(i, j, k + 1), c * hx * hy / (0.5 * (dz[k] + dz[k + 1])));
        if (k + 1 == nz) g.bulk[a] = c * hx * hy / (0.5 * dz[k]);
      }
  // A surface pore feeds the bottom layer over its open face, taken as a square of its open
  // area centred under the pore: each column it covers gets the share it covers, so the wet
  // rate does not depend on how the grid cuts the surface.
  for (std::int64_t p = 0; p < np; ++p) {
    if (!open[p]) continue;
    const auto& x = net.pore_centre[p];
    const double area = net.pore_surface_area[p], half = 0.5 * std::sqrt(area);
    const double g_total = c * area / (net.pore_surface_distance[p] + 0.5 * dz[0]);
    double x0 = std::clamp(x[0] - half, net.box_lo[0], net.box_hi[0] - 2 * half);
    double y0 = std::clamp(x[1] - half, net.box_lo[1], net.box_hi[1] - 2 * half);
    double x1 = std::min(x0 + 2 * half, net.box_hi[0]), y1 = std::min(y0 + 2 * half, net.box_hi[1]);
    x0 = std::max(x0, net.box_lo[0]);
    y0 = std::max(y0, net.box_lo[1]);
    const double covered = (x1 - x0) * (y1 - y0);
    auto col = [&](double v, double lo, double hcell, std::int64_t ncell) {
      return std::clamp<std::int64_t>(static_cast<std::int64_t>((v - lo) / hcell), 0, ncell - 1);
    };
    for (std::int64_t j = col(y0, net.box_lo[1], hy, ny); j <= col(y1, net.box_lo[1], hy, ny); ++j)
      for (std::int64_t i = col(x0, net.box_lo[0], hx, nx); i <= col(x1, net.box_lo[0], hx, nx); ++i) {
        double ox = std::min(x1, net.box_lo[0] + (i + 1) * hx) - std::max(x0, net.box_lo[0] + i * hx);
        double oy = std::min(y1, net.box_lo[1] + (j + 1) * hy) - std::max(y0, net.box_lo[1] + j * hy);
        if (ox > 0 && oy > 0) g.link(p, node(i, j, 0), g_total * ox * oy / covered);
      }
  }
  return {nodes, dz[0]};
}

}  // namespace poredry::drying
