// Exact values of docs/theory.md §2 for equal touching spheres of radius R.
#include <cmath>

#include <gtest/gtest.h>

#include "poredry/geometry.hpp"
#include "poredry/network.hpp"

using namespace poredry;
namespace g = poredry::geometry;

namespace {
const double R = 1.7e-4;  // any scale: every value below is checked relative to R
// Regular tetrahedron of edge 2R (four touching spheres).
std::array<Vec3, 4> regular_tet() {
  const double a = 2 * R;
  return {Vec3{0, 0, 0}, Vec3{a, 0, 0}, Vec3{a / 2, a * std::sqrt(3.0) / 2, 0},
          Vec3{a / 2, a * std::sqrt(3.0) / 6, a * std::sqrt(2.0 / 3.0)}};
}
std::array<Vec3, 3> triplet() {
  const double a = 2 * R;
  return {Vec3{0, 0, 0}, Vec3{a, 0, 0}, Vec3{a / 2, a * std::sqrt(3.0) / 2, 0}};
}
}  // namespace

// Round-off only: these are closed forms evaluated in double precision.
constexpr double kExact = 1e-12;

TEST(Geometry, RegularTetrahedronVolume) {
  auto x = regular_tet();
  // (2R)^3 / (6 sqrt 2) = 0.942809... R^3
  EXPECT_NEAR(g::tetrahedron_volume(x[0], x[1], x[2], x[3]) / std::pow(R, 3), 8.0 / (6.0 * std::sqrt(2.0)), kExact);
  EXPECT_NEAR(g::tetrahedron_volume(x[0], x[1], x[2], x[3]) / std::pow(R, 3), 0.9428, 5e-5);
}

TEST(Geometry, RegularTetrahedronSolidAngle) {
  auto x = regular_tet();
  for (int i = 0; i < 4; ++i) {
    int o[3], m = 0;
    for (int k = 0; k < 4; ++k)
      if (k != i) o[m++] = k;
    EXPECT_NEAR(g::solid_angle(x[i], x[o[0]], x[o[1]], x[o[2]]), std::acos(23.0 / 27.0), kExact);
  }
  EXPECT_NEAR(std::acos(23.0 / 27.0), 0.5513, 5e-5);
}

TEST(Geometry, RegularTetrahedronVoid) {
  auto x = regular_tet();
  g::CellVoid cv = g::cell_void(x, {R, R, R, R});
  const double expected = 8.0 / (6.0 * std::sqrt(2.0)) - 4.0 * std::acos(23.0 / 27.0) / 3.0;
  EXPECT_NEAR(cv.void_volume / std::pow(R, 3), expected, kExact);
  EXPECT_NEAR(cv.void_volume / std::pow(R, 3), 0.2078, 5e-5);
  EXPECT_FALSE(cv.sector_crosses_face);
  EXPECT_LT(cv.lens_addback, 1e-12 * std::pow(R, 3));  // touching: no overlap to add back
}

TEST(Geometry, SolidAnglesAroundAPointSumToFourPi) {
  // the eight octants of a cube seen from its centre: 8 x pi/2 = 4 pi
  double total = 0;
  for (int sx : {-1, 1})
    for (int sy : {-1, 1})
      for (int sz : {-1, 1})
        total += g::solid_angle({0, 0, 0}, {double(sx), 0, 0}, {0, double(sy), 0}, {0, 0, double(sz)});
  EXPECT_NEAR(total, 4 * M_PI, kExact);
}

TEST(Geometry, TripletFacetVoidArea) {
  g::FacetGeometry f = g::facet_geometry(triplet(), {R, R, R});
  EXPECT_NEAR(f.void_area / (R * R), std::sqrt(3.0) - M_PI / 2, kExact);
  EXPECT_NEAR(f.void_area / (R * R), 0.1613, 5e-5);
  EXPECT_NEAR(f.raw_void_area, f.void_area, 1e-12 * R * R);
}

TEST(Geometry, TripletInscribedRadius) {
  EXPECT_NEAR(g::inscribed_radius(triplet(), {R, R, R}) / R, 2.0 / std::sqrt(3.0) - 1.0, kExact);
  // entry pressure 2 gamma / r_ins = 12.93 gamma / R
  EXPECT_NEAR(entry_pressure(EntryRadius::inscribed, g::inscribed_radius(triplet(), {R, R, R}), 1.0) * R, 12.93, 5e-3);
}

TEST(Geometry, TripletMspRadius) {
  // Mayer-Stowe-Princen, zero contact angle: r_msp = 0.0883 R, P_e = gamma / r = 11.32 gamma / R
  double r = g::msp_radius(triplet(), {R, R, R});
  EXPECT_NEAR(r / R, 0.0883, 5e-5);
  EXPECT_NEAR(entry_pressure(EntryRadius::msp, r, 1.0) * R, 11.32, 5e-3);
}

TEST(Geometry, InscribedRadiusOfUnequalDiscs) {
  // Descartes' theorem for three mutually touching discs of curvatures k1, k2, k3:
  // k4 = k1 + k2 + k3 + 2 sqrt(k1 k2 + k2 k3 + k3 k1)
  const double r1 = 1.0, r2 = 2.0, r3 = 3.0;
  // centres of mutually touching discs with sides r1+r2, r2+r3, r1+r3
  double a = r1 + r2, b = r1 + r3, c = r2 + r3;
  double cx = (a * a + b * b - c * c) / (2 * a);
  std::array<Vec3, 3> x{Vec3{0, 0, 0}, Vec3{a, 0, 0}, Vec3{cx, std::sqrt(b * b - cx * cx), 0}};
  double k1 = 1 / r1, k2 = 1 / r2, k3 = 1 / r3;
  double k4 = k1 + k2 + k3 + 2 * std::sqrt(k1 * k2 + k2 * k3 + k3 * k1);
  EXPECT_NEAR(g::inscribed_radius(x, {r1, r2, r3}), 1.0 / k4, kExact);
}

TEST(Geometry, ClosedThroatHasNoRadius) {
  // three discs overlapping so much that the gap between them closes
  auto x = triplet();
  EXPECT_EQ(g::inscribed_radius(x, {1.2 * R, 1.2 * R, 1.2 * R}), 0.0);
  EXPECT_TRUE(std::isinf(entry_pressure(EntryRadius::inscribed, 0.0, 0.07)));
}

TEST(Geometry, ObtuseFacetKeepsItsOpening) {
  // A facet obtuse at C (126.9 degrees): A = (-1, 0), B = (1, 0), C = (0, 0.5), radii 0.6,
  // 0.6, 0.3 (units of s). A and B leave a gap of 0.8 along AB. The circle tangent to the
  // three discs has its centre on the axis at y = -0.225, below AB, outside the triangle
  // (sqrt(1 + y^2) = 0.6 + rho and 0.5 - y = 0.3 + rho give y = -0.36 / 1.6, rho = 0.425).
  // The largest circle inside the triangle touches AB (y = rho), disc A and disc C:
  //   (x + 1)^2 = 0.36 + 1.2 rho,  x^2 = 1.6 rho - 0.16,
  // so 1.52 - 0.4 rho = 2 sqrt(0.36 + 1.2 rho), i.e. 0.04 rho^2 - 1.504 rho + 0.2176 = 0:
  //   rho = 18.8 - 12.5 sqrt(2.2272) = 0.14525 s  (and its mirror image about the axis).
  const double s = 1.3e-4;
  std::array<Vec3, 3> x{Vec3{-s, 0, 0}, Vec3{s, 0, 0}, Vec3{0, 0.5 * s, 0}};
  std::array<double, 3> r{0.6 * s, 0.6 * s, 0.3 * s};
  const g::Section sec = g::facet_section(x, r);
  EXPECT_EQ(g::tangent_circle(sec).r, 0.0);  // its centre is outside the facet
  const double expected = (18.8 - 12.5 * std::sqrt(2.2272)) * s;
  EXPECT_NEAR(g::inscribed_radius(x, r) / expected, 1.0, kExact);
  const g::Circle2 c = g::largest_open_circle(sec);
  EXPECT_NEAR(g::clearance(sec, c.c) / expected, 1.0, kExact);  // the circle fits where it says
  EXPECT_GT(g::facet_geometry(x, r).void_area, 0.0);
  // MS-P on the same open region: a finite radius, at most the constriction
  const double msp = g::msp_radius(x, r);
  EXPECT_GT(msp, 0.0);
  EXPECT_LE(msp, expected * (1 + kExact));
}

TEST(Geometry, CubicWindowSplitAlongItsDiagonal) {
  // A square window of four touching spheres, split by the triangulation into two right
  // triangles: the circle tangent to the three discs of one half is the window's own,
  // (sqrt 2 - 1) R, centred on the diagonal (the facet's edge), so both halves keep it.
  const double a = 2 * R;
  std::array<Vec3, 3> x{Vec3{0, 0, 0}, Vec3{a, 0, 0}, Vec3{0, a, 0}};
  EXPECT_NEAR(g::inscribed_radius(x, {R, R, R}) / R, std::sqrt(2.0) - 1.0, kExact);
}

TEST(Geometry, CornerSectionWithTwoWalls) {
  // One sphere of radius R touching two walls, the face in the plane of both normals: the
  // circle tangent to the disc and both walls has its centre at (R - rho, R - rho) with
  // sqrt(2) (R - rho) = R + rho, rho = (sqrt 2 - 1) R / (sqrt 2 + 1) = (sqrt 2 - 1)^2 R.
  g::Section sec;
  sec.polygon = {{0, 0}, {R, 0}, {R, R}, {0, R}};
  sec.discs = {{{0, 0}, R}};
  sec.walls = {{{-1, 0}, -R}, {{0, -1}, -R}};
  const double expected = std::pow(std::sqrt(2.0) - 1.0, 2) * R;
  EXPECT_NEAR(g::constriction(sec).r / expected, 1.0, kExact);
  EXPECT_NEAR(g::largest_open_circle(sec).r / expected, 1.0, kExact);
}

TEST(Geometry, ClosedOnlyWithoutOpenArea) {
  // Two overlapping discs and a small third one: the overlap closes the gap along AB but
  // leaves open area between the three discs, so the throat stays open. Growing C until its disc
  // covers that area closes the facet: radius 0 exactly when no point of the triangle
  // is outside all three discs (sampled on a fine grid).
  const double a = 2 * R;
  std::array<Vec3, 3> x{Vec3{0, 0, 0}, Vec3{a, 0, 0}, Vec3{a / 2, a * std::sqrt(3.0) / 2, 0}};
  for (double rc : {0.2 * R, 1.0 * R, 1.3 * R, 1.6 * R, 2.0 * R}) {  // closes between 1.4 R and 1.45 R
    std::array<double, 3> r{1.05 * R, 1.05 * R, rc};
    const g::Section sec = g::facet_section(x, r);
    bool open = false;
    for (int i = 0; i <= 400 && !open; ++i)
      for (int j = 0; j <= 400 - i && !open; ++j) {
        const double u = i / 400.0, v = j / 400.0;
        const g::Point2 p{u * sec.polygon[1][0] + v * sec.polygon[2][0], v * sec.polygon[2][1]};
        bool outside_all = true;  // the point is in the triangle by construction
        for (int k = 0; k < 3; ++k)
          outside_all = outside_all && std::hypot(p[0] - sec.polygon[k][0], p[1] - sec.polygon[k][1]) > r[k];
        open = outside_all;
      }
    EXPECT_EQ(g::inscribed_radius(x, r) > 0, open) << "C's radius " << rc / R << " R";
  }
}

TEST(Geometry, LensAndCapVolumes) {
  // two unit balls at distance 1: lens = 5 pi / 12
  EXPECT_NEAR(g::lens_volume(1, 1, 1), 5 * M_PI / 12, kExact);
  EXPECT_EQ(g::lens_volume(1, 1, 2.0000001), 0.0);
  // a ball cut through its centre: half the ball
  EXPECT_NEAR(g::cap_volume(1, 0), 2 * M_PI / 3, kExact);
  EXPECT_NEAR(g::segment_area(1, 0), M_PI / 2, kExact);
  // unit discs at distance 1: lens area 2 pi / 3 - sqrt(3) / 2
  EXPECT_NEAR(g::lens_area(1, 1, 1), 2 * M_PI / 3 - std::sqrt(3.0) / 2, kExact);
}

TEST(Geometry, OverlapAddBackRestoresTheSolid) {
  // A regular tetrahedron of spheres overlapping by 5 %: the void is V_tet minus the union
  // of the sectors; the union is sum(sectors) - sum(lens parts inside). For equal spheres
  // each lens lies in the wedge of its edge, so the add-back is lens * dihedral / (2 pi).
  auto x = regular_tet();
  const double r = 1.05 * R;
  g::CellVoid cv = g::cell_void(x, {r, r, r, r});
  double dihedral = std::acos(1.0 / 3.0);
  double lens = g::lens_volume(r, r, 2 * R);
  EXPECT_NEAR(cv.lens_addback, 6 * lens * dihedral / (2 * M_PI), 1e-12 * std::pow(R, 3));
  EXPECT_NEAR(cv.void_volume, cv.tet_volume - cv.sector_sum + cv.lens_addback, 1e-15 * std::pow(R, 3));
}

TEST(Geometry, PowerCentreOfEqualSpheresIsTheCircumcentre) {
  auto x = regular_tet();
  Vec3 c;
  ASSERT_TRUE(g::power_centre(x, {R, R, R, R}, c));
  for (const auto& p : x) EXPECT_NEAR(g::norm(g::sub(p, c)), 2 * R * std::sqrt(6.0) / 4, 1e-12 * R);
  // a flat cell has none
  std::array<Vec3, 4> flat{Vec3{0, 0, 0}, Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{1, 1, 0}};
  EXPECT_FALSE(g::power_centre(flat, {0.1, 0.1, 0.1, 0.1}, c));
}

// The top-plane face of a cell (the network's open area and the forces' wall face): three
// spheres on an equilateral triangle of side 2R, centres R/2 below the top. Polygon area
// sqrt(3) R^2; each sphere owns a pi/3 sector of its cross-section, radius sqrt(3)/2 R.
TEST(Geometry, TopPlaneFaceOfThreeSpheres) {
  g::SampleBox box{{-R, -R, -10 * R}, {10 * R, 10 * R, 0.5 * R}};
  auto t = triplet();
  std::vector<Vec3> centres(t.begin(), t.end());
  std::vector<double> radii(3, R);
  const int top = 5;
  const g::PlaneFace f = g::plane_face(centres, radii, {top}, top, box);
  EXPECT_NEAR(f.area, std::sqrt(3.0) * R * R, kExact * R * R);
  ASSERT_EQ(f.sphere.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(f.angle[k], M_PI / 3, kExact);
    EXPECT_NEAR(f.rho[k], std::sqrt(3.0) / 2 * R, kExact * R);
  }
  EXPECT_NEAR(f.solid_area(), 3 * M_PI / 8 * R * R, kExact * R * R);
  // a sphere whose centre is a radius or more below the plane does not cut it: no sector
  radii[1] = 0.5 * R;
  const g::PlaneFace g2 = g::plane_face(centres, radii, {top}, top, box);
  EXPECT_EQ(g2.sphere.size(), 2u);
  EXPECT_NEAR(g2.area, f.area, kExact * R * R);
}
