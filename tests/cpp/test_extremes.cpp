// Stability at the extremes: every scene runs to the end with finite values and the
// invariants holding (mass balance, saturation never rising, zero total capillary force),
// or is refused up front with a message that says what to change. README "Extremes" lists
// the outcomes.
#include <algorithm>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/forces.hpp"
#include "poredry/geometry.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"
#include "test_util.hpp"

using namespace poredry;

namespace {

struct Outcome {
  std::size_t jumps = 0;
  double drying_time = 0;
  NetworkReport report;
};

// Dries the scene to the end and checks every invariant on the way; the capillary forces
// are checked at three states (S ~ 0.9, 0.5, 0.2).
Outcome dry_and_check(const ParticleSet& ps, const DryingOptions& opt, const NetworkOptions& nopt = {}) {
  Outcome out;
  Network net = build_network(ps, nopt, &out.report);
  for (double v : net.pore_volume) EXPECT_TRUE(std::isfinite(v) && v > 0);
  for (double pe : net.throat_entry_pressure) EXPECT_FALSE(std::isnan(pe));
  CapillaryForceModel forces(net, ps);
  Drying d(net, opt);
  const double m0 = d.initial_liquid_mass();
  EXPECT_GT(m0, 0.0);
  double prev_t = 0, prev_s = 1.0, integral = 0;
  std::vector<double> checks{0.9, 0.5, 0.2};
  JumpRecord r;
  while (d.step(r)) {
    ++out.jumps;
    EXPECT_TRUE(std::isfinite(r.time_s) && r.time_s >= prev_t) << "jump " << r.step;
    EXPECT_TRUE(std::isfinite(r.evaporation_rate_kg_s) && r.evaporation_rate_kg_s > 0) << "jump " << r.step;
    EXPECT_LE(r.saturation, prev_s) << "jump " << r.step;
    integral += r.evaporation_rate_kg_s * (r.time_s - prev_t);
    prev_t = r.time_s;
    prev_s = r.saturation;
    if (!checks.empty() && r.saturation <= checks.front()) {
      checks.erase(checks.begin());
      const auto p = d.pore_pressures();
      for (double v : p) EXPECT_TRUE(std::isfinite(v) && v <= 0);
      CapillaryForces f = forces.evaluate(p);
      Vec3 total{0, 0, 0};
      double biggest = 0;
      for (const auto& v : f.particle) total = geometry::add(total, v), biggest = std::max(biggest, geometry::norm(v));
      for (const auto& v : f.wall) total = geometry::add(total, v);
      // round-off of a sum of ~1e4 terms, each at most the largest force
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(total[k], 0.0, 1e-9 * biggest) << "S = " << r.saturation;
    }
  }
  out.drying_time = d.time();
  EXPECT_GT(out.jumps, 0u);
  EXPECT_TRUE(std::isfinite(d.time()));
  // relative mass balance to round-off (Neumaier-summed evaporated mass)
  EXPECT_NEAR((m0 - d.liquid_mass() - d.evaporated_mass()) / m0, 0.0, 1e-12);
  EXPECT_NEAR((m0 - d.liquid_mass() - integral) / m0, 0.0, 1e-9);
  return out;
}

ParticleSet scaled(ParticleSet ps, double factor) {
  for (auto& c : ps.centre) c = geometry::scale(c, factor);
  for (auto& r : ps.radius) r *= factor;
  ps.box_lo = geometry::scale(ps.box_lo, factor);
  ps.box_hi = geometry::scale(ps.box_hi, factor);
  return ps;
}

ParticleSet simple_cubic(int n, double R) {
  ParticleSet ps;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        ps.id.push_back(static_cast<std::int64_t>(ps.size()) + 1);
        ps.type.push_back(1);
        ps.centre.push_back({(2 * i + 1) * R, (2 * j + 1) * R, (2 * k + 1) * R});
        ps.radius.push_back(R);
      }
  ps.box_lo = {0, 0, 0};
  ps.box_hi = {2 * n * R, 2 * n * R, 2 * n * R};
  return ps;
}

ParticleSet poly150() { return fixtures::random_packing(150, 1e-4, 3e-4, 2e-3, 12, 0.0); }

}  // namespace

TEST(Extremes, VapourPressureCloseToTotalPressure) {
  // 3 K below boiling: p_v* = 0.90 P, the Stefan factor ln(P/(P - p_v*)) = 2.3 against
  // p_v*/P = 0.90 in Fick's law; and p_v* = 0.999 P set directly (factor 6.9)
  DryingOptions o;
  o.temperature_K = water_boiling_temperature(o.pressure_Pa) - 3.0;
  EXPECT_GT(o.saturation_pressure() / o.pressure_Pa, 0.88);
  auto a = dry_and_check(poly150(), o);
  DryingOptions q;
  q.vapour_pressure_Pa = 0.999 * q.pressure_Pa;
  auto b = dry_and_check(poly150(), q);
  // the duration scales with 1 / ln((P - p_inf)/(P - p_v*)) when only the driving force changes
  DryingOptions r = q;
  r.vapour_pressure_Pa = 0.9 * r.pressure_Pa;
  auto c = dry_and_check(poly150(), r);
  EXPECT_NEAR(b.drying_time / c.drying_time, std::log(10.0) / std::log(1000.0), 1e-9);
  EXPECT_GT(a.drying_time, 0);
}

TEST(Extremes, HumidAir) {
  DryingOptions o;
  o.relative_humidity = 0.999;
  auto humid = dry_and_check(poly150(), o);
  auto dry = dry_and_check(poly150(), {});
  // Stefan: t ∝ 1/ln((P - p_inf)/(P - p_v*)); same pore sequence, so the ratio is exact
  const double P = o.pressure_Pa, pv = o.saturation_pressure();
  EXPECT_NEAR(humid.drying_time / dry.drying_time, std::log(P / (P - pv)) / std::log((P - 0.999 * pv) / (P - pv)), 1e-9);
}

TEST(Extremes, BoundaryLayerFarThinnerThanAPoreAndFarThickerThanTheSample) {
  for (auto model : {BoundaryLayerModel::grid, BoundaryLayerModel::column}) {
    DryingOptions thin, thick;
    thin.boundary_layer = thick.boundary_layer = model;
    thin.boundary_layer_thickness_m = 1e-7;    // 1/1000 of the smallest radius
    thick.boundary_layer_thickness_m = 0.2;   // 100 x the sample height
    auto a = dry_and_check(poly150(), thin);
    auto b = dry_and_check(poly150(), thick);
    EXPECT_LT(a.drying_time, b.drying_time);
  }
}

TEST(Extremes, RadiusRatioTen) {
  // 30 coarse spheres of 2e-4 m among fine ones of 2e-5 m
  ParticleSet ps = fixtures::random_packing(30, 2e-4, 2e-4, 1.6e-3, 9, 0.0);
  ParticleSet fine = fixtures::random_packing(20000, 2e-5, 2e-5, 1.6e-3, 10, 0.0);
  for (std::size_t i = 0; i < fine.size() && ps.size() < 1500; ++i) {
    bool free = true;
    for (std::size_t j = 0; j < 30 && free; ++j)
      free = geometry::norm(geometry::sub(fine.centre[i], ps.centre[j])) > 2.2e-4;
    if (!free) continue;
    ps.id.push_back(static_cast<std::int64_t>(ps.size()) + 1);
    ps.type.push_back(2);
    ps.centre.push_back(fine.centre[i]);
    ps.radius.push_back(2e-5);
  }
  ASSERT_GT(ps.size(), 1000u);
  auto out = dry_and_check(ps, {});
  EXPECT_EQ(out.report.hidden_spheres, 0);
}

TEST(Extremes, CubicLatticesWithTiesEverywhere) {
  // simple cubic: 8 cospherical centres per cube, CGAL splits each cube into flat tetrahedra
  const double R = 1e-4;
  ParticleSet sc = simple_cubic(4, R);
  Network net = build_network(sc, {});
  double vsum = 0;
  for (double v : net.pore_volume) vsum += v;
  // however CGAL splits the cubes, the pores tile box minus spheres: (8 - 4/3 pi) R^3 per cube
  EXPECT_NEAR(vsum / (64 * (8.0 - 4.0 / 3.0 * M_PI) * R * R * R), 1.0, 1e-9);
  auto a = dry_and_check(sc, {});
  EXPECT_EQ(a.jumps, net.n_pores());  // touching, not overlapping: every pore dries
  auto fcc = dry_and_check(fixtures::fcc_block(2, R), {});
  EXPECT_GT(fcc.jumps, 50u);
}

TEST(Extremes, SingleParticleLayer) {
  // one layer of spheres on a square grid; the box is one diameter high
  ParticleSet ps;
  const double R = 1e-4;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) {
      ps.id.push_back(static_cast<std::int64_t>(ps.size()) + 1);
      ps.type.push_back(1);
      ps.centre.push_back({(2 * i + 1) * R, (2 * j + 1) * R, R});
      ps.radius.push_back(R);
    }
  ps.box_lo = {0, 0, 0};
  ps.box_hi = {16 * R, 16 * R, 2 * R};
  dry_and_check(ps, {});
}

TEST(Extremes, MicrometreAndCentimetreParticles) {
  // the same packing at 1 um and 10 mm smallest radii: geometry scales exactly, so the
  // emptying sequence is the same; the durations follow t ∝ L^2 only with a boundary layer
  // scaled alike
  auto base = poly150();
  for (double smallest : {1e-6, 1e-2}) {
    const double f = smallest / 1e-4;
    DryingOptions o;
    o.boundary_layer_thickness_m = 1e-3 * f;
    auto a = dry_and_check(scaled(base, f), o);
    auto ref = dry_and_check(base, {});
    EXPECT_EQ(a.jumps, ref.jumps);
    EXPECT_NEAR(a.drying_time / ref.drying_time, f * f, 1e-6 * f * f);
  }
}

TEST(Extremes, OverlappingParticles) {
  // FCC of touching spheres inflated by 0.5 % and 5 %: every neighbour pair overlaps
  for (double inflate : {1.005, 1.05}) {
    auto ps = fixtures::fcc_block(2, 1e-4);
    for (auto& r : ps.radius) r *= inflate;
    auto out = dry_and_check(ps, {});
    EXPECT_GT(out.report.cells_with_overlap, 0);
  }
  auto ps = poly150();
  for (auto& r : ps.radius) r *= 1.05;
  dry_and_check(ps, {});
}

TEST(Extremes, HiddenSphere) {
  auto ps = fixtures::random_packing(100, 2e-4, 3e-4, 2.5e-3, 17, 0.0);
  Vec3 c = ps.centre[0];
  ps.id.push_back(1000);
  ps.type.push_back(1);
  ps.centre.push_back({c[0] + 1e-6, c[1], c[2]});
  ps.radius.push_back(1e-5);
  auto out = dry_and_check(ps, {});
  EXPECT_EQ(out.report.hidden_spheres, 1);
}

TEST(Extremes, ClusterBehindAnAlmostClosedThroat) {
  // In this model a liquid cluster without any gas path never gets one (a cluster's
  // neighbours through open throats are its own pores or gas); what can happen is a cluster
  // whose only gas path is a throat of tiny area: it evaporates, slowly, and the run waits
  // for it. Poly packing with the throats around pore k shrunk to 1e-9 of their area.
  auto ps = poly150();
  Network net = build_network(ps, {});
  const std::int64_t k = static_cast<std::int64_t>(net.n_pores() / 2);
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_conns[t][0] == k || net.throat_conns[t][1] == k) {
      net.throat_area[t] *= 1e-9;
      net.throat_radius[t] *= 1e-3;  // entry pressure x 1000: it empties last
      net.throat_entry_pressure[t] *= 1e3;
    }
  Drying d(net, {});
  const double m0 = d.initial_liquid_mass();
  JumpRecord r;
  double last = 0, before_last = 0;
  std::int64_t last_pore = -1;
  while (d.step(r)) before_last = last, last = r.time_s, last_pore = r.emptied_pore;
  // what is left are pores enclosed by closed throats (overlapping particles), never k
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    if (!(d.liquid_volume()[p] > 0)) continue;
    for (std::size_t t = 0; t < net.n_throats(); ++t)
      if (net.throat_conns[t][0] == std::int64_t(p) || net.throat_conns[t][1] == std::int64_t(p))
        EXPECT_TRUE(net.throat_area[t] == 0 || net.throat_radius[t] == 0) << "pore " << p << " is not enclosed";
  }
  EXPECT_EQ(last_pore, k);
  EXPECT_GT(last - before_last, 0.5 * last);  // the run waited for it longer than for all the rest
  EXPECT_NEAR((m0 - d.liquid_mass() - d.evaporated_mass()) / m0, 0.0, 1e-12);
}

TEST(Extremes, RefusedUpFront) {
  // what cannot be dried is refused before any work, naming what to change
  auto expect_refused = [](auto&& fn, const std::string& fragment) {
    try {
      fn();
      ADD_FAILURE() << "not refused: " << fragment;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  DryingOptions boil;
  boil.temperature_K = 374.0;
  expect_refused([&] { boil.validate(); }, "water boils at 373.");
  DryingOptions saturated;
  saturated.relative_humidity = 1.0;
  expect_refused([&] { saturated.validate(); }, "at 1 nothing evaporates");
  ParticleSet empty;
  empty.box_hi = {1e-3, 1e-3, 1e-3};
  expect_refused([&] { build_network(empty, {}); }, "the packing is empty");
}
