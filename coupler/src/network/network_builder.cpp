// Regular triangulation of the packing (CGAL) -> pore network geometry.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_3.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/geometry.hpp"
#include "poredry/network.hpp"

namespace poredry {

double entry_pressure(EntryRadius m, double radius, double gamma) {
  if (!(radius > 0)) return std::numeric_limits<double>::infinity();
  return (m == EntryRadius::inscribed ? 2.0 : 1.0) * gamma / radius;
}

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::int64_t, K, CGAL::Regular_triangulation_vertex_base_3<K>>;
using Cb = CGAL::Triangulation_cell_base_with_info_3<std::int64_t, K, CGAL::Regular_triangulation_cell_base_3<K>>;
using Tds = CGAL::Triangulation_data_structure_3<Vb, Cb>;
using RT = CGAL::Regular_triangulation_3<K, Tds>;
namespace g = geometry;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The six faces of the sample box, f = 2 * axis + side (side 0: lo, 1: hi). Each face is a
// fictitious wall sphere so large that its surface is the face plane: the triangulation
// then connects every particle whose power cell reaches a face to that face, and the
// cells between the outer particles and the faces close the sample.
constexpr int kTopFace = 5;
constexpr std::int64_t kNoPore = -1;

using Box = g::SampleBox;

// A vertex of a cell: a particle or a wall.
struct Vertex {
  int face = -1;  // -1 for a particle
  std::int64_t index = -1;  // particle index
  Vec3 x{0, 0, 0};
  double r = 0;
  bool wall() const { return face >= 0; }
};

// Where vertex v sits as seen from point `from`: walls are at infinity along their normal.
Vec3 seen_from(const Vertex& v, const Vec3& from, const Box& box) {
  return v.wall() ? g::add(from, box.normal(v.face)) : v.x;
}

std::vector<Vec3> clipped_corners(const std::vector<Vertex>& real, const std::vector<int>& faces, const Box& box) {
  std::vector<Vec3> centres;
  for (const auto& v : real) centres.push_back(v.x);
  return g::clipped_corners(centres, faces, box);
}

double hull_volume(const std::vector<Vec3>& pts) {
  std::vector<K::Point_3> p;
  p.reserve(pts.size());
  for (const auto& q : pts) p.emplace_back(q[0], q[1], q[2]);
  if (p.size() < 4) return 0.0;
  // a flat set (a single particle layer between two walls) gives no closed hull: no volume
  CGAL::Surface_mesh<K::Point_3> mesh;
  CGAL::convex_hull_3(p.begin(), p.end(), mesh);
  if (CGAL::is_closed(mesh) && num_faces(mesh) >= 4) return std::abs(CGAL::Polygon_mesh_processing::volume(mesh));
  return 0.0;
}

// Entry radius of a throat bounded by particle discs and wall lines, all in one plane. A
// wall line is a disc so large (1e4 x the throat's size) that its curvature is negligible.
double throat_radius_with_walls(std::vector<Vec3> centre, std::vector<double> radius, const std::vector<Vec3>& wall_foot,
                                const std::vector<Vec3>& wall_normal, EntryRadius method) {
  double size = 0;
  for (std::size_t i = 0; i < centre.size(); ++i) size = std::max(size, radius[i]);
  for (const auto& f : wall_foot)
    for (const auto& c : centre) size = std::max(size, g::norm(g::sub(f, c)));
  const double big = 1e4 * size;
  for (std::size_t k = 0; k < wall_foot.size(); ++k) {
    centre.push_back(g::add(wall_foot[k], g::scale(wall_normal[k], big)));
    radius.push_back(big);
  }
  std::array<Vec3, 3> x{centre[0], centre[1], centre[2]};
  std::array<double, 3> r{radius[0], radius[1], radius[2]};
  double rins = g::inscribed_radius(x, r);
  if (!(rins > 0) || method == EntryRadius::inscribed) return rins;
  return g::msp_radius(x, r);
}


// A box wall as a line of a section in a plane with 2D axes u, v (unit, orthogonal) through
// origin o: the wall's trace, with its normal into the sample.
g::Line2 wall_line(int f, const Box& box, const Vec3& o, const Vec3& u, const Vec3& v) {
  const Vec3 inward = g::scale(Box::normal(f), -1.0);
  const Vec3 on_wall = box.project(f, o);
  g::Point2 n{g::dot(inward, u), g::dot(inward, v)};
  const double ln = std::hypot(n[0], n[1]);
  n = {n[0] / ln, n[1] / ln};
  const g::Point2 w{g::dot(g::sub(on_wall, o), u), g::dot(g::sub(on_wall, o), v)};
  return {n, n[0] * w[0] + n[1] * w[1]};
}

g::Point2 in_plane(const Vec3& x, const Vec3& o, const Vec3& u, const Vec3& v) {
  const Vec3 d = g::sub(x, o);
  return {g::dot(d, u), g::dot(d, v)};
}

// The face of a wall strip (two particles and wall f): the quadrilateral of the two centres
// and their feet on the wall, the particles' great-circle discs, the wall's trace.
g::Section strip_section(const Vertex& p, const Vertex& q, int f, const Box& box) {
  g::Section s;
  Vec3 u = g::sub(q.x, p.x);
  const double lu = g::norm(u);
  if (!(lu > 0)) return s;
  u = g::scale(u, 1.0 / lu);
  const Vec3 n = Box::normal(f);
  Vec3 v = g::sub(n, g::scale(u, g::dot(n, u)));
  const double lv = g::norm(v);
  if (!(lv > 0)) return s;  // the centres on one normal line: a face without area
  v = g::scale(v, 1.0 / lv);
  s.polygon = {in_plane(p.x, p.x, u, v), in_plane(q.x, p.x, u, v), in_plane(box.project(f, q.x), p.x, u, v),
               in_plane(box.project(f, p.x), p.x, u, v)};
  s.discs = {{s.polygon[0], p.r}, {s.polygon[1], q.r}};
  s.walls = {wall_line(f, box, p.x, u, v)};
  return s;
}

// The face of a box-edge cell (one particle in the corner of walls f0, f1): the rectangle
// between the centre, its feet and the edge, the particle's disc, the two walls' traces.
g::Section corner_section(const Vertex& p, int f0, int f1, const Box& box) {
  g::Section s;
  if (Box::axis(f0) == Box::axis(f1)) return s;  // opposite faces never meet: no face
  const Vec3 u = Box::normal(f0), v = Box::normal(f1);
  const double d0 = box.distance(f0, p.x), d1 = box.distance(f1, p.x);
  s.polygon = {{0.0, 0.0}, {d0, 0.0}, {d0, d1}, {0.0, d1}};
  s.discs = {{{0.0, 0.0}, p.r}};
  s.walls = {wall_line(f0, box, p.x, u, v), wall_line(f1, box, p.x, u, v)};
  return s;
}

// The open face of a surface pore on the top plane: the cell's clipped corners there, the
// particles' cross-sections by the plane (a point for one that does not reach it), and the
// traces of the side walls of the cell.
g::Section top_section(const std::vector<Vertex>& real, const std::vector<int>& faces, int top, const Box& box) {
  g::Section s;
  const int ax = Box::axis(top);
  Vec3 u{0, 0, 0}, v{0, 0, 0};
  u[(ax + 1) % 3] = 1;
  v[(ax + 2) % 3] = 1;
  const Vec3 o = box.project(top, real[0].x);
  std::vector<Vec3> centres;
  for (const auto& p : real) centres.push_back(p.x);
  std::vector<g::Point2> pts;
  for (const auto& c : g::clipped_corners(centres, faces, box))
    if (c[ax] == box.plane(top)) pts.push_back(in_plane(c, o, u, v));
  for (std::size_t i : g::convex_hull_2d(pts)) s.polygon.push_back(pts[i]);
  for (const auto& p : real) {
    const double h = box.distance(top, p.x);
    s.discs.push_back({in_plane(box.project(top, p.x), o, u, v), h < p.r ? std::sqrt(p.r * p.r - h * h) : 0.0});
  }
  for (int f : faces)
    if (Box::axis(f) != ax) s.walls.push_back(wall_line(f, box, o, u, v));
  return s;
}

// The regular triangulation of the particles (weight r^2, info = particle index) and the six
// wall spheres (info -1 - face). Wall spheres: radius 1e3 box diagonals, surface on the face
// plane; the sagitta over the face is 1/2000 of the diagonal, far below a particle radius.
void triangulate(const ParticleSet& ps, const Box& box, double diag, RT& rt) {
  std::vector<std::pair<RT::Weighted_point, std::int64_t>> pts;
  pts.reserve(ps.size() + 6);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const auto& c = ps.centre[i];
    pts.emplace_back(RT::Weighted_point(K::Point_3(c[0], c[1], c[2]), ps.radius[i] * ps.radius[i]),
                     static_cast<std::int64_t>(i));
  }
  const double big = 1e3 * diag;
  Vec3 mid = g::scale(g::add(box.lo, box.hi), 0.5);
  for (int f = 0; f < 6; ++f) {
    Vec3 c = g::add(box.project(f, mid), g::scale(box.normal(f), big));
    pts.emplace_back(RT::Weighted_point(K::Point_3(c[0], c[1], c[2]), big * big), -1 - f);
  }
  rt.insert(pts.begin(), pts.end());  // spatially sorted range insertion
  std::int64_t walls_present = 0;
  for (auto v = rt.finite_vertices_begin(); v != rt.finite_vertices_end(); ++v) walls_present += v->info() < 0;
  if (walls_present != 6) throw Error("internal: a box wall vanished from the triangulation");
}

double box_diagonal(const Box& box) {
  double diag = 0;
  for (int d = 0; d < 3; ++d) diag += (box.hi[d] - box.lo[d]) * (box.hi[d] - box.lo[d]);
  return std::sqrt(diag);
}

// One pass over the triangulation's cells makes the pores, a second over their facets the
// throats; each kind of cell or facet (interior, against walls, on the open top) has its own
// geometry function, and the counters of every approximation taken go to the report.
class NetworkBuilder {
 public:
  NetworkBuilder(const ParticleSet& ps, const NetworkOptions& opt, const Box& box, NetworkReport& rep)
      : ps_(ps), opt_(opt), box_(box), rep_(rep) {}

  void add_pores(RT& rt, Network& net);
  void add_throats(const RT& rt, Network& net);

 private:
  struct CellVolumes {
    double region = 0;   // the cell's volume (clipped to the box for a wall cell)
    double sectors = 0;  // the particles' solid angle sectors inside it
    double addback = 0;  // overlaps the sectors subtracted twice
    Vec3 centre{0, 0, 0};
  };
  struct OpenFace {
    double area = 0, distance = 0, entry_pressure = std::numeric_limits<double>::infinity();
  };
  struct ThroatShape {
    double void_area = 0, raw_area = 0, inscribed = 0, msp = 0;
    Vec3 plane_point{0, 0, 0}, plane_normal{0, 0, 0};  // the facet's plane (normal 0: unknown)
  };

  Vertex vertex_of(RT::Vertex_handle v) const;
  CellVolumes interior_cell(const std::array<Vertex, 4>& v);
  CellVolumes wall_cell(const std::array<Vertex, 4>& v, const std::vector<Vertex>& real, const std::vector<int>& faces) const;
  OpenFace open_top(const std::vector<Vertex>& real, const std::vector<int>& faces, const Vec3& centre);
  ThroatShape interior_throat(const std::vector<Vertex>& real) const;
  ThroatShape wall_throat(const std::vector<Vertex>& real, const std::vector<int>& faces) const;
  double floored_length(double len, const std::vector<Vertex>& real);
  double entry_radius(double inscribed, double msp);
  double constriction(const g::Section& s, bool* edge_bounded = nullptr) const;

  const ParticleSet& ps_;
  const NetworkOptions& opt_;
  const Box& box_;
  NetworkReport& rep_;
};

Vertex NetworkBuilder::vertex_of(RT::Vertex_handle v) const {
  Vertex out;
  std::int64_t i = v->info();
  if (i < 0) {
    out.face = static_cast<int>(-1 - i);
  } else {
    out.index = i;
    out.x = ps_.centre[i];
    out.r = ps_.radius[i];
  }
  return out;
}

// A throat shorter than a fraction of its particles' mean radius (a nearly flat cell pair)
// would give a near-infinite vapour conductance: floor it.
double NetworkBuilder::floored_length(double len, const std::vector<Vertex>& real) {
  double rmean = 0;
  for (const auto& p : real) rmean += p.r / real.size();
  double lo = opt_.length_floor_fraction * rmean;
  if (len < lo) {
    ++rep_.floored_lengths;
    return lo;
  }
  return len;
}

// The constriction of a throat's section; counts those whose tangent circle would leave the
// face (obtuse facets), where the face's edges bound it.
double NetworkBuilder::constriction(const g::Section& s, bool* edge_bounded) const {
  const g::Circle2 t = g::tangent_circle(s);
  if (edge_bounded) *edge_bounded = !(t.r > 0);
  if (t.r > 0) return t.r;
  const g::Circle2 c = g::largest_open_circle(s);
  if (c.r > 0) ++rep_.edge_bounded_throats;
  return c.r;
}

double NetworkBuilder::entry_radius(double inscribed, double msp) {
  if (!(inscribed > 0)) {
    ++rep_.closed_throats;
    return 0.0;
  }
  if (opt_.entry_radius == EntryRadius::inscribed) return inscribed;
  if (msp >= inscribed) ++rep_.msp_fallbacks;
  return msp;
}

// docs/theory.md §2.2: tetrahedron less the four sphere sectors, lenses added back.
NetworkBuilder::CellVolumes NetworkBuilder::interior_cell(const std::array<Vertex, 4>& v) {
  CellVolumes out;
  std::array<Vec3, 4> x{v[0].x, v[1].x, v[2].x, v[3].x};
  std::array<double, 4> r{v[0].r, v[1].r, v[2].r, v[3].r};
  g::CellVoid cv = g::cell_void(x, r);
  if (cv.sector_crosses_face) ++rep_.cells_sector_crossing;
  out.region = cv.tet_volume;
  out.sectors = cv.sector_sum;
  out.addback = cv.lens_addback;
  if (!g::power_centre(x, r, out.centre)) {
    out.centre = g::scale(g::add(g::add(x[0], x[1]), g::add(x[2], x[3])), 0.25);
    ++rep_.flat_cells;
  }
  return out;
}

// A cell with wall vertices: the region between its particles and their feet on the walls.
NetworkBuilder::CellVolumes NetworkBuilder::wall_cell(const std::array<Vertex, 4>& v, const std::vector<Vertex>& real,
                                                      const std::vector<int>& faces) const {
  CellVolumes out;
  auto corners = clipped_corners(real, faces, box_);
  if (faces.size() == 1) {
    // a truncated prism between three centres and their feet: shadow area x mean height
    int f = faces[0];
    std::array<Vec3, 3> foot{box_.project(f, real[0].x), box_.project(f, real[1].x), box_.project(f, real[2].x)};
    double shadow = 0.5 * g::norm(g::cross(g::sub(foot[1], foot[0]), g::sub(foot[2], foot[0])));
    out.region = shadow * (box_.distance(f, real[0].x) + box_.distance(f, real[1].x) + box_.distance(f, real[2].x)) / 3.0;
  } else {
    out.region = hull_volume(corners);
  }
  for (const auto& p : corners) out.centre = g::add(out.centre, p);
  out.centre = g::scale(out.centre, 1.0 / corners.size());
  for (int a = 0; a < 4; ++a) {
    if (v[a].wall()) continue;
    std::array<Vec3, 3> o;
    for (int k = 0, m = 0; k < 4; ++k)
      if (k != a) o[m++] = seen_from(v[k], v[a].x, box_);
    out.sectors += g::solid_angle(v[a].x, o[0], o[1], o[2]) * std::pow(v[a].r, 3) / 3.0;
  }
  // overlaps subtracted twice: pair lenses (particle-particle edges) and the caps that
  // reach past a wall (particle-wall edges), each shared by dihedral angle
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) {
      if (v[a].wall() && v[b].wall()) continue;
      const Vertex& p = v[a].wall() ? v[b] : v[a];
      const Vertex& q = v[a].wall() ? v[a] : v[b];
      double overlap = q.wall() ? g::cap_volume(p.r, box_.distance(q.face, p.x))
                                : g::lens_volume(p.r, q.r, g::norm(g::sub(q.x, p.x)));
      if (overlap <= 0) continue;
      std::array<Vec3, 2> other;
      for (int k = 0, m = 0; k < 4; ++k)
        if (k != a && k != b) other[m++] = seen_from(v[k], p.x, box_);
      double dih = g::dihedral_angle(p.x, seen_from(q, p.x, box_), other[0], other[1]);
      out.addback += overlap * dih / (2.0 * M_PI);
    }
  return out;
}

// The cell's face on the top plane, less the particles' cross-sections: where the cell
// meets the air (docs/theory.md §2).
NetworkBuilder::OpenFace NetworkBuilder::open_top(const std::vector<Vertex>& real, const std::vector<int>& faces,
                                                  const Vec3& centre) {
  OpenFace out;
  std::vector<Vec3> centres;
  std::vector<double> radii;
  std::vector<Vec3> disc_c;
  std::vector<double> disc_r;
  for (const auto& p : real) {
    centres.push_back(p.x);
    radii.push_back(p.r);
    const double h = box_.distance(kTopFace, p.x);
    disc_c.push_back(box_.project(kTopFace, p.x));
    disc_r.push_back(h < p.r ? std::sqrt(p.r * p.r - h * h) : 0.0);
  }
  const g::PlaneFace open = g::plane_face(centres, radii, faces, kTopFace, box_);  // the forces' top face too
  out.area = std::max(open.area - open.solid_area(), 0.0);
  std::vector<Vec3> wall_foot, wall_n;
  Vec3 ref = box_.project(kTopFace, real[0].x);
  for (int f : faces)
    if (f != kTopFace) {
      wall_foot.push_back(box_.project(f, ref));
      wall_n.push_back(box_.normal(f));
    }
  bool edge_bounded = false;
  const double rins = constriction(top_section(real, faces, kTopFace, box_), &edge_bounded);
  double rmsp = rins;  // as for wall faces: the inscribed radius where the tangent circle leaves the face
  if (opt_.entry_radius == EntryRadius::msp && rins > 0 && !edge_bounded && disc_c.size() + wall_foot.size() >= 3)
    rmsp = std::min(rins, throat_radius_with_walls(disc_c, disc_r, wall_foot, wall_n, EntryRadius::msp));
  const double rad = entry_radius(rins, rmsp);
  out.distance = floored_length(box_.distance(kTopFace, centre), real);
  out.entry_pressure = entry_pressure(opt_.entry_radius, rad, opt_.surface_tension_N_m);
  ++rep_.surface_facets;
  return out;
}

void NetworkBuilder::add_pores(RT& rt, Network& net) {
  std::int64_t index = 0;
  for (auto c = rt.finite_cells_begin(); c != rt.finite_cells_end(); ++c) {
    std::array<Vertex, 4> v;
    std::vector<Vertex> real;
    std::vector<int> faces;
    for (int k = 0; k < 4; ++k) {
      v[k] = vertex_of(c->vertex(k));
      if (v[k].wall())
        faces.push_back(v[k].face);
      else
        real.push_back(v[k]);
    }
    if (real.empty()) {  // a cell of walls only lies outside the box
      c->info() = kNoPore;
      continue;
    }
    c->info() = index++;
    std::array<std::int64_t, 4> ids;
    std::uint8_t wall_mask = 0;
    for (int k = 0; k < 4; ++k) {
      ids[k] = v[k].wall() ? -1 : ps_.id[v[k].index];
      if (v[k].wall()) wall_mask |= static_cast<std::uint8_t>(1u << v[k].face);
    }
    const CellVolumes cell = faces.empty() ? interior_cell(v) : wall_cell(v, real, faces);
    if (cell.addback > 0) ++rep_.cells_with_overlap;
    double vol = cell.region - cell.sectors + cell.addback;
    if (vol < opt_.min_cell_porosity * cell.region || !(vol > 0)) {
      vol = std::max(opt_.min_cell_porosity * cell.region, 0.0);
      ++rep_.cells_clamped;
    }
    net.hull_volume += cell.region;
    net.solid_volume += cell.sectors - cell.addback;
    net.void_volume += vol;
    net.pore_volume.push_back(vol);
    net.pore_centre.push_back(cell.centre);
    net.pore_spheres.push_back(ids);
    net.pore_walls.push_back(wall_mask);

    const bool top = std::find(faces.begin(), faces.end(), kTopFace) != faces.end();
    const OpenFace open = top ? open_top(real, faces, cell.centre) : OpenFace{};
    net.pore_surface.push_back(top ? 1 : 0);
    net.pore_surface_area.push_back(open.area);
    net.pore_surface_distance.push_back(open.distance);
    net.pore_surface_entry_pressure.push_back(open.entry_pressure);
  }
}

NetworkBuilder::ThroatShape NetworkBuilder::interior_throat(const std::vector<Vertex>& real) const {
  ThroatShape out;
  std::array<Vec3, 3> x{real[0].x, real[1].x, real[2].x};
  std::array<double, 3> r{real[0].r, real[1].r, real[2].r};
  g::FacetGeometry fg = g::facet_geometry(x, r);
  out.void_area = fg.void_area;
  out.raw_area = fg.raw_void_area;
  out.inscribed = constriction(g::facet_section(x, r));
  if (opt_.entry_radius == EntryRadius::msp && out.inscribed > 0) out.msp = g::msp_radius(x, r);
  out.plane_point = x[0];
  out.plane_normal = g::cross(g::sub(x[1], x[0]), g::sub(x[2], x[0]));
  return out;
}

// A strip between particles and walls, bounded by the centres and their feet.
NetworkBuilder::ThroatShape NetworkBuilder::wall_throat(const std::vector<Vertex>& real,
                                                        const std::vector<int>& faces) const {
  ThroatShape out;
  double area;
  double sector = 0, segment = 0, lens = 0;
  if (real.size() == 2) {  // the face the forces see too (geometry::strip_face)
    const Vertex &p = real[0], &q = real[1];
    int f = faces[0];
    const g::WallFace w = g::strip_face(p.x, q.x, f, box_);
    area = w.area;
    sector = 0.5 * w.angle[0] * p.r * p.r + 0.5 * w.angle[1] * q.r * q.r;
    lens = 0.5 * g::lens_area(p.r, q.r, g::norm(g::sub(q.x, p.x)));
    segment = 0.5 * (g::segment_area(p.r, box_.distance(f, p.x)) + g::segment_area(q.r, box_.distance(f, q.x)));
  } else {  // one particle in the corner of two walls (a box edge)
    const Vertex& p = real[0];
    const g::WallFace w = g::corner_face(p.x, faces[0], faces[1], box_);
    area = w.area;
    sector = 0.5 * w.angle[0] * p.r * p.r;
    segment = 0.5 * (g::segment_area(p.r, box_.distance(faces[0], p.x)) + g::segment_area(p.r, box_.distance(faces[1], p.x)));
  }
  out.raw_area = area - sector;
  out.void_area = std::max(0.0, out.raw_area + lens + segment);
  std::vector<Vec3> cen, foot, nrm;
  std::vector<double> rad;
  for (const auto& p : real) {
    cen.push_back(p.x);
    rad.push_back(p.r);
  }
  for (int f : faces) {
    foot.push_back(box_.project(f, real[0].x));
    nrm.push_back(box_.normal(f));
  }
  bool edge_bounded = false;
  out.inscribed = constriction(real.size() == 2 ? strip_section(real[0], real[1], faces[0], box_)
                                                : corner_section(real[0], faces[0], faces[1], box_),
                               &edge_bounded);
  // MS-P of a wall face is the balance of the triangle its solids span (a wall a disc of
  // negligible curvature); where the tangent circle leaves the face, that triangle is not
  // the face, and the inscribed radius stands in (an MS-P fallback)
  if (opt_.entry_radius == EntryRadius::msp && out.inscribed > 0)
    out.msp = edge_bounded ? out.inscribed
                           : std::min(out.inscribed, throat_radius_with_walls(cen, rad, foot, nrm, EntryRadius::msp));
  if (real.size() == 2) {  // the strip face: through both centres, along the wall's normal
    out.plane_point = real[0].x;
    out.plane_normal = g::cross(g::sub(real[1].x, real[0].x), box_.normal(faces[0]));
  }  // a box-edge corner facet: no plane taken, the length is split in half
  return out;
}

// Where the line between the two pore centres crosses the facet's plane, as the fraction t
// of the way from a to b, kept in [0.05, 0.95]: a power centre may lie outside its cell (an
// obtuse cell), and a meniscus is never at a pore's centre. Half-way when the plane is
// unknown or parallel to the line.
double facet_fraction(const Vec3& a, const Vec3& b, const Vec3& point, const Vec3& normal) {
  const double along = g::dot(normal, g::sub(b, a));
  if (!(std::abs(along) > 1e-12 * g::norm(normal) * g::norm(g::sub(b, a)))) return 0.5;
  return std::clamp(g::dot(normal, g::sub(point, a)) / along, 0.05, 0.95);
}

void NetworkBuilder::add_throats(const RT& rt, Network& net) {
  for (auto c = rt.finite_cells_begin(); c != rt.finite_cells_end(); ++c) {
    const std::int64_t a = c->info();
    if (a == kNoPore) continue;
    for (int i = 0; i < 4; ++i) {
      auto nb = c->neighbor(i);
      if (rt.is_infinite(nb) || nb->info() == kNoPore) {
        ++rep_.wall_facets;
        continue;
      }
      const std::int64_t b = nb->info();
      if (b < a) continue;  // each facet once
      std::vector<Vertex> real;
      std::vector<int> faces;
      for (int k = 0; k < 3; ++k) {
        Vertex w = vertex_of(c->vertex((i + 1 + k) & 3));
        if (w.wall())
          faces.push_back(w.face);
        else
          real.push_back(w);
      }
      const ThroatShape shape = faces.empty() ? interior_throat(real) : wall_throat(real, faces);
      double len = floored_length(g::norm(g::sub(net.pore_centre[a], net.pore_centre[b])), real);
      double rad = entry_radius(shape.inscribed, shape.msp);
      const double t = facet_fraction(net.pore_centre[a], net.pore_centre[b], shape.plane_point, shape.plane_normal);
      net.throat_centre_to_facet.push_back({t * len, len - t * len});
      net.throat_conns.push_back({a, b});
      net.throat_area.push_back(shape.void_area);
      net.throat_facet_void_area.push_back(shape.raw_area);
      net.throat_radius.push_back(rad);
      net.throat_length.push_back(len);
      net.throat_entry_pressure.push_back(entry_pressure(opt_.entry_radius, rad, opt_.surface_tension_N_m));
    }
  }
}

void check_inputs(const ParticleSet& ps, const NetworkOptions& opt, const Box& box) {
  if (ps.size() < 1) throw Error("a pore network needs particles; the packing is empty");
  if (!(opt.surface_tension_N_m > 0)) throw Error("surface tension must be positive");
  validate(ps, "the packing");
  for (int d = 0; d < 3; ++d)
    if (!(box.hi[d] > box.lo[d])) throw Error(fmt::format("the sample box is empty along {}", "xyz"[d]));
}

void record_options(const NetworkOptions& opt, Network& net) {
  net.attributes["entry_radius"] = to_string(opt.entry_radius);
  net.attributes["surface_tension_N_m"] = fmt::format("{}", opt.surface_tension_N_m);
  net.attributes["min_cell_porosity"] = fmt::format("{}", opt.min_cell_porosity);
  net.attributes["length_floor_fraction"] = fmt::format("{}", opt.length_floor_fraction);
  net.attributes["top"] = to_string(opt.top);
  net.attributes["boundary"] =
      "six fictitious wall spheres on the box faces; cells with the top wall are surface pores open to the air, "
      "the other faces are zero-flux";
}

}  // namespace

double aggregate_surface(const ParticleSet& ps) {
  const std::size_t n = ps.size();
  if (n == 0) return 0.0;
  std::vector<double> tops(n);
  for (std::size_t i = 0; i < n; ++i) tops[i] = ps.centre[i][2] + ps.radius[i];
  std::sort(tops.begin(), tops.end());
  const double x = 0.99 * static_cast<double>(n - 1);
  const std::size_t k = static_cast<std::size_t>(x);
  return k + 1 < n ? tops[k] + (x - static_cast<double>(k)) * (tops[k + 1] - tops[k]) : tops[k];
}

ParticleSet network_sample(const ParticleSet& packing, SampleTop top, SampleCut* cut) {
  SampleCut c;
  c.box_top_m = packing.box_hi[2];
  c.surface_m = aggregate_surface(packing);
  for (double r : packing.radius) c.mean_radius_m += r / static_cast<double>(packing.size());
  ParticleSet s;
  if (top == SampleTop::lid || packing.size() == 0) {
    s = packing;
  } else {
    s.box_lo = packing.box_lo;
    s.box_hi = packing.box_hi;
    // never above the box: a packing pressed against its lid has its tops at the lid
    s.box_hi[2] = std::min(c.surface_m, packing.box_hi[2]);
    s.timestep = packing.timestep;
    for (std::size_t i = 0; i < packing.size(); ++i) {
      if (packing.centre[i][2] >= s.box_hi[2]) {  // on the surface, in the air: no pore of the sample
        ++c.left_out;
        continue;
      }
      s.id.push_back(packing.id[i]);
      s.type.push_back(packing.type[i]);
      s.centre.push_back(packing.centre[i]);
      s.radius.push_back(packing.radius[i]);
    }
  }
  if (cut) *cut = c;
  return s;
}

struct PoreLocator::Impl {
  RT rt;
};

Network build_network(const ParticleSet& ps, const NetworkOptions& opt, NetworkReport* report_out,
                      std::unique_ptr<PoreLocator>* locator) {
  const Box box{ps.box_lo, ps.box_hi};
  check_inputs(ps, opt, box);
  NetworkReport rep;
  rep.particles = static_cast<std::int64_t>(ps.size());

  auto t0 = std::chrono::steady_clock::now();
  RT rt;
  triangulate(ps, box, box_diagonal(box), rt);
  rep.hidden_spheres = static_cast<std::int64_t>(ps.size()) - (static_cast<std::int64_t>(rt.number_of_vertices()) - 6);
  rep.seconds_triangulation = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  Network net;
  net.box_lo = ps.box_lo;
  net.box_hi = ps.box_hi;
  net.hidden_spheres = rep.hidden_spheres;
  NetworkBuilder builder(ps, opt, box, rep);
  builder.add_pores(rt, net);
  builder.add_throats(rt, net);
  rep.seconds_geometry = seconds_since(t0);
  record_options(opt, net);

  // a backstop behind the particle checks: what comes out must be a porous solid
  const double porosity = net.void_volume / net.hull_volume;
  if (!(porosity > 0 && porosity < 1) || !(net.solid_volume > 0) || !std::isfinite(net.hull_volume))
    throw Error(fmt::format("the network of the packing is not a porous solid (porosity {}, solid volume {} m^3, hull "
                            "{} m^3): are the particles inside the box, and the box larger than a particle?",
                            porosity, net.solid_volume, net.hull_volume));
  net.validate("the network built from the packing");
  if (report_out) *report_out = rep;
  if (locator) {  // add_pores left each cell's pore index in its info, as PoreLocator matches them
    locator->reset(new PoreLocator());
    (*locator)->impl_->rt.swap(rt);
  }
  return net;
}

}  // namespace poredry

namespace poredry {

std::array<std::int64_t, 4> pore_key(const Network& net, std::size_t p) {
  std::array<std::int64_t, 4> key = net.pore_spheres[p];
  std::uint8_t mask = net.pore_walls.empty() ? 0 : net.pore_walls[p];
  int f = 0;
  for (auto& k : key)
    if (k < 0) {
      while (f < 6 && !(mask & (1u << f))) ++f;
      k = -1 - f++;
    }
  std::sort(key.begin(), key.end());
  return key;
}

PoreLocator::PoreLocator(const ParticleSet& ps, const Network& net) : impl_(std::make_unique<Impl>()) {
  const Box box{net.box_lo, net.box_hi};
  triangulate(ps, box, box_diagonal(box), impl_->rt);
  std::map<std::array<std::int64_t, 4>, std::int64_t> index;
  for (std::size_t p = 0; p < net.n_pores(); ++p) index[pore_key(net, p)] = static_cast<std::int64_t>(p);
  for (auto c = impl_->rt.finite_cells_begin(); c != impl_->rt.finite_cells_end(); ++c) {
    std::array<std::int64_t, 4> key;
    for (int k = 0; k < 4; ++k) {
      std::int64_t i = c->vertex(k)->info();
      key[k] = i < 0 ? i : ps.id[i];
    }
    std::sort(key.begin(), key.end());
    auto it = index.find(key);
    c->info() = it == index.end() ? kNoPore : it->second;
  }
}

PoreLocator::PoreLocator() : impl_(std::make_unique<Impl>()) {}
PoreLocator::~PoreLocator() = default;

std::int64_t PoreLocator::locate(const Vec3& x) const {
  auto c = impl_->rt.locate(RT::Weighted_point(K::Point_3(x[0], x[1], x[2]), 0.0));
  if (impl_->rt.is_infinite(c)) return kNoPore;
  return c->info();
}

}  // namespace poredry
