// Network invariants on packings made here: conservation, lattices, equal radii, walls.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <gtest/gtest.h>

#include "poredry/geometry.hpp"
#include "poredry/network.hpp"
#include "test_util.hpp"

using namespace poredry;
namespace g = poredry::geometry;

namespace {
double sphere_volume_sum(const ParticleSet& ps) {
  double v = 0;
  for (double r : ps.radius) v += 4.0 / 3.0 * M_PI * r * r * r;
  return v;
}
double box_volume(const ParticleSet& ps) {
  return (ps.box_hi[0] - ps.box_lo[0]) * (ps.box_hi[1] - ps.box_lo[1]) * (ps.box_hi[2] - ps.box_lo[2]);
}
}  // namespace

TEST(Network, ConservationOnRandomPolydispersePacking) {
  // No overlaps and a gap to every wall: nothing to correct, so the pores tile the box and
  // the sectors around every sphere close to 4 pi, to round-off.
  auto ps = fixtures::random_packing(400, 1e-4, 3e-4, 3.2e-3, 7, 1e-6);
  ASSERT_EQ(ps.size(), 400u);
  NetworkReport rep;
  Network net = build_network(ps, {}, &rep);
  EXPECT_EQ(rep.hidden_spheres, 0);
  EXPECT_EQ(rep.cells_with_overlap, 0);
  ASSERT_EQ(rep.cells_clamped, 0) << "a clamp breaks the exact balance; choose another seed";
  const double vbox = box_volume(ps), vsolid = sphere_volume_sum(ps);
  EXPECT_NEAR(net.hull_volume / vbox, 1.0, 1e-12);   // the wall cells close the box exactly
  EXPECT_NEAR(net.solid_volume / vsolid, 1.0, 1e-11); // every sphere's solid angles sum to 4 pi
  double sum = 0;
  for (double v : net.pore_volume) sum += v;
  EXPECT_NEAR(sum / (net.hull_volume - net.solid_volume), 1.0, 1e-11);
  EXPECT_NEAR(net.void_volume, sum, 1e-12 * sum);
}

TEST(Network, OverlapsAndWallCapsAreAddedBackOnce) {
  // Inflate a non-overlapping packing by 4 %: pairs now overlap in lenses and spheres near
  // the walls stick out of the box. The solid inside the box is the sum of the spheres less
  // the lenses (counted twice by the spheres) less the caps beyond the walls.
  auto ps = fixtures::random_packing(300, 1e-4, 2e-4, 2.4e-3, 11, 0.0);
  for (auto& r : ps.radius) r *= 1.04;
  double solid = sphere_volume_sum(ps), lenses = 0, caps = 0;
  int pairs = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    for (std::size_t j = i + 1; j < ps.size(); ++j) {
      double d = g::norm(g::sub(ps.centre[i], ps.centre[j]));
      if (d < ps.radius[i] + ps.radius[j]) {
        lenses += g::lens_volume(ps.radius[i], ps.radius[j], d);
        ++pairs;
      }
    }
    for (int ax = 0; ax < 3; ++ax) {
      caps += g::cap_volume(ps.radius[i], ps.centre[i][ax] - ps.box_lo[ax]);
      caps += g::cap_volume(ps.radius[i], ps.box_hi[ax] - ps.centre[i][ax]);
    }
  }
  ASSERT_GT(pairs, 10);
  ASSERT_GT(caps, 0);
  NetworkReport rep;
  Network net = build_network(ps, {}, &rep);
  EXPECT_GT(rep.cells_with_overlap, 0);
  // exact while each lens stays inside the wedges of its edge; 1 % overlaps are far inside
  EXPECT_NEAR(net.solid_volume / (solid - lenses - caps), 1.0, 1e-9);
  EXPECT_NEAR(net.hull_volume / box_volume(ps), 1.0, 1e-12);
}

TEST(Network, FaceCentredCubicBlock) {
  const double R = 1e-4;
  auto ps = fixtures::fcc_block(3, R);
  NetworkReport rep;
  Network net = build_network(ps, {}, &rep);
  EXPECT_EQ(rep.hidden_spheres, 0);
  EXPECT_EQ(rep.cells_clamped, 0);
  for (double v : net.pore_volume) ASSERT_GT(v, 0.0);
  const double tet_void = 8.0 / (6.0 * std::sqrt(2.0)) - 4.0 * std::acos(23.0 / 27.0) / 3.0;  // 0.2078
  const double oct_void = 8.0 * std::sqrt(2.0) / 3.0 - 6.0 * 4.0 * std::asin(1.0 / 3.0) / 3.0;  // 1.0526
  // closed form 1.052541 R^3 (the issue quotes it rounded up as 1.0526)
  ASSERT_NEAR(oct_void, 1.0526, 1e-4);
  int n_tet = 0;
  std::map<std::array<long, 3>, double> octahedra;  // keyed by the hole's centre
  std::map<std::array<long, 3>, int> pieces;
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    const auto& s = net.pore_spheres[p];
    if (std::find(s.begin(), s.end(), -1) != s.end()) continue;  // wall cells
    std::array<Vec3, 4> x;
    for (int k = 0; k < 4; ++k) x[k] = ps.centre[s[k] - 1];
    double longest = 0;
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) longest = std::max(longest, g::norm(g::sub(x[a], x[b])));
    if (longest < 2 * R * (1 + 1e-9)) {  // all edges 2R: a tetrahedral hole
      ++n_tet;
      EXPECT_NEAR(net.pore_volume[p] / std::pow(R, 3), tet_void, 1e-9);
    } else {  // a piece of an octahedral hole; its power centre is the hole's centre
      const auto& c = net.pore_centre[p];
      std::array<long, 3> key{std::lround(c[0] / (0.01 * R)), std::lround(c[1] / (0.01 * R)), std::lround(c[2] / (0.01 * R))};
      octahedra[key] += net.pore_volume[p];
      ++pieces[key];
    }
  }
  EXPECT_GT(n_tet, 50);
  int complete = 0;
  for (const auto& [key, v] : octahedra) {
    if (pieces[key] < 4) continue;  // octahedra cut by the walls
    ++complete;
    EXPECT_NEAR(v / std::pow(R, 3), oct_void, 1e-9) << "octahedral hole split into " << pieces[key] << " cells";
  }
  EXPECT_GT(complete, 10);
}

TEST(Network, EqualRadiiGiveTheDelaunayCells) {
  // With equal weights the regular triangulation is the Delaunay one: every pore made of
  // four particles is a Delaunay cell of the centres (the walls only change cells at the
  // boundary).
  auto ps = fixtures::random_packing(300, 1.5e-4, 1.5e-4, 2.6e-3, 3, 0.0);
  Network net = build_network(ps, {});
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::int64_t, K>;
  using DT = CGAL::Delaunay_triangulation_3<K, CGAL::Triangulation_data_structure_3<Vb>>;
  std::vector<std::pair<K::Point_3, std::int64_t>> pts;
  for (std::size_t i = 0; i < ps.size(); ++i)
    pts.emplace_back(K::Point_3(ps.centre[i][0], ps.centre[i][1], ps.centre[i][2]), ps.id[i]);
  DT dt(pts.begin(), pts.end());
  std::set<std::array<std::int64_t, 4>> delaunay;
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c) {
    std::array<std::int64_t, 4> q{c->vertex(0)->info(), c->vertex(1)->info(), c->vertex(2)->info(), c->vertex(3)->info()};
    std::sort(q.begin(), q.end());
    delaunay.insert(q);
  }
  std::size_t interior = 0, matched = 0;
  for (auto s : net.pore_spheres) {
    if (std::find(s.begin(), s.end(), -1) != s.end()) continue;
    std::sort(s.begin(), s.end());
    ++interior;
    matched += delaunay.count(s);
  }
  EXPECT_EQ(matched, interior);
  EXPECT_GT(interior, delaunay.size() / 2);
}

TEST(Network, SurfacePoresAreTheCellsOnTheTopFace) {
  auto ps = fixtures::random_packing(400, 1e-4, 3e-4, 3.2e-3, 5, 1e-6);
  Network net = build_network(ps, {});
  std::size_t n_surface = 0;
  double open_area = 0;
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    bool top_wall = net.pore_walls[p] & (1u << 5);
    EXPECT_EQ(bool(net.pore_surface[p]), top_wall);
    if (!net.pore_surface[p]) {
      EXPECT_TRUE(std::isinf(net.pore_surface_entry_pressure[p]));
      continue;
    }
    ++n_surface;
    open_area += net.pore_surface_area[p];
    EXPECT_GT(net.pore_surface_distance[p], 0.0);
    EXPECT_LE(net.pore_centre[p][2], ps.box_hi[2]);
    EXPECT_GT(net.pore_surface_entry_pressure[p], 0.0);
  }
  EXPECT_GT(n_surface, 10u);
  // The shadows of the top cells tile the top face; what is not open is the cross-section
  // of spheres cut by the plane, and these spheres stay clear of it.
  const double top = (ps.box_hi[0] - ps.box_lo[0]) * (ps.box_hi[1] - ps.box_lo[1]);
  EXPECT_NEAR(open_area / top, 1.0, 1e-9);
}

TEST(Network, ThroatsAreConsistent) {
  auto ps = fixtures::random_packing(300, 1e-4, 3e-4, 3.0e-3, 9, 0.0);
  Network net = build_network(ps, {});
  net.validate("test");
  // every pore is reachable through throats (one connected void space)
  std::vector<std::vector<std::int64_t>> adj(net.n_pores());
  for (const auto& c : net.throat_conns) {
    adj[c[0]].push_back(c[1]);
    adj[c[1]].push_back(c[0]);
  }
  std::vector<char> seen(net.n_pores(), 0);
  std::vector<std::int64_t> stack{0};
  seen[0] = 1;
  std::size_t reached = 1;
  while (!stack.empty()) {
    auto p = stack.back();
    stack.pop_back();
    for (auto q : adj[p])
      if (!seen[q]) seen[q] = 1, ++reached, stack.push_back(q);
  }
  EXPECT_EQ(reached, net.n_pores());
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    EXPECT_GT(net.throat_length[t], 0.0);
    EXPECT_GE(net.throat_area[t], 0.0);
    if (net.throat_radius[t] > 0)
      EXPECT_NEAR(net.throat_entry_pressure[t], 2 * 0.0727 / net.throat_radius[t], 1e-9 * net.throat_entry_pressure[t]);
  }
}

TEST(Network, MspThresholdsAreBelowInscribedOnes) {
  // The MS-P meniscus radius is below the inscribed one (liquid stays in the corners), but
  // prismatic gamma / r is then below 2 gamma / r_ins: 11.32 vs 12.93 for a touching triplet.
  // Not in every sliver: in a facet obtuse at 138 degrees with a gap of 292 um along its long
  // edge and 1.5 um along a short one, the corner menisci fill most of the thin open region
  // and r_msp = 0.31 r_ins. Such facets are rare: at most 1 % of the throats.
  auto ps = fixtures::random_packing(200, 1e-4, 3e-4, 2.6e-3, 13, 0.0);
  NetworkOptions ins, msp;
  msp.entry_radius = EntryRadius::msp;
  Network a = build_network(ps, ins), b = build_network(ps, msp);
  ASSERT_EQ(a.n_throats(), b.n_throats());
  std::size_t open = 0, above = 0;
  for (std::size_t t = 0; t < a.n_throats(); ++t) {
    if (!(a.throat_radius[t] > 0)) continue;
    ++open;
    EXPECT_GT(b.throat_radius[t], 0.0);
    EXPECT_LE(b.throat_radius[t], a.throat_radius[t] * (1 + 1e-12));
    above += b.throat_entry_pressure[t] >= a.throat_entry_pressure[t];
  }
  std::printf("MS-P thresholds at or above the inscribed ones: %zu of %zu open throats\n", above, open);
  EXPECT_LE(above, open / 100);
}

TEST(Network, HiddenSpheresAreCounted) {
  // a tiny sphere inside the power cell of its big neighbours has no vertex
  auto ps = fixtures::random_packing(100, 2e-4, 3e-4, 2.5e-3, 17, 0.0);
  Vec3 c = ps.centre[0];
  ps.id.push_back(1000);
  ps.type.push_back(1);
  ps.centre.push_back({c[0] + 1e-6, c[1], c[2]});  // inside sphere 0
  ps.radius.push_back(1e-5);
  NetworkReport rep;
  Network net = build_network(ps, {}, &rep);
  EXPECT_EQ(rep.hidden_spheres, 1);
  EXPECT_EQ(net.hidden_spheres, 1);
  for (const auto& s : net.pore_spheres)
    for (auto id : s) EXPECT_NE(id, 1000);
}
