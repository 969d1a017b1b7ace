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
