// Regular triangulation of the packing (CGAL) -> pore network geometry.
#include <chrono>
#include <cmath>
#include <limits>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_3.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/geometry.hpp"
#include "poredry/network.hpp"

namespace poredry {

EntryRadius parse_entry_radius(const std::string& name) {
  if (name == "inscribed") return EntryRadius::inscribed;
  if (name == "msp") return EntryRadius::msp;
  throw Error(fmt::format("entry radius method '{}' is unknown: use \"inscribed\" or \"msp\"", name));
}

std::string to_string(EntryRadius m) { return m == EntryRadius::inscribed ? "inscribed" : "msp"; }

double entry_pressure(EntryRadius m, double radius, double gamma) {
  if (!(radius > 0)) return std::numeric_limits<double>::infinity();
  return (m == EntryRadius::inscribed ? 2.0 : 1.0) * gamma / radius;
}

void Network::validate(const std::string& source) const {
  const std::size_t np = n_pores(), nt = n_throats();
  auto check = [&](std::size_t n, std::size_t want, const char* name) {
    if (n != want) throw Error(fmt::format("{}: {} has {} rows, expected {}", source, name, n, want));
  };
  check(pore_centre.size(), np, "pore.centre");
  check(pore_spheres.size(), np, "pore.spheres");
  check(pore_surface.size(), np, "pore.surface");
  check(pore_surface_area.size(), np, "pore.surface_area");
  check(pore_surface_distance.size(), np, "pore.surface_distance");
  check(pore_surface_entry_pressure.size(), np, "pore.surface_entry_pressure");
  check(throat_area.size(), nt, "throat.area");
  check(throat_radius.size(), nt, "throat.radius");
  check(throat_length.size(), nt, "throat.length");
  check(throat_entry_pressure.size(), nt, "throat.entry_pressure");
  if (!throat_facet_void_area.empty()) check(throat_facet_void_area.size(), nt, "throat.facet_void_area");
  for (std::size_t t = 0; t < nt; ++t)
    for (auto p : throat_conns[t])
      if (p < 0 || static_cast<std::size_t>(p) >= np)
        throw Error(fmt::format("{}: throat.conns row {} names pore {}, but there are {} pores", source, t, p, np));
  for (std::size_t p = 0; p < np; ++p)
    if (!(pore_volume[p] >= 0) || !std::isfinite(pore_volume[p]))
      throw Error(fmt::format("{}: pore.volume[{}] = {} (volumes must be finite and >= 0)", source, p, pore_volume[p]));
  for (std::size_t t = 0; t < nt; ++t)
    if (!(throat_length[t] > 0) || !(throat_area[t] >= 0))
      throw Error(fmt::format("{}: throat {} has length {} and area {} (need length > 0, area >= 0)", source, t,
                              throat_length[t], throat_area[t]));
}

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::int64_t, K, CGAL::Regular_triangulation_vertex_base_3<K>>;
using Cb = CGAL::Triangulation_cell_base_with_info_3<std::int64_t, K, CGAL::Regular_triangulation_cell_base_3<K>>;
using Tds = CGAL::Triangulation_data_structure_3<Vb, Cb>;
using RT = CGAL::Regular_triangulation_3<K, Tds>;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

Network build_network(const ParticleSet& ps, const NetworkOptions& opt, NetworkReport* report_out) {
  namespace g = geometry;
  NetworkReport rep;
  rep.particles = static_cast<std::int64_t>(ps.size());
  if (ps.size() < 4) throw Error(fmt::format("a pore network needs at least 4 particles, the packing has {}", ps.size()));
  if (!(opt.surface_tension_N_m > 0)) throw Error("surface tension must be positive");

  auto t0 = std::chrono::steady_clock::now();
  std::vector<std::pair<RT::Weighted_point, std::int64_t>> pts;
  pts.reserve(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const auto& c = ps.centre[i];
    pts.emplace_back(RT::Weighted_point(K::Point_3(c[0], c[1], c[2]), ps.radius[i] * ps.radius[i]),
                     static_cast<std::int64_t>(i));
  }
  RT rt;
  rt.insert(pts.begin(), pts.end());  // spatially sorted range insertion
  if (rt.dimension() < 3)
    throw Error(fmt::format("the {} particle centres are coplanar or collinear: no 3-D pore network exists", ps.size()));
  rep.hidden_spheres = static_cast<std::int64_t>(ps.size()) - static_cast<std::int64_t>(rt.number_of_vertices());
  rep.seconds_triangulation = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  Network net;
  net.box_lo = ps.box_lo;
  net.box_hi = ps.box_hi;
  net.hidden_spheres = rep.hidden_spheres;
  const std::size_t nc = rt.number_of_finite_cells();
  net.pore_volume.reserve(nc);
  net.pore_centre.reserve(nc);
  net.pore_spheres.reserve(nc);
  net.pore_surface.assign(nc, 0);
  net.pore_surface_area.assign(nc, 0.0);
  net.pore_surface_distance.assign(nc, 0.0);
  net.pore_surface_entry_pressure.assign(nc, std::numeric_limits<double>::infinity());

  auto vertex_data = [&](RT::Vertex_handle v, Vec3& x, double& r) {
    std::int64_t i = v->info();
    x = ps.centre[i];
    r = ps.radius[i];
    return i;
  };

  std::int64_t index = 0;
  for (auto c = rt.finite_cells_begin(); c != rt.finite_cells_end(); ++c) {
    c->info() = index++;
    std::array<Vec3, 4> x;
    std::array<double, 4> r;
    std::array<std::int64_t, 4> ids;
    for (int k = 0; k < 4; ++k) ids[k] = ps.id[vertex_data(c->vertex(k), x[k], r[k])];
    g::CellVoid cv = g::cell_void(x, r);
    if (cv.lens_addback > 0) ++rep.cells_with_overlap;
    if (cv.sector_crosses_face) ++rep.cells_sector_crossing;
    double v = cv.void_volume;
    if (v < opt.min_cell_porosity * cv.tet_volume) {
      v = opt.min_cell_porosity * cv.tet_volume;
      ++rep.cells_clamped;
    }
    Vec3 centre;
    if (!g::power_centre(x, r, centre)) {
      centre = g::scale(g::add(g::add(x[0], x[1]), g::add(x[2], x[3])), 0.25);
      ++rep.flat_cells;
    }
    net.hull_volume += cv.tet_volume;
    net.solid_volume += cv.sector_sum - cv.lens_addback;
    net.void_volume += v;
    net.pore_volume.push_back(v);
    net.pore_centre.push_back(centre);
    net.pore_spheres.push_back(ids);
  }

  const double gamma = opt.surface_tension_N_m;
  auto length_floor = [&](const std::array<double, 3>& r) {
    return opt.length_floor_fraction * (r[0] + r[1] + r[2]) / 3.0;
  };
  auto throat_radius = [&](const std::array<Vec3, 3>& x, const std::array<double, 3>& r) {
    double rins = g::inscribed_radius(x, r);
    if (!(rins > 0)) {
      ++rep.closed_throats;
      return 0.0;
    }
    if (opt.entry_radius == EntryRadius::inscribed) return rins;
    double rm = g::msp_radius(x, r);
    if (rm >= rins) ++rep.msp_fallbacks;
    return rm;
  };

  for (auto c = rt.finite_cells_begin(); c != rt.finite_cells_end(); ++c) {
    const std::int64_t a = c->info();
    for (int i = 0; i < 4; ++i) {
      auto nb = c->neighbor(i);
      const bool hull = rt.is_infinite(nb);
      if (!hull && nb->info() < a) continue;  // each interior facet once
      std::array<Vec3, 3> x;
      std::array<double, 3> r;
      for (int k = 0; k < 3; ++k) vertex_data(c->vertex((i + 1 + k) & 3), x[k], r[k]);
      g::FacetGeometry fg = g::facet_geometry(x, r);
      if (hull) {
        // outward: away from the cell's vertex opposite the facet
        Vec3 xo;
        double ro;
        vertex_data(c->vertex(i), xo, ro);
        Vec3 n = fg.normal;
        if (g::dot(n, g::sub(xo, x[0])) > 0) n = g::scale(n, -1.0);
        const bool top = n[2] > 0 && n[2] >= std::abs(n[0]) && n[2] >= std::abs(n[1]);
        if (!top) {
          ++rep.wall_facets;
          continue;
        }
        ++rep.surface_facets;
        double dist = std::abs(g::dot(n, g::sub(net.pore_centre[a], x[0])));
        if (dist < length_floor(r)) {
          dist = length_floor(r);
          ++rep.floored_lengths;
        }
        double pe = entry_pressure(opt.entry_radius, throat_radius(x, r), gamma);
        if (!net.pore_surface[a]) net.pore_surface_distance[a] = dist;
        net.pore_surface[a] = 1;
        net.pore_surface_area[a] += fg.void_area;
        net.pore_surface_distance[a] = std::min(net.pore_surface_distance[a], dist);
        net.pore_surface_entry_pressure[a] = std::min(net.pore_surface_entry_pressure[a], pe);
        continue;
      }
      const std::int64_t b = nb->info();
      double len = g::norm(g::sub(net.pore_centre[a], net.pore_centre[b]));
      if (len < length_floor(r)) {
        len = length_floor(r);
        ++rep.floored_lengths;
      }
      double rad = throat_radius(x, r);
      net.throat_conns.push_back({a, b});
      net.throat_area.push_back(fg.void_area);
      net.throat_facet_void_area.push_back(fg.raw_void_area);
      net.throat_radius.push_back(rad);
      net.throat_length.push_back(len);
      net.throat_entry_pressure.push_back(entry_pressure(opt.entry_radius, rad, gamma));
    }
  }
  rep.seconds_geometry = seconds_since(t0);

  net.attributes["entry_radius"] = to_string(opt.entry_radius);
  net.attributes["surface_tension_N_m"] = fmt::format("{}", gamma);
  net.attributes["min_cell_porosity"] = fmt::format("{}", opt.min_cell_porosity);
  net.attributes["length_floor_fraction"] = fmt::format("{}", opt.length_floor_fraction);
  net.attributes["boundary"] =
      "convex hull of the sphere centres; hull facets facing +z are open, the others zero-flux";
  if (report_out) *report_out = rep;
  return net;
}

}  // namespace poredry
