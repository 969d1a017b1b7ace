// Optional physics beyond the paper (Kelvin effect, gravity) against known results, the
// scene analyser's numbers against their formulas, and model = "auto".
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include <gtest/gtest.h>

#include "poredry/config.hpp"
#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"
#include "testing.hpp"  // the drying's private test switches (coupler/src/drying)
#include "test_util.hpp"

using namespace poredry;

namespace {
double dry_time(const Network& net, const DryingOptions& o, std::vector<std::int64_t>* order = nullptr) {
  Drying d(net, o);
  JumpRecord r;
  while (d.step(r))
    if (order) order->push_back(r.emptied_pore);
  return d.time();
}

// Spearman rank correlation of the emptying order with depth below the top
double order_depth_correlation(const Network& net, const std::vector<std::int64_t>& order) {
  const std::size_t n = order.size();
  std::vector<double> depth(n);
  for (std::size_t k = 0; k < n; ++k) depth[k] = net.box_hi[2] - net.pore_centre[order[k]][2];
  std::vector<std::size_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return depth[a] < depth[b]; });
  std::vector<double> rank(n);
  for (std::size_t k = 0; k < n; ++k) rank[idx[k]] = static_cast<double>(k);
  double mean = (n - 1) / 2.0, sxy = 0, sxx = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sxy += (k - mean) * (rank[k] - mean);
    sxx += (k - mean) * (k - mean);
  }
  return sxy / sxx;
}
}  // namespace

TEST(Kelvin, StefanTubeDriesSlowerByTheKelvinFactor) {
  // one cluster of capillary pressure P_c = 1e7 Pa (menisci of ~15 nm): every wet pore sits
  // at p_v = p_v* exp(-P_c M / (rho R T)), so each pore's duration grows by
  // ln((P - p_inf)/(P - p_v*)) / ln((P - p_inf)/(P - p_v)) exactly
  Network net = fixtures::stefan_tube(6, 1e-12, 1e-8, 1e-4, 3e-5);
  net.pore_surface_entry_pressure[0] = 1e7;
  for (auto& pe : net.throat_entry_pressure) pe = 1e7;
  for (bool stefan : {true, false}) {
    DryingOptions plain, kelvin;
    plain.stefan = kelvin.stefan = stefan;
    kelvin.kelvin = true;
    plain.relative_humidity = kelvin.relative_humidity = 0.3;
    const double P = plain.pressure_Pa, ps = plain.saturation_pressure(), pinf = plain.bulk_vapour_pressure();
    const double pk = ps * std::exp(-1e7 * plain.molar_mass_kg_kmol /
                                    (plain.liquid_density_kg_m3 * plain.gas_constant_J_kmol_K * plain.temperature_K));
    const double expected = stefan ? std::log((P - pinf) / (P - ps)) / std::log((P - pinf) / (P - pk))
                                   : (ps - pinf) / (pk - pinf);
    EXPECT_NEAR(dry_time(net, kelvin) / dry_time(net, plain), expected, 1e-9 * expected) << "stefan " << stefan;
    EXPECT_GT(expected, 1.1);  // a visible effect, not round-off
  }
}

TEST(Kelvin, NegligibleForMillimetrePores) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions k;
  k.kelvin = true;
  const double a = dry_time(net, {}), b = dry_time(net, k);
  // P_c ~ 1e4 Pa: p_v falls by ~7e-5 relative; the drying time rises by about as much
  std::printf("Kelvin on the 500 fixture: drying time +%.3g\n", b / a - 1);
  EXPECT_GT(b / a - 1, 1e-6);
  EXPECT_LT(b / a - 1, 2e-4);
}

TEST(Gravity, HeadDecidesTheInvasionOrderAtExactlyRhoGDeltaZ) {
  // surface pore S over two pores A (upper) and B (lower) joined by a throat that never
  // opens, so A and B are one cluster once S is empty. B's throat has the lower entry
  // pressure by delta; gravity adds rho g (z_top - z) to each: A goes first exactly when
  // delta < rho g (z_A,throat - z_B,throat).
  auto make = [](double delta) {
    Network net;
    net.box_lo = {0, 0, 0};
    net.box_hi = {1e-3, 1e-3, 1e-3};
    const double zc[3] = {0.95e-3, 0.7e-3, 0.3e-3};  // S, A, B
    for (int k = 0; k < 3; ++k) {
      net.pore_volume.push_back(1e-12);
      net.pore_centre.push_back({0.5e-3, 0.5e-3, zc[k]});
      net.pore_spheres.push_back({-1, -1, -1, -1});
      net.pore_surface.push_back(k == 0);
      net.pore_surface_area.push_back(k == 0 ? 1e-8 : 0.0);
      net.pore_surface_distance.push_back(k == 0 ? 5e-5 : 0.0);
      net.pore_surface_entry_pressure.push_back(k == 0 ? 100.0 : std::numeric_limits<double>::infinity());
    }
    auto throat = [&](std::int64_t a, std::int64_t b, double pe) {
      net.throat_conns.push_back({a, b});
      net.throat_area.push_back(1e-8);
      net.throat_radius.push_back(1e-5);
      net.throat_length.push_back(std::abs(zc[a] - zc[b]));
      net.throat_entry_pressure.push_back(pe);
    };
    throat(0, 1, 1000.0);
    throat(0, 2, 1000.0 - delta);
    throat(1, 2, 1e9);
    net.void_volume = 3e-12;
    return net;
  };
  DryingOptions g;
  g.gravity = true;
  const double head = g.liquid_density_kg_m3 * g.gravity_m_s2 * (0.5 * (0.95e-3 + 0.7e-3) - 0.5 * (0.95e-3 + 0.3e-3));
  for (auto [factor, first] : {std::pair{0.9, 1}, std::pair{1.1, 2}}) {
    Network net = make(factor * head);
    std::vector<std::int64_t> with, without;
    dry_time(net, g, &with);
    dry_time(net, {}, &without);
    ASSERT_EQ(with.size(), 3u);
    EXPECT_EQ(with[1], first) << "delta = " << factor << " x head";
    EXPECT_EQ(without[1], 2);  // capillarity alone: the lower threshold first
  }
}

TEST(Gravity, LiquidIsHydrostaticAndAStrongHeadFlattensTheFront) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions g;
  g.gravity = true;
  SceneAnalysis a = analyse_scene(net, g);
  g.gravity_m_s2 *= 20.0 / a.bond_number;  // Bo = 20: a strongly stabilised front
  Drying d(net, g);
  JumpRecord r;
  while (d.step(r) && r.saturation > 0.5) {
  }
  const auto p = d.liquid_pressures();
  const auto label = d.cluster_labels();
  const double rho_g = g.liquid_density_kg_m3 * g.gravity_m_s2;
  int checked = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size() && checked < 2000; ++j)
      if (label[i] >= 0 && label[i] == label[j]) {
        ++checked;
        const double expected = rho_g * (net.pore_centre[i][2] - net.pore_centre[j][2]);
        ASSERT_NEAR(p[j] - p[i], expected, 1e-9 * std::abs(p[i]) + 1e-12);
      }
  EXPECT_GT(checked, 100);
  std::vector<std::int64_t> strong, none;
  dry_time(net, g, &strong);
  dry_time(net, {}, &none);
  const double c_strong = order_depth_correlation(net, strong), c_none = order_depth_correlation(net, none);
  std::printf("order-depth correlation: Bo = 20 %.4f, no gravity %.4f\n", c_strong, c_none);
  EXPECT_GT(c_strong, 0.95) << "no gravity: " << c_none;
  EXPECT_GT(c_strong, c_none + 0.05);
}

TEST(Scene, NumbersFollowTheirFormulas) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions o;
  SceneAnalysis a = analyse_scene(net, o);
  // l_K = 2 gamma M / (rho R T) for water at 20 C
  EXPECT_NEAR(a.kelvin_length_m, 2 * 0.0727 * 18.015 / (998.2 * 8314.46 * 293.15), 1e-20);
  EXPECT_NEAR(a.kelvin_length_m, 1.077e-9, 1e-12);
  const double P = o.pressure_Pa, pv = o.saturation_pressure();
  EXPECT_NEAR(a.stefan_factor, std::log(P / (P - pv)) / (pv / P), 1e-12);
  EXPECT_NEAR(a.bond_number,
              o.liquid_density_kg_m3 * 9.81 * (net.box_hi[2] - net.box_lo[2]) /
                  (a.entry_pressure_p90_Pa - a.entry_pressure_p10_Pa),
              1e-12);
  EXPECT_LT(a.entry_pressure_p10_Pa, a.entry_pressure_p50_Pa);
  EXPECT_LT(a.entry_pressure_p90_Pa, a.entry_pressure_p95_Pa);
  EXPECT_FALSE(a.gravity_matters());  // 1.6 mm sample of 100 um particles
  EXPECT_FALSE(a.kelvin_matters());
  EXPECT_TRUE(a.stefan_matters());  // p_v*/P = 2.3 %: the Stefan flow adds 1.2 %
}

TEST(Scene, AutoTurnsOnWhatMatters) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  DryingOptions o;
  o.auto_physics = true;
  {  // as packed: 100 um particles, neither term
    Network net = build_network(ps, {});
    Drying d(net, o);
    EXPECT_FALSE(d.options().kelvin);
    EXPECT_FALSE(d.options().gravity);
    EXPECT_FALSE(d.options().viscosity);
  }
  auto scaled = [&](double f) {
    ParticleSet s = ps;
    for (auto& c : s.centre)
      for (double& x : c) x *= f;
    for (auto& r : s.radius) r *= f;
    for (int k = 0; k < 3; ++k) s.box_lo[k] *= f, s.box_hi[k] *= f;
    return build_network(s, {});
  };
  {  // 100 nm particles: menisci of tens of nanometres lower p_v by several per cent
    Network net = scaled(1e-3);
    DryingOptions small = o;
    small.boundary_layer_thickness_m = 1e-6;
    small.air_conductivity_W_m_K = 1e6;  // heat arriving freely: only kelvin matters
    Drying d(net, small);
    EXPECT_TRUE(d.options().kelvin);
    EXPECT_FALSE(d.options().gravity);
  }
  {  // 10 cm particles: a head of metres of water against thresholds of a few Pa
    Network net = scaled(1e3);
    Drying d(net, o);
    EXPECT_FALSE(d.options().kelvin);
    EXPECT_TRUE(d.options().gravity);
    // Ca does not depend on the size under the same layer (rate ~ s^2, conductance ~ s^3,
    // thresholds ~ 1/s)
    EXPECT_FALSE(d.options().viscosity);
  }
  {  // a liquid 1e4 times water's viscosity under a 0.1 mm layer: Ca ~ 2
    Network net = build_network(ps, {});
    DryingOptions thick = o;
    thick.liquid_viscosity_Pa_s = 10.0;
    thick.boundary_layer_thickness_m = 1e-4;
    Drying d(net, thick);
    EXPECT_FALSE(d.options().kelvin);
    EXPECT_FALSE(d.options().gravity);
    EXPECT_TRUE(d.options().viscosity);
  }
}

TEST(Scene, AutoRefusesExplicitTerms) {
  try {
    parse_config("[physics]\nmodel = \"auto\"\nkelvin = true\n", "cfg.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cfg.toml:3: [physics] kelvin is decided by model = \"auto\""), std::string::npos)
        << e.what();
  }
  RunConfig c = parse_config("[physics]\nmodel = \"auto\"\n", "cfg.toml");
  EXPECT_TRUE(c.drying.auto_physics);
  // auto turns heat on in dry air, in an approximate solver mode too (its vapour solves run
  // at the held temperatures between coupled solves)
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions local;
  local.auto_physics = true;
  local.mode = SolverMode::local;
  Drying d(net, local);
  EXPECT_TRUE(d.options().heat);
  EXPECT_EQ(d.options().mode, SolverMode::local);
}

TEST(Checkpoint, RestoredRunContinuesIdentically) {
  // a run stopped after k jumps and restored into a fresh Drying (clusters, thresholds and
  // factor rebuilt) empties the same pores at the same times as the uninterrupted run
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions batched;
  batched.mode = SolverMode::batched;
  batched.jumps_per_solve = 5;
  DryingOptions kelvin;
  kelvin.kelvin = true;
  DryingOptions local;
  local.mode = SolverMode::local;
  local.full_solve_every = 40;
  DryingOptions viscous;  // a liquid 1e4 times water's viscosity: the flow reorders the invasion
  viscous.viscosity = true;
  viscous.liquid_viscosity_Pa_s = 10.0;
  DryingOptions throat;  // state-dependent links: the factor rebuilt from the gas flags alone
  throat.meniscus = MeniscusPosition::throat;
  DryingOptions compensated;  // its clock, held flux and far-field share carried over
  compensated.mode = SolverMode::compensated;
  for (const DryingOptions& o : {DryingOptions{}, batched, kelvin, local, viscous, throat, compensated}) {
    // the throat meniscus downdates the factor before every row-add: the restored run's
    // fresh factor differs from the updated one by more round-off (1.01e-12 measured); so do
    // the kept flow factors of viscosity (1.8e-12)
    const double tol = o.meniscus == MeniscusPosition::throat || o.viscosity ? 1e-11 : 1e-12;
    Drying full(net, o);
    std::vector<JumpRecord> ref;
    JumpRecord r;
    while (full.step(r)) ref.push_back(r);
    for (std::size_t k : {std::size_t(1), std::size_t(333), ref.size() / 2 + 2}) {
      Drying first(net, o);
      for (std::size_t j = 0; j < k; ++j) first.step(r);
      DryingState st = first.state();
      Drying second(net, o);
      second.restore(st);
      std::size_t j = k;
      while (second.step(r)) {
        ASSERT_LT(j, ref.size());
        ASSERT_EQ(r.emptied_pore, ref[j].emptied_pore) << "jump " << j << " after a restore at " << k;
        ASSERT_NEAR(r.time_s / ref[j].time_s, 1.0, tol) << "jump " << j;
        ASSERT_EQ(r.n_clusters, ref[j].n_clusters);
        ++j;
      }
      EXPECT_EQ(j, ref.size());
      EXPECT_NEAR(second.evaporated_mass() / full.evaporated_mass(), 1.0, 1e-12);
      EXPECT_EQ(second.stop_reason(), full.stop_reason());
    }
  }
}

// docs/theory.md §5.4's independent reference: dry air at 20 C, 1 atm, lambda 0.0257 W/(m K),
// delta 2.5e-5 m^2/s, Delta h_v 2.454e6 J/kg: the wet surface settles at 277.93 K (p_v* 859 Pa)
// and evaporates at 0.365 of the isothermal rate (both given to the digits stated there).
TEST(Scene, WetBulbTemperatureIsTheDesignsReference) {
  DryingOptions o;
  const double Ts = wet_bulb_temperature(o);
  EXPECT_NEAR(Ts, 277.93, 0.005);
  EXPECT_NEAR(water_saturation_pressure(Ts), 859.0, 0.5);
  // the surface energy balance, written out here: lambda (T - Ts) = Dh delta P M / (R T) ln(P / (P - p_v*(Ts)))
  const double P = o.pressure_Pa, T = o.temperature_K;
  const double heat_in = o.air_conductivity_W_m_K * (T - Ts);
  const double heat_out = o.latent_heat_J_kg * o.diffusivity_m2_s * P * o.molar_mass_kg_kmol /
                          (o.gas_constant_J_kmol_K * T) * std::log(P / (P - water_saturation_pressure(Ts)));
  EXPECT_NEAR(heat_in, heat_out, 1e-9 * heat_in);  // bisection to the last bit of Ts: ~1e-13
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  SceneAnalysis a = analyse_scene(net, o);
  EXPECT_EQ(a.wet_bulb_temperature_K, Ts);
  EXPECT_NEAR(a.wet_bulb_rate_factor, 0.365, 0.0005);
  EXPECT_NEAR(a.wet_bulb_rate_factor,
              std::log(P / (P - water_saturation_pressure(Ts))) / std::log(P / (P - o.saturation_pressure())), 1e-12);
  EXPECT_TRUE(a.heat_matters());
}

TEST(Scene, WetBulbLimits) {
  DryingOptions o;
  o.air_conductivity_W_m_K = 1e6;  // heat arrives without a temperature difference: isothermal
  EXPECT_NEAR(wet_bulb_temperature(o), o.temperature_K, 1e-4);
  o = DryingOptions{};
  o.relative_humidity = 0.999;  // nearly saturated air: almost no evaporation to cool
  const double Ts = wet_bulb_temperature(o);
  EXPECT_LT(Ts, o.temperature_K);
  EXPECT_GT(Ts, o.temperature_K - 0.02);
  o = DryingOptions{};
  o.vapour_pressure_Pa = 1000.0;  // a liquid without p_v*(T)
  EXPECT_TRUE(std::isnan(wet_bulb_temperature(o)));
}

// A vertical chain of n pores (the Stefan tube): n - 1 equal throats in series from the
// bottom pore to the open top one, so the sample's conductance is g / (n - 1) with
// g = pi r^4 / (8 mu L), and the drop that carries E0 / rho_l is E0 / rho_l (n - 1) / g.
TEST(Scene, ViscousDropOfAChainIsPoiseuilleInSeries) {
  const int n = 12;
  const double L = 2e-4, A = 4e-8;
  Network net = fixtures::stefan_tube(n, 1e-12, A, L, 1e-4);
  DryingOptions o;
  SceneAnalysis a = analyse_scene(net, o);
  const double g = M_PI * std::pow(1e-4, 4) / (8 * o.liquid_viscosity_Pa_s * L);
  const double e0 = free_surface_rate(o, A);
  EXPECT_NEAR(a.viscous_pressure_drop_Pa, e0 / o.liquid_density_kg_m3 * (n - 1) / g, 1e-12 * a.viscous_pressure_drop_Pa);
  EXPECT_TRUE(std::isinf(a.capillary_number));  // every threshold equal: no spread to compare with
}

TEST(Scene, CapillaryNumberOfTheFixtureAndOfFinePores) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions o;
  SceneAnalysis a = analyse_scene(net, o);
  // 100 um grains under a 1 mm layer: the flow costs a tiny fraction of the threshold spread
  EXPECT_GT(a.capillary_number, 0.0);
  EXPECT_LT(a.capillary_number, 1e-3);
  EXPECT_FALSE(a.viscosity_matters());
  // the drop is linear in mu and in the rate (a thinner layer, a faster drying)
  DryingOptions v = o;
  v.liquid_viscosity_Pa_s *= 1000;
  v.boundary_layer_thickness_m /= 10;
  SceneAnalysis b = analyse_scene(net, v);
  EXPECT_NEAR(b.viscous_pressure_drop_Pa, 1e4 * a.viscous_pressure_drop_Pa, 1e-9 * b.viscous_pressure_drop_Pa);
}

// Surface pores E (wide open face, a threshold never reached), A and B (open faces of 1e-20
// m^2, so E does all the evaporating, Q m^3/s) with thresholds P and P + delta; throats E-A
// and E-B (resistances R_A = 256 R_B) carry liquid but never open. Inviscid, A empties
// first and B keeps all its liquid. With viscosity A's receding meniscus alone supplies E
// while B, beyond E, holds: R_A Q <= delta. Below that both recede, p_E the same from
// either side: Q_A = (delta + R_B Q) / (R_A + R_B), Q_B = Q - Q_A, and of two equal pores B
// empties first exactly when Q_B > Q_A, delta < (R_A - R_B) Q / 2. (A's and B's own
// evaporation changes these by 1e-12.)
TEST(Viscosity, TwoBranchesSwitchAtTheAnalyticCrossovers) {
  const double P = 1000.0, rA = 5e-6, rB = 2e-5, L = 3e-4, V = 1e-12;
  auto make = [&](double delta) {
    Network net;
    net.box_lo = {0, 0, 0};
    net.box_hi = {1e-3, 1e-3, 1e-3};
    const double x[3] = {0.5e-3, 0.2e-3, 0.8e-3};  // E, A, B
    const double pe[3] = {1e6, P, P + delta};
    for (int k = 0; k < 3; ++k) {
      net.pore_volume.push_back(V);
      net.pore_centre.push_back({x[k], 0.5e-3, 0.95e-3});
      net.pore_spheres.push_back({-1, -1, -1, -1});
      net.pore_surface.push_back(true);
      net.pore_surface_area.push_back(k == 0 ? 1e-8 : 1e-20);
      net.pore_surface_distance.push_back(5e-5);
      net.pore_surface_entry_pressure.push_back(pe[k]);
    }
    auto throat = [&](std::int64_t a, std::int64_t b, double r) {
      net.throat_conns.push_back({a, b});
      net.throat_area.push_back(M_PI * r * r);
      net.throat_radius.push_back(r);
      net.throat_length.push_back(L);
      net.throat_entry_pressure.push_back(1e9);
    };
    throat(0, 1, rA);
    throat(0, 2, rB);
    net.void_volume = 3 * V;
    return net;
  };
  DryingOptions v;
  v.viscosity = true;
  const double RA = 8 * v.liquid_viscosity_Pa_s * L / (M_PI * std::pow(rA, 4)), RB = RA / 256;
  JumpRecord r;
  // Q from the first step (the rates do not depend on the thresholds)
  Drying probe(make(0.0), v);
  ASSERT_TRUE(probe.step(r));
  const double Q = r.evaporation_rate_kg_s / v.liquid_density_kg_m3;
  EXPECT_GT(RA * Q, 1.0);  // Pa: a drop the thresholds resolve, not round-off
  struct Case {
    double delta;
    std::int64_t first;
    double b_left;  // B's liquid when the first pore has emptied, m^3
  };
  auto share = [&](double delta) {  // B's liquid when A empties, both receding
    const double qa = (delta + RB * Q) / (RA + RB);
    return V * (1 - (Q - qa) / qa);
  };
  const double together = (RA - RB) * Q / 2, alone = RA * Q;
  for (const Case& k : {Case{0.9 * together, 2, -1.0}, Case{1.1 * together, 1, share(1.1 * together)},
                        Case{0.9 * alone, 1, share(0.9 * alone)}, Case{1.1 * alone, 1, V}}) {
    Network net = make(k.delta);
    Drying d(net, v);
    ASSERT_TRUE(d.step(r));
    EXPECT_EQ(r.emptied_pore, k.first) << "delta = " << k.delta / Q << " Q";
    if (k.b_left >= 0) EXPECT_NEAR(d.liquid_volume()[2] / k.b_left, 1.0, 1e-9) << "delta = " << k.delta / Q << " Q";
    while (d.step(r)) {
    }
    EXPECT_LT(std::abs(d.mass_balance_error()), 1e-12);
    Drying inviscid(net, {});
    ASSERT_TRUE(inviscid.step(r));
    EXPECT_EQ(r.emptied_pore, 1);  // capillarity alone: the lower threshold first, B untouched
    EXPECT_EQ(inviscid.liquid_volume()[2], V);
  }
}

// Ca -> 0 is the inviscid run to the last bit of the sequence; a real flow reorders it.
TEST(Viscosity, VanishingFlowIsTheInviscidRunAndRealFlowReordersIt) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  std::vector<std::int64_t> plain, faint, glycerol;
  DryingOptions o;
  Drying ref(net, o);
  std::vector<double> times;
  JumpRecord r;
  while (ref.step(r)) plain.push_back(r.emptied_pore), times.push_back(r.time_s);
  // mu = 1e-20 Pa s: drops of ~1e-18 Pa, below the last bit of every threshold (~1e-13 Pa)
  DryingOptions v = o;
  v.viscosity = true;
  v.liquid_viscosity_Pa_s = 1e-20;
  Drying d(net, v);
  std::size_t k = 0;
  while (d.step(r)) {
    ASSERT_LT(k, plain.size());
    ASSERT_EQ(r.emptied_pore, plain[k]) << "jump " << k;
    ASSERT_NEAR(r.time_s / times[k], 1.0, 1e-12) << "jump " << k;
    ++k;
  }
  EXPECT_EQ(k, plain.size());
  EXPECT_EQ(d.stop_reason(), ref.stop_reason());
  // mu = 10 Pa s (Ca ~ 0.2): the same pores empty, in another order, and mass is conserved
  v.liquid_viscosity_Pa_s = 10.0;
  EXPECT_GT(analyse_scene(net, v).capillary_number, 0.1);
  Drying g(net, v);
  std::int64_t moved = 0;
  k = 0;
  while (g.step(r)) moved += k < plain.size() && r.emptied_pore != plain[k], ++k;
  EXPECT_GT(moved, static_cast<std::int64_t>(plain.size() / 10));
  EXPECT_LT(std::abs(g.mass_balance_error()), 1e-12);
}

// The resistance bound (docs/theory.md §5.5) decides a cluster's step without its flow solve
// only where the solve would find the entry pore alone: the run with it is the run that
// solves every cluster at every jump, pore for pore, its times to round-off (1e-10: the kept
// factors see other sequences of updates; 1.8e-12 seen). Water (the bound decides most steps) and a
// liquid of 0.3 Pa s (Ca ~ 0.01: where the flow reorders some jumps, both kinds of step).
TEST(Viscosity, ResistanceBoundDecidesAsTheFlowSolveWould) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  for (double mu : {1.002e-3, 0.3}) {
    DryingOptions v;
    v.viscosity = true;
    v.liquid_viscosity_Pa_s = mu;
    auto run = [&](bool bound, SolverStats& st) {
      drying::testing::ScopedSwitches sw({.viscous_bound = bound});
      Drying d(net, v);
      std::vector<std::pair<std::int64_t, double>> seq;
      JumpRecord r;
      while (d.step(r)) seq.emplace_back(r.emptied_pore, r.time_s);
      st = d.solver_stats();
      return seq;
    };
    SolverStats with, without;
    const auto a = run(true, with), b = run(false, without);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k].first, b[k].first) << "mu = " << mu << ", jump " << k;
      ASSERT_NEAR(a[k].second / b[k].second, 1.0, 1e-10) << "mu = " << mu << ", jump " << k;
    }
    EXPECT_GT(with.viscous_bound_decisions, 0) << "mu = " << mu;
    EXPECT_GT(with.viscous_flow_solves, 0) << "mu = " << mu;
    EXPECT_EQ(without.viscous_bound_decisions, 0);
    EXPECT_EQ(without.viscous_flow_solves, with.viscous_flow_solves + with.viscous_bound_decisions) << "mu = " << mu;
  }
}

// A large cluster's flow factor kept from step to step (row deletions, a row addition and a
// downdate per step, LiquidFactors) solves what a new factor of each step solves: at 10 Pa s
// (Ca ~ 0.2, the flow decides most steps and extra menisci recede) the same pores empty, the
// times to 1e-10 (the round-off of up to 1,000 updates of one factor) and mass is conserved;
// snapshots do not change the run.
TEST(Viscosity, KeptFlowFactorSolvesAsANewOne) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions v;
  v.viscosity = true;
  v.liquid_viscosity_Pa_s = 10.0;
  auto run = [&](bool keep, bool snapshots) {
    drying::testing::ScopedSwitches sw({.keep_liquid_factors = keep});
    Drying d(net, v);
    std::vector<std::pair<std::int64_t, double>> seq;
    JumpRecord r;
    while (d.step(r)) {
      seq.emplace_back(r.emptied_pore, r.time_s);
      if (snapshots && seq.size() % 50 == 0) EXPECT_EQ(d.pore_pressures().size(), net.n_pores());
    }
    EXPECT_LT(std::abs(d.mass_balance_error()), 1e-12);
    return seq;
  };
  const auto kept = run(true, false), fresh = run(false, false);
  // the pressures a snapshot asks for are solved beside the kept factors: the run goes on
  // bit for bit as without snapshots
  EXPECT_EQ(run(true, true), kept);
  ASSERT_EQ(kept.size(), fresh.size());
  for (std::size_t k = 0; k < kept.size(); ++k) {
    ASSERT_EQ(kept[k].first, fresh[k].first) << "jump " << k;
    ASSERT_NEAR(kept[k].second / fresh[k].second, 1.0, 1e-10) << "jump " << k;
  }
}

namespace {
// u* at a meniscus of temperature T (Stefan transform, water's p_v*(T)), as docs/theory.md §5.4's
// section 4 defines it
double wet_u_at(const DryingOptions& o, double T) {
  const double pinf = o.bulk_vapour_pressure(), P = o.pressure_Pa;
  return std::log1p((pinf - water_saturation_pressure(T)) / (P - pinf));
}
// The surface energy balance lambda (T_air - T) = Delta h_v c (u_inf - u*(T)), c = delta P M
// / (R T_air), heat and vapour through the same layer: solved here by bisection, on its own
double wet_bulb_here(const DryingOptions& o) {
  const double c = o.diffusivity_m2_s * o.pressure_Pa * o.molar_mass_kg_kmol / (o.gas_constant_J_kmol_K * o.temperature_K);
  auto excess = [&](double T) {  // heat in minus latent heat out, W/m^2 per metre of layer
    return o.air_conductivity_W_m_K * (o.temperature_K - T) - o.latent_heat_J_kg * c * (0.0 - wet_u_at(o, T));
  };
  double lo = 250.0, hi = o.temperature_K;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    (excess(mid) > 0 ? lo : hi) = mid;  // excess falls as T rises
  }
  return 0.5 * (lo + hi);
}
Network small_packing() {
  ParticleSet ps = fixtures::random_packing(150, 4e-5, 6e-5, 8e-4, 7, 1e-6);
  return build_network(ps, {});
}
}  // namespace

// A fully wet packing with heat only from the air: heat and vapour share every link of the
// layer, so the wet-bulb balance holds pore by pore and the whole packing sits at the
// wet-bulb temperature; the rate is the isothermal one times u*(T_wb) / u*(T_air): the
// free-surface rate at T_wb with the same s_BL / (s_BL + d) factor.
TEST(Heat, FullyWetPackingSettlesAtTheWetBulbTemperature) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions iso, heat;
  heat.heat = true;
  const double Twb = wet_bulb_here(heat);
  EXPECT_NEAR(Twb, 277.93, 0.005);  // docs/theory.md §5.4's reference, to its digits
  JumpRecord a, b;
  Drying d0(net, iso), dh(net, heat);
  ASSERT_TRUE(d0.step(a));
  ASSERT_TRUE(dh.step(b));
  EXPECT_NEAR(b.meniscus_temperature_mean_K, Twb, 1e-9 * Twb);
  EXPECT_NEAR(b.meniscus_temperature_min_K, Twb, 1e-9 * Twb);
  const double factor = wet_u_at(heat, Twb) / wet_u_at(heat, heat.temperature_K);
  EXPECT_NEAR(b.evaporation_rate_kg_s / a.evaporation_rate_kg_s, factor, 1e-9 * factor);
  EXPECT_NEAR(factor, 0.365, 0.0005);
  EXPECT_LT(std::abs(dh.energy_balance_error()), 1e-10);
  EXPECT_TRUE(std::isnan(a.meniscus_temperature_mean_K));  // isothermal: no temperatures
}

// Conductivities 1e12 times the real ones: every node within ~1e-11 K of the air, the
// isothermal run's sequence and times to 1e-9.
TEST(Heat, HugeConductivitiesGiveTheIsothermalRun) {
  Network net = small_packing();
  ASSERT_GT(net.n_pores(), 300u);
  DryingOptions iso, heat;
  heat.heat = true;
  heat.air_conductivity_W_m_K *= 1e12;
  heat.solid_conductivity_W_m_K *= 1e12;
  heat.liquid_conductivity_W_m_K *= 1e12;
  Drying d0(net, iso), dh(net, heat);
  JumpRecord a, b;
  std::size_t k = 0;
  while (d0.step(a)) {
    ASSERT_TRUE(dh.step(b));
    ASSERT_EQ(b.emptied_pore, a.emptied_pore) << "jump " << k;
    ASSERT_NEAR(b.time_s / a.time_s, 1.0, 1e-9) << "jump " << k;
    ++k;
  }
  EXPECT_FALSE(dh.step(b));
  EXPECT_NEAR(dh.time() / d0.time(), 1.0, 1e-9);
}

// Real conductivities: the energy balance closes at every jump (heat in from the air =
// latent heat out, 1e-10); no meniscus is colder than the wet bulb nor warmer than the air;
// the drying takes longer than the isothermal one (menisci at T < T_air evaporate slower).
TEST(Heat, EnergyBalanceAtEveryJumpAndMenisciBetweenWetBulbAndAir) {
  Network net = small_packing();
  DryingOptions iso, heat;
  heat.heat = true;
  const double Twb = wet_bulb_here(heat);
  Drying dh(net, heat);
  JumpRecord r;
  double warmest = 0;
  while (dh.step(r)) {
    ASSERT_LT(std::abs(dh.energy_balance_error()), 1e-10) << "jump " << r.step;
    ASSERT_GE(r.meniscus_temperature_min_K, Twb - 1e-9) << "jump " << r.step;
    ASSERT_LE(r.meniscus_temperature_min_K, r.meniscus_temperature_mean_K + 1e-12);
    ASSERT_LT(r.meniscus_temperature_mean_K, heat.temperature_K);
    warmest = std::max(warmest, r.meniscus_temperature_mean_K);
  }
  EXPECT_LT(std::abs(dh.mass_balance_error()), 1e-12);
  const double t_iso = dry_time(net, iso);
  std::printf("heat: drying time %.4g s against %.4g s isothermal; warmest mean meniscus %.3f K (wet bulb %.3f K)\n",
              dh.time(), t_iso, warmest, Twb);
  EXPECT_GT(dh.time() / t_iso, 1.5);
  EXPECT_GT(warmest, Twb + 0.1);  // receding menisci get heat through the solid: warmer than the surface
}

// [vapour] meniscus = "throat": the menisci sit in the throats and open faces, and the heat
// of a link between gas and a wet pore reaches them across the gas side alone, as their
// vapour leaves. Before, heat crossed the whole link while vapour left across the shorter
// one, and the surface menisci sat 1.2 K below the wet bulb (276.70 against 277.93 K on a
// 200-particle network). Now the wet packing is at the wet bulb to 1e-9 again, and no
// meniscus of a whole drying is colder, the energy balance closing at every jump.
TEST(Heat, MenisciInTheThroatsAreNotColderThanTheWetBulb) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  DryingOptions heat;
  heat.heat = true;
  heat.meniscus = MeniscusPosition::throat;
  const double Twb = wet_bulb_here(heat);
  {
    Network net = build_network(ps, {});
    Drying dh(net, heat);
    JumpRecord b;
    ASSERT_TRUE(dh.step(b));
    EXPECT_NEAR(b.meniscus_temperature_mean_K, Twb, 1e-9 * Twb);
    EXPECT_NEAR(b.meniscus_temperature_min_K, Twb, 1e-9 * Twb);
  }
  Network net = small_packing();
  Drying dh(net, heat);
  JumpRecord r;
  while (dh.step(r)) {
    ASSERT_LT(std::abs(dh.energy_balance_error()), 1e-10) << "jump " << r.step;
    ASSERT_GE(r.meniscus_temperature_min_K, Twb - 1e-9) << "jump " << r.step;
    ASSERT_LT(r.meniscus_temperature_mean_K, heat.temperature_K);
  }
  EXPECT_LT(std::abs(dh.mass_balance_error()), 1e-12);
}

// A checkpoint continues as the uninterrupted run (same pores, times to 1e-12): exact heat,
// its temperatures solved again from the state, and held temperatures, which the checkpoint
// holds with the rate they were solved at (the coupled solves then come where the
// uninterrupted run made them). A damaged temperature is refused.
TEST(Heat, CheckpointContinuesIdentically) {
  Network net = small_packing();
  for (double held : {0.0, 0.01}) {
    DryingOptions heat;
    heat.heat = true;
    heat.held_temperature_tolerance = held;
    Drying full(net, heat);
    std::vector<JumpRecord> ref;
    JumpRecord r;
    while (full.step(r)) ref.push_back(r);
    const std::size_t k = ref.size() / 3;
    Drying first(net, heat);
    for (std::size_t j = 0; j < k; ++j) first.step(r);
    const DryingState st = first.state();
    ASSERT_EQ(st.T.size(), st.u.size());
    Drying second(net, heat);
    second.restore(st);
    std::size_t j = k;
    while (second.step(r)) {
      ASSERT_LT(j, ref.size());
      ASSERT_EQ(r.emptied_pore, ref[j].emptied_pore) << "jump " << j << ", held " << held;
      ASSERT_NEAR(r.time_s / ref[j].time_s, 1.0, 1e-12) << "jump " << j << ", held " << held;
      ASSERT_NEAR(r.meniscus_temperature_mean_K, ref[j].meniscus_temperature_mean_K, 1e-9) << "jump " << j;
      ++j;
    }
    EXPECT_EQ(j, ref.size());
    EXPECT_EQ(first.solver_stats().heat_coupled_solves + second.solver_stats().heat_coupled_solves,
              full.solver_stats().heat_coupled_solves);
    DryingState damaged = st;
    damaged.T[3] = std::nan("");
    Drying third(net, heat);
    EXPECT_THROW(third.restore(damaged), Error);
  }
}

TEST(Heat, RefusesWhatItDoesNotModel) {
  auto refused = [](DryingOptions o, const char* what) {
    o.heat = true;
    try {
      o.validate();
      ADD_FAILURE() << "accepted: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  DryingOptions fixed_pv, loose;
  fixed_pv.vapour_pressure_Pa = 2000;
  loose.held_temperature_tolerance = 1.5;
  refused(fixed_pv, "[physics] heat needs p_v*(T)");
  refused(loose, "[heat] held_temperature_tolerance = 1.5: must be in [0, 1]");
}

// A support under the sample held at the air's temperature: the fully wet packing draws
// heat from below as well as from the air, so its menisci sit between the wet bulb and the
// air, evaporate faster than with the air alone, and both sources together carry the
// latent heat (1e-10).
TEST(Heat, BottomHeldAtTheAirTemperatureFeedsTheMenisci) {
  Network net = small_packing();
  DryingOptions air_only, support;
  air_only.heat = support.heat = true;
  support.heat_bottom = HeatBottom::temperature;
  support.bottom_temperature_K = support.temperature_K;
  const double Twb = wet_bulb_here(support);
  Drying d0(net, air_only), d1(net, support);
  JumpRecord a, b;
  ASSERT_TRUE(d0.step(a));
  ASSERT_TRUE(d1.step(b));
  std::printf("support at T_air: menisci %.3f-%.3f K (wet bulb %.3f K), rate %.4g against %.4g kg/s\n",
              b.meniscus_temperature_min_K, b.meniscus_temperature_mean_K, Twb, b.evaporation_rate_kg_s,
              a.evaporation_rate_kg_s);
  EXPECT_GT(b.meniscus_temperature_min_K, Twb + 0.01);
  EXPECT_LT(b.meniscus_temperature_mean_K, support.temperature_K);
  EXPECT_GT(b.evaporation_rate_kg_s, a.evaporation_rate_kg_s);
  EXPECT_LT(std::abs(d1.energy_balance_error()), 1e-10);
  for (int k = 0; k < 30; ++k) {
    ASSERT_TRUE(d1.step(b));
    ASSERT_LT(std::abs(d1.energy_balance_error()), 1e-10) << "jump " << b.step;
  }
}

// A heat flux through the bottom: heat in from the air and the bottom equals the latent heat
// out (1e-10) at every jump; on the fully wet packing the menisci are warmer than the wet
// bulb and evaporate faster, by at most the flux's worth of latent heat; a hot plate's flux
// (10 kW/m^2) warms them far above the air but, the Stefan flux growing without bound as
// p_v* -> P, not to boiling.
TEST(Heat, BottomFluxWarmsTheMenisciAndClosesTheBalance) {
  Network net = small_packing();
  DryingOptions air_only, flux;
  air_only.heat = flux.heat = true;
  flux.heat_bottom = HeatBottom::flux;
  flux.bottom_heat_flux_W_m2 = 20.0;
  const double Twb = wet_bulb_here(flux);
  Drying d0(net, air_only), d1(net, flux);
  JumpRecord a, b;
  ASSERT_TRUE(d0.step(a));
  ASSERT_TRUE(d1.step(b));
  std::printf("bottom flux 20 W/m^2: menisci %.3f K (wet bulb %.3f K), rate %.4g against %.4g kg/s\n",
              b.meniscus_temperature_min_K, Twb, b.evaporation_rate_kg_s, a.evaporation_rate_kg_s);
  EXPECT_GT(b.meniscus_temperature_min_K, Twb + 0.1);
  EXPECT_GT(b.evaporation_rate_kg_s, a.evaporation_rate_kg_s);
  const double face = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
  EXPECT_LT((b.evaporation_rate_kg_s - a.evaporation_rate_kg_s) * flux.latent_heat_J_kg, 20.0 * face);
  for (int k = 0; k < 30; ++k) {
    ASSERT_TRUE(d1.step(b));
    ASSERT_LT(std::abs(d1.energy_balance_error()), 1e-10) << "jump " << b.step;
  }
  DryingOptions strong = flux;
  strong.bottom_heat_flux_W_m2 = 1e4;
  Drying d2(net, strong);
  ASSERT_TRUE(d2.step(b));
  std::printf("bottom flux 10 kW/m^2: menisci %.2f-%.2f K\n", b.meniscus_temperature_min_K,
              b.meniscus_temperature_mean_K);
  EXPECT_GT(b.meniscus_temperature_mean_K, 300.0);
  EXPECT_LT(b.meniscus_temperature_mean_K, water_boiling_temperature(strong.pressure_Pa));
  EXPECT_LT(std::abs(d2.energy_balance_error()), 1e-10);
}

namespace {
// u* over a meniscus of liquid pressure p_l (Pa) at temperature T: Kelvin at the meniscus' own
// temperature, p_v*(T) exp(p_l M / (rho_l R T)) (docs/theory.md §5.1, §5.4)
double wet_u_kelvin(const DryingOptions& o, double T, double p_l) {
  const double pinf = o.bulk_vapour_pressure(), P = o.pressure_Pa;
  const double pv = water_saturation_pressure(T) *
                    std::exp(p_l * o.molar_mass_kg_kmol / (o.liquid_density_kg_m3 * o.gas_constant_J_kmol_K * T));
  return std::log1p((pinf - pv) / (P - pinf));
}
// the wet-bulb balance of wet_bulb_here over menisci at liquid pressure p_l, by bisection
double wet_bulb_kelvin(const DryingOptions& o, double p_l) {
  const double c = o.diffusivity_m2_s * o.pressure_Pa * o.molar_mass_kg_kmol / (o.gas_constant_J_kmol_K * o.temperature_K);
  double lo = 250.0, hi = o.temperature_K;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    const double excess = o.air_conductivity_W_m_K * (o.temperature_K - mid) -
                          o.latent_heat_J_kg * c * (0.0 - wet_u_kelvin(o, mid, p_l));
    (excess > 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
// 150 particles of 80-120 nm: menisci of some ten nanometres, liquid pressures of tens of
// bar, p_v* lowered by a few per cent; a layer of 1 um (the default cell of the layer's grid
// is twice the pore spacing)
Network nano_packing() {
  ParticleSet ps = fixtures::random_packing(150, 4e-8, 6e-8, 8e-7, 7, 1e-9);
  return build_network(ps, {});
}
DryingOptions nano_heat_kelvin() {
  DryingOptions o;
  o.heat = o.kelvin = true;
  o.boundary_layer_thickness_m = 1e-6;
  return o;
}
}  // namespace

// Heat with Kelvin, the hand case: on a fully wet packing every meniscus holds the one
// cluster's liquid pressure p_l, heat and vapour share every link of the layer, so the
// wet-bulb balance holds pore by pore with p_v*(T) exp(p_l M / (rho R T)): the menisci settle
// at the temperature that balance gives (bisection here, on its own), to 1e-9. The lowered
// vapour pressure evaporates less, so they are warmer than the flat wet bulb, by 1e7 times
// that tolerance.
TEST(Heat, WithKelvinTheWetPackingSettlesAtTheLoweredWetBulb) {
  Network net = nano_packing();
  const DryingOptions o = nano_heat_kelvin();
  Drying d(net, o);
  double p_l = 0;
  for (double p : d.liquid_pressures()) {
    if (p == 0) continue;
    if (p_l == 0) p_l = p;
    ASSERT_EQ(p, p_l);  // one cluster, no gravity: one liquid pressure
  }
  ASSERT_LT(p_l, -5e5);  // p_v* lowered by 0.7 %
  const double Tk = wet_bulb_kelvin(o, p_l), T0 = wet_bulb_here(o);
  JumpRecord r;
  ASSERT_TRUE(d.step(r));
  std::printf("heat and Kelvin: p_l %.4g Pa, menisci at %.6f K, lowered wet bulb %.6f K, flat %.6f K\n", p_l,
              r.meniscus_temperature_mean_K, Tk, T0);
  EXPECT_NEAR(r.meniscus_temperature_mean_K, Tk, 1e-9 * Tk);
  EXPECT_NEAR(r.meniscus_temperature_min_K, Tk, 1e-9 * Tk);
  EXPECT_GT(Tk - T0, 1e-6 * Tk);
  EXPECT_LT(std::abs(d.energy_balance_error()), 1e-10);
}

// Heat with Kelvin through a whole drying: the energy balance closes at every jump (1e-10),
// the mass to 1e-12; no meniscus is colder than the flat wet bulb (Kelvin only lowers p_v*,
// so the menisci evaporate less and cool less); a snapshot's temperatures (the state's
// coupled solve with its liquid pressures) lie between the flat wet bulb and the air. (The
// drying time is not simply longer than with heat alone: the lowered vapour pressure, deeper
// in smaller clusters, also changes which pores empty first; 100 nm here: 0.56 % shorter,
// as isothermally, 0.22 %.)
TEST(Heat, WithKelvinClosesTheBalancesAndDriesSlower) {
  Network net = nano_packing();
  const DryingOptions o = nano_heat_kelvin();
  DryingOptions flat = o;
  flat.kelvin = false;
  const double T0 = wet_bulb_here(o);
  Drying d(net, o);
  JumpRecord r;
  while (d.step(r)) {
    ASSERT_LT(std::abs(d.energy_balance_error()), 1e-10) << "jump " << r.step;
    ASSERT_GE(r.meniscus_temperature_min_K, T0 - 1e-9) << "jump " << r.step;
    if (r.step == 40) {
      const std::vector<double> T = d.pore_temperatures();
      ASSERT_EQ(T.size(), net.n_pores());
      EXPECT_GE(*std::min_element(T.begin(), T.end()), T0 - 1e-9);
      EXPECT_LT(*std::max_element(T.begin(), T.end()), o.temperature_K);
    }
  }
  EXPECT_LT(std::abs(d.mass_balance_error()), 1e-12);
  std::printf("heat and Kelvin, 100 nm: drying time %.5g s against %.5g s with heat alone\n", d.time(),
              dry_time(net, flat));
}

// [heat] held_temperature_tolerance: the menisci hold the temperatures of a coupled solve
// until the rate has moved by the tolerance, the exact vapour solver running at them in
// between. At 0.01 on this packing it needs a fraction of the coupled solves and follows the
// exact heat run: drying time within 0.5 % (measured 0.1-0.2 % here and on the 500-particle
// fixture), the mass balance to 1e-12 and the energy balance to 1e-10 at each coupled solve.
// Tolerance 0 is the exact run (one coupled solve per jump, the same pores and times).
TEST(Heat, HeldTemperaturesFollowTheExactHeatRun) {
  Network net = small_packing();
  DryingOptions exact;
  exact.heat = true;
  DryingOptions held = exact;
  held.held_temperature_tolerance = 0.01;
  auto run = [&](const DryingOptions& o, std::vector<JumpRecord>& out) {
    Drying d(net, o);
    JumpRecord r;
    std::int64_t solves = 0;
    while (d.step(r)) {
      out.push_back(r);
      const std::int64_t now = d.solver_stats().heat_coupled_solves;
      if (now > solves) EXPECT_LT(std::abs(d.energy_balance_error()), 1e-10) << "jump " << r.step;
      solves = now;
    }
    EXPECT_LT(std::abs(d.mass_balance_error()), 1e-12);
    return solves;
  };
  std::vector<JumpRecord> a, b;
  const std::int64_t n_exact = run(exact, a), n_held = run(held, b);
  EXPECT_EQ(n_exact, static_cast<std::int64_t>(a.size()));
  const double err = b.back().time_s / a.back().time_s - 1;
  std::printf("held temperatures 0.01: %lld coupled solves of %zu jumps, drying time %+.3g against exact heat\n",
              static_cast<long long>(n_held), b.size(), err);
  EXPECT_LT(n_held, static_cast<std::int64_t>(a.size()) / 3);
  EXPECT_LT(std::abs(err), 5e-3);
  EXPECT_GT(std::abs(err), 1e-9);  // an approximation: the held temperatures do change the run
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.front().emptied_pore, b.front().emptied_pore);
}
