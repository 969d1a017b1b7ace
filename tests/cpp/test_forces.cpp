// Capillary forces: a hand-computed cell, zero net force under uniform pressure, zero total
// for any state, nothing when dry, independence of the particle order.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "poredry/drying.hpp"
#include "poredry/forces.hpp"
#include "poredry/geometry.hpp"
#include "poredry/network.hpp"
#include "test_util.hpp"

using namespace poredry;
namespace g = poredry::geometry;

namespace {
double largest_term(const Network& net, const ParticleSet& ps, const std::vector<double>& p) {
  double pmax = 0, rmax = 0;
  for (double v : p) pmax = std::max(pmax, std::abs(v));
  for (double r : ps.radius) rmax = std::max(rmax, r);
  return pmax * M_PI * rmax * rmax;  // a sector can be at most a half disc; the bound is loose by ~2
}
bool touches_a_wall(const Network& net, std::int64_t id) {
  for (std::size_t p = 0; p < net.n_pores(); ++p)
    if (net.pore_walls[p])
      for (auto s : net.pore_spheres[p])
        if (s == id) return true;
  return false;
}
}  // namespace

TEST(Forces, OneTetrahedralPoreByHand) {
  // FCC block, liquid at p only in one interior tetrahedral hole: each of its spheres gets
  // p (pi/6) R^2 from the pressure on its three sectors plus p (sqrt 3 - pi/2) R^2 / 3 from
  // the jumps on the three faces (a third each): p R^2 / sqrt 3 along the direction from
  // the hole's centre to the sphere. Nobody else feels anything.
  const double R = 1e-4, p = -2500.0;
  auto ps = fixtures::fcc_block(2, R);
  Network net = build_network(ps, {});
  std::size_t hole = net.n_pores();
  for (std::size_t q = 0; q < net.n_pores() && hole == net.n_pores(); ++q) {
    if (net.pore_walls[q]) continue;
    double longest = 0;
    const auto& s = net.pore_spheres[q];
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) longest = std::max(longest, g::norm(g::sub(ps.centre[s[a] - 1], ps.centre[s[b] - 1])));
    if (longest < 2 * R * (1 + 1e-9)) hole = q;
  }
  ASSERT_LT(hole, net.n_pores());
  std::vector<double> pressure(net.n_pores(), 0.0);
  pressure[hole] = p;
  CapillaryForces f = capillary_forces(net, ps, pressure);
  Vec3 centre{0, 0, 0};
  for (auto id : net.pore_spheres[hole]) centre = g::add(centre, g::scale(ps.centre[id - 1], 0.25));
  const double expected = p * R * R / std::sqrt(3.0);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const auto& s = net.pore_spheres[hole];
    bool member = std::find(s.begin(), s.end(), ps.id[i]) != s.end();
    Vec3 dir = g::sub(ps.centre[i], centre);
    dir = g::scale(dir, 1.0 / g::norm(dir));
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(f.particle[i][d], member ? expected * dir[d] : 0.0, 1e-12 * std::abs(expected)) << "particle " << i;
  }
  for (const auto& w : f.wall)
    for (double c : w) EXPECT_EQ(c, 0.0);
}

TEST(Forces, UniformPressureLeavesInteriorParticlesFree) {
  auto ps = fixtures::random_packing(300, 1e-4, 3e-4, 3e-3, 21, 0.0);
  Network net = build_network(ps, {});
  std::vector<double> pressure(net.n_pores(), -3000.0);
  CapillaryForces f = capillary_forces(net, ps, pressure);
  const double tol = 1e-12 * largest_term(net, ps, pressure);
  int interior = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (touches_a_wall(net, ps.id[i])) continue;
    ++interior;
    for (int d = 0; d < 3; ++d) ASSERT_NEAR(f.particle[i][d], 0.0, tol) << "particle " << ps.id[i];
  }
  EXPECT_GT(interior, 100);
}

TEST(Forces, TotalVanishesForAnyState) {
  for (const char* fixture : {"poly500.dump", "mono500.dump"}) {
    ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/" + fixture);
    Network net = build_network(ps, {});
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-5000.0, 0.0);
    std::vector<double> pressure(net.n_pores());
    for (auto& v : pressure) v = rng() % 3 == 0 ? 0.0 : u(rng);  // a random mix of gas and liquid
    CapillaryForces f = capillary_forces(net, ps, pressure);
    Vec3 total{0, 0, 0};
    for (const auto& v : f.particle) total = g::add(total, v);
    for (const auto& v : f.wall) total = g::add(total, v);
    // round-off over ~1e5 terms of at most the largest single term
    const double tol = 1e-12 * largest_term(net, ps, pressure) * std::sqrt(double(net.n_pores()));
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(total[d], 0.0, tol) << fixture << " axis " << d;
  }
}

TEST(Forces, DrySampleHasNoForces) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  CapillaryForces f = capillary_forces(net, ps, std::vector<double>(net.n_pores(), 0.0));
  for (const auto& v : f.particle)
    for (double c : v) ASSERT_EQ(c, 0.0);
}

TEST(Forces, DryingStateGivesBalancedForces) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  Drying d(net, {});
  JumpRecord r;
  while (d.step(r) && r.saturation > 0.5) {
  }
  auto p = d.pore_pressures();
  double pmin = 0;
  for (double v : p) pmin = std::min(pmin, v);
  EXPECT_LT(pmin, -100.0);  // suction of order gamma / r
  CapillaryForces f = capillary_forces(net, ps, p);
  Vec3 total{0, 0, 0};
  double biggest = 0;
  for (const auto& v : f.particle) total = g::add(total, v), biggest = std::max(biggest, g::norm(v));
  for (const auto& v : f.wall) total = g::add(total, v);
  EXPECT_GT(biggest, 0.0);
  for (int d2 = 0; d2 < 3; ++d2) EXPECT_NEAR(total[d2], 0.0, 1e-9 * biggest);
}

TEST(Forces, IndependentOfParticleOrder) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  ParticleSet shuffled = ps;
  std::vector<std::size_t> perm(ps.size());
  for (std::size_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::mt19937 rng(3);
  std::shuffle(perm.begin(), perm.end(), rng);
  for (std::size_t i = 0; i < perm.size(); ++i) {
    shuffled.id[i] = ps.id[perm[i]];
    shuffled.centre[i] = ps.centre[perm[i]];
    shuffled.radius[i] = ps.radius[perm[i]];
    shuffled.type[i] = ps.type[perm[i]];
  }
  // a state defined by geometry, not by pore index: liquid below mid-height
  auto state = [](const Network& net) {
    std::vector<double> p(net.n_pores());
    double mid = 0.5 * (net.box_lo[2] + net.box_hi[2]);
    for (std::size_t q = 0; q < p.size(); ++q) p[q] = net.pore_centre[q][2] < mid ? -2000.0 : 0.0;
    return p;
  };
  Network na = build_network(ps, {}), nb = build_network(shuffled, {});
  CapillaryForces fa = capillary_forces(na, ps, state(na)), fb = capillary_forces(nb, shuffled, state(nb));
  double scale = 0;
  for (const auto& v : fa.particle) scale = std::max(scale, g::norm(v));
  for (std::size_t i = 0; i < perm.size(); ++i)
    for (int d = 0; d < 3; ++d) ASSERT_NEAR(fb.particle[i][d], fa.particle[perm[i]][d], 1e-10 * scale);
}

// The top load of the oedometer comparison (top_pressure_forces).
namespace {
ParticleSet spheres(const std::vector<Vec3>& c, const std::vector<double>& r, double box) {
  ParticleSet ps;
  for (std::size_t i = 0; i < c.size(); ++i) {
    ps.id.push_back(static_cast<std::int64_t>(i) + 1);
    ps.type.push_back(1);
    ps.centre.push_back(c[i]);
    ps.radius.push_back(r[i]);
  }
  ps.box_lo = {0, 0, 0};
  ps.box_hi = {box, box, box};
  return ps;
}
}  // namespace

// One sphere alone: it carries the pressure on its projected disc, pi R^2, to the cells'
// resolution (cells of R/40: the rim's cells, 2 pi R x dx / 2 on average either way, make a
// relative error of at most about 2 dx / R = 5 %; the lattice count is much closer, 0.3 %).
// A sphere right under another gets nothing; the side of a smaller one that sticks out does.
TEST(TopPressure, OneSphereCarriesItsProjectedDisc) {
  const double R = 1e-4, L = 1e-3, p = 2000.0, dx = R / 40;
  auto one = top_pressure_forces(spheres({{L / 2, L / 2, 2 * R}}, {R}, L), p, dx, 0.0);
  EXPECT_NEAR(one.force[0][2], -p * M_PI * R * R, 0.003 * p * M_PI * R * R);
  EXPECT_EQ(one.force[0][0], 0.0);
  EXPECT_EQ(one.force[0][1], 0.0);
  EXPECT_NEAR(one.loaded_area_fraction, M_PI * R * R / (L * L), 0.003 * M_PI * R * R / (L * L));
  auto stacked = top_pressure_forces(spheres({{L / 2, L / 2, 2 * R}, {L / 2, L / 2, 4 * R}}, {R, R}, L), p, dx, 0.0);
  EXPECT_EQ(stacked.force[0][2], 0.0);
  EXPECT_DOUBLE_EQ(stacked.force[1][2], one.force[0][2]);
  // a sphere of R/2 under the same one, shifted by 1.2 R: its disc outside the big one's is
  // loaded (its own disc 0.25 pi R^2, partly hidden), the big one keeps its whole disc
  auto shifted = top_pressure_forces(spheres({{L / 2, L / 2, 4 * R}, {L / 2 + 1.2 * R, L / 2, 2 * R}}, {R, R / 2}, L),
                                     p, dx, 0.0);
  EXPECT_DOUBLE_EQ(shifted.force[0][2], one.force[0][2]);
  EXPECT_LT(shifted.force[1][2], -0.1 * p * 0.25 * M_PI * R * R);
  EXPECT_GT(shifted.force[1][2], -0.9 * p * 0.25 * M_PI * R * R);
  // a probe of radius R touches the lone sphere wherever its centre passes within 2 R: the
  // membrane draped over it carries pi (2 R)^2 (to the same cell resolution)
  auto probed = top_pressure_forces(spheres({{L / 2, L / 2, 2 * R}}, {R}, L), p, dx, R);
  EXPECT_NEAR(probed.force[0][2], -p * 4 * M_PI * R * R, 0.003 * p * 4 * M_PI * R * R);
}

// A packing (the fixture's top is flat: it was pressed by a lid): the load sums to -p x the
// loaded area exactly (each cell's area once), nearly all the section is loaded, and with the
// probe of a mean radius only particles at the top carry it (within a largest diameter of
// the highest top); vertical lines alone (probe 0) reach through the gaps of the top layer
// to particles many radii deep.
TEST(TopPressure, APackingCarriesTheWholeLoadOnItsSurface) {
  const ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  const double p = 1500.0;
  double rmin = HUGE_VAL, rmax = 0, top = -HUGE_VAL;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    rmin = std::min(rmin, ps.radius[i]);
    rmax = std::max(rmax, ps.radius[i]);
    top = std::max(top, ps.centre[i][2] + ps.radius[i]);
  }
  double rmean = 0;
  for (double r : ps.radius) rmean += r / static_cast<double>(ps.size());
  const auto l = top_pressure_forces(ps, p, rmin / 4, rmean);
  const double area = (ps.box_hi[0] - ps.box_lo[0]) * (ps.box_hi[1] - ps.box_lo[1]);
  double fz = 0;
  int loaded = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    EXPECT_EQ(l.force[i][0], 0.0);
    EXPECT_EQ(l.force[i][1], 0.0);
    fz += l.force[i][2];
    if (l.force[i][2] != 0) {
      ++loaded;
      EXPECT_GT(ps.centre[i][2] + ps.radius[i], top - 2 * rmax) << "particle " << ps.id[i];
    }
  }
  EXPECT_NEAR(fz, -p * area * l.loaded_area_fraction, 1e-12 * p * area);
  EXPECT_GT(l.loaded_area_fraction, 0.98);
  EXPECT_LE(l.loaded_area_fraction, 1.0);
  EXPECT_GT(loaded, 20);
  EXPECT_LT(loaded, static_cast<int>(ps.size()) / 2);
  const auto lines = top_pressure_forces(ps, p, rmin / 4, 0.0);
  double deepest = HUGE_VAL;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (lines.force[i][2] != 0) deepest = std::min(deepest, ps.centre[i][2] + ps.radius[i]);
  EXPECT_LT(deepest, top - 4 * rmax);
  EXPECT_THROW(top_pressure_forces(ps, std::nan(""), rmin / 4, rmean), Error);
  EXPECT_THROW(top_pressure_forces(ps, p, 0.0, rmean), Error);
  EXPECT_THROW(top_pressure_forces(ps, p, rmin / 4, -1.0), Error);
}
