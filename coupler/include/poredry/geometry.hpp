#pragma once
// Closed-form geometry of one tetrahedral cell and one triangular facet of the regular
// triangulation (docs/theory.md §2). Pure functions: the exact tests call them directly.
#include <array>

#include "poredry/particles.hpp"

namespace poredry::geometry {

inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline Vec3 scale(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(const Vec3& a);

// |det(x2-x1, x3-x1, x4-x1)| / 6
double tetrahedron_volume(const Vec3& x1, const Vec3& x2, const Vec3& x3, const Vec3& x4);

// Solid angle at apex o of the trihedron spanned by a, b, c (Van Oosterom-Strackee), sr.
double solid_angle(const Vec3& o, const Vec3& a, const Vec3& b, const Vec3& c);

// Interior angle of triangle (a, b, c) at a, rad.
double interior_angle(const Vec3& a, const Vec3& b, const Vec3& c);

// Dihedral angle of tetrahedron (a, b, c, d) along edge ab, rad.
double dihedral_angle(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Volume of the lens where two balls of radii r1, r2 at distance d overlap (0 if apart).
double lens_volume(double r1, double r2, double d);
// Area of the lens where two discs of radii r1, r2 at distance d overlap (0 if apart).
double lens_area(double r1, double r2, double d);

// Power centre (weighted circumcentre) of four weighted points (weight = r^2): the point
// with equal power |p - x_i|^2 - r_i^2 to all four. Returns false for a flat cell.
bool power_centre(const std::array<Vec3, 4>& x, const std::array<double, 4>& r, Vec3& out);

struct CellVoid {
  double tet_volume;    // V_tet
  double sector_sum;    // sum_i Omega_i R_i^3 / 3
  double lens_addback;  // volume of pair overlaps subtracted twice, added back
  double void_volume;   // V_tet - sector_sum + lens_addback (not clamped)
  std::array<double, 4> solid_angle;
  bool sector_crosses_face;  // a sphere reaches past the face opposite its vertex
};
// Void of a tetrahedral cell: V_tet minus the solid sectors, plus the part inside the cell of
// every pair lens (each lens is subtracted by both of its spheres' sectors; the part of it
// inside the cell is lens * dihedral / 2 pi, exact while the lens stays inside the wedge).
CellVoid cell_void(const std::array<Vec3, 4>& x, const std::array<double, 4>& r);

struct FacetGeometry {
  double triangle_area;          // A_tri
  std::array<double, 3> angle;   // interior angles theta_k
  double solid_area;             // sum_k theta_k R_k^2 / 2 (the disc sectors)
  double raw_void_area;          // A_tri - solid_area (unclamped: what force balance needs)
  double void_area;              // raw_void_area + half of each overlapping pair's lens, >= 0
  Vec3 normal;                   // unit normal, orientation of (x1, x2, x3) right-handed
};
FacetGeometry facet_geometry(const std::array<Vec3, 3>& x, const std::array<double, 3>& r);

// Radius of the throat's constriction in the facet plane (`constriction` of the facet's
// section): the circle tangent to the three discs when its centre lies in the triangle,
// else the largest circle in the triangle's open region. 0 only if the discs leave no gap.
double inscribed_radius(const std::array<Vec3, 3>& x, const std::array<double, 3>& r);

// Mayer-Stowe-Princen radius of the throat cross-section for a zero contact angle:
// the meniscus radius r at which the gas-occupied area equals r times the length of its
// boundary (gas-solid arcs + gas-liquid arcs), liquid staying in the three corners between
// adjacent discs. The prismatic entry pressure is gamma / r. Falls back to the inscribed
// radius where no balance exists below it.
double msp_radius(const std::array<Vec3, 3>& x, const std::array<double, 3>& r);

}  // namespace poredry::geometry

namespace poredry::geometry {

// Volume of the cap of a ball of radius r whose centre is at distance h from a plane,
// beyond that plane (0 if h >= r).
double cap_volume(double r, double h);
// Area of the segment of a disc of radius r beyond a line at distance h from its centre.
double segment_area(double r, double h);

}  // namespace poredry::geometry

#include <vector>

namespace poredry::geometry {

// The sample box and its six faces f = 2 * axis + side (side 0: lo, 1: hi):
// x- x+ y- y+ z- z+. The network closes the sample with one wall per face.
struct SampleBox {
  Vec3 lo, hi;
  static int axis(int f) { return f / 2; }
  double plane(int f) const { return f % 2 ? hi[f / 2] : lo[f / 2]; }
  static Vec3 normal(int f) {  // outward
    Vec3 n{0, 0, 0};
    n[f / 2] = f % 2 ? 1.0 : -1.0;
    return n;
  }
  double distance(int f, const Vec3& x) const { return f % 2 ? hi[f / 2] - x[f / 2] : x[f / 2] - lo[f / 2]; }
  Vec3 project(int f, Vec3 x) const {
    x[f / 2] = plane(f);
    return x;
  }
};

// A face of a wall cell, as both the network (its void area) and the forces (normal, sectors,
// contact-line arcs) see it: through two centres a, b and the direction of box face f (a strip
// from the centres down to the wall), or through one centre a and the directions of faces f0
// and f1 (a corner; opposite faces never meet: area 0).
struct WallFace {
  double area;                  // full area of the face, m^2
  std::array<double, 2> angle;  // interior angle at each centre (a corner has one), rad
  Vec3 normal;                  // unit, orientation not fixed
};
WallFace strip_face(const Vec3& a, const Vec3& b, int f, const SampleBox& box);
WallFace corner_face(const Vec3& a, int f0, int f1, const SampleBox& box);

// The face of a wall cell on the plane of its wall w (the open top's cross-section, or the
// part of a wall a pore touches): the convex polygon of the cell's clipped corners on that
// plane; each sphere that cuts the plane owns the sector of its cross-section (radius rho) at
// the polygon corner that is its centre's foot.
struct PlaneFace {
  double area = 0;                   // full polygon area, m^2
  std::vector<std::size_t> sphere;   // index into the centres given
  std::vector<double> angle, rho;    // interior angle at the foot (rad), cross-section radius (m)
  double solid_area() const;         // sum of the sectors 1/2 angle rho^2
};
PlaneFace plane_face(const std::vector<Vec3>& centres, const std::vector<double>& radii, const std::vector<int>& walls,
                     int w, const SampleBox& box);

// Corners of a cell with wall vertices, clipped by the box: every particle centre
// projected on every subset of the cell's walls that meet (the ray towards a wall ends on
// its plane; opposite faces never meet).
std::vector<Vec3> clipped_corners(const std::vector<Vec3>& centres, const std::vector<int>& faces, const SampleBox& box);

// Convex hull of points in a plane (Andrew's monotone chain): indices of the hull vertices
// in counter-clockwise order, collinear and repeated points dropped; and its area.
std::vector<std::size_t> convex_hull_2d(const std::vector<std::array<double, 2>>& pts);
double polygon_area(const std::vector<std::array<double, 2>>& pts, const std::vector<std::size_t>& hull);

}  // namespace poredry::geometry

namespace poredry::geometry {

// ---- Throat constrictions (docs/network.md, "Throat constriction") ---------------------
// A throat's cross-section in its own plane: the face polygon (convex; the facet triangle,
// a wall strip, a box-edge rectangle or the clipped open face of a surface pore) less the
// particles' discs. Its solids are the discs and the wall lines (lines the box walls cut
// into the face, which are also polygon edges); the other polygon edges are where the face
// meets the faces of neighbouring cells, open space.
using Point2 = std::array<double, 2>;
struct Disc2 {
  Point2 c;
  double r;  // 0: a particle that does not reach the plane (a point of the face)
};
struct Line2 {  // the points p with n . p = offset; n is the unit normal into the face
  Point2 n;
  double offset;
};
struct Section {
  std::vector<Point2> polygon;  // convex, either orientation
  std::vector<Disc2> discs;
  std::vector<Line2> walls;
};
struct Circle2 {
  Point2 c{0, 0};
  double r = 0;  // 0: no circle (closed)
};

// The circle tangent to the section's three solids (discs and wall lines) that lies in the
// gap between them with its centre in the polygon: the classic inscribed throat circle.
// r = 0 when the section does not have exactly three solids or no such circle exists.
Circle2 tangent_circle(const Section& s);

// The largest circle inside the polygon that no disc overlaps (bounded by every polygon
// edge and every disc). Exact: the maximum of the clearance is where three boundaries are
// equidistant or two are with opposite normals, and every such point is tried.
Circle2 largest_open_circle(const Section& s);

// The throat's constriction: the tangent circle when its centre lies in the face (even if
// the circle reaches past an open edge into the gap between two particles, as in the
// windows of cubic lattices, which the triangulation splits along a diagonal); otherwise,
// as in the obtuse facets of polydisperse packings, the largest circle in the open region.
// 0 only when the discs leave no open area.
Circle2 constriction(const Section& s);

// Clearance of a point: its distance to the nearest boundary of the open region (negative
// outside it).
double clearance(const Section& s, const Point2& p);

// The section of an interior facet: the triangle of the three centres in its plane (the
// first at the origin, the second on the first axis) and the three great-circle discs.
Section facet_section(const std::array<Vec3, 3>& x, const std::array<double, 3>& r);

}  // namespace poredry::geometry
