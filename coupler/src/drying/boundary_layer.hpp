#pragma once
// The boundary layer between the sample's top face and the bulk air (docs/theory.md §3.3):
// its links to the vapour graph, as columns (one resistance per surface pore) or as a grid of
// gas nodes over the top face.
#include <cstdint>
#include <utility>
#include <vector>

#include "poredry/network.hpp"

namespace poredry::drying {

// The vapour graph while it is built: per node its links (neighbour, conductance) and its
// conductance to the bulk air (kg/s per unit of u).
struct VapourLinks {
  std::vector<std::vector<std::pair<std::int64_t, double>>> links;
  std::vector<double> bulk;
  void link(std::int64_t a, std::int64_t b, double g) {
    links[a].push_back({b, g});
    links[b].push_back({a, g});
  }
};

// Layer thicknesses of the grid over a layer of thickness s_bl with lateral cell size h:
// cubic cells (thickness h) while that takes at most kMaxLayers layers; a thicker layer gets
// kMaxLayers layers, the first about h thick, growing by a constant ratio so that the fine
// cells sit where the surface pores feed the layer.
inline constexpr int kMaxLayers = 60;
std::vector<double> layer_thicknesses(double s_bl, double h);

// column: surface pore p (open[p]) -> its open face -> through the layer, c A / (d + s_bl).
void add_boundary_layer_columns(const Network& net, const std::vector<std::uint8_t>& open, double c, double s_bl,
                                VapourLinks& g);

// grid: square columns of side about cell_size_m over the top face, layers from
// layer_thicknesses, the top layer linked to the bulk air; returns the number of grid nodes
// (numbered after the pores) and the bottom layer's thickness. Refuses a grid of more than
// kMaxBoundaryLayerNodes.
struct BoundaryLayerGrid {
  std::int64_t nodes = 0;
  double first_layer_m = 0;
};
BoundaryLayerGrid add_boundary_layer_grid(const Network& net, const std::vector<std::uint8_t>& open, double c, double s_bl,
                                     double cell_size_m, VapourLinks& g);

}  // namespace poredry::drying
