// Drying against exact results (Stefan tube, free water surface) and invariants (mass,
// monotone saturation, exact = reference, determinism), plus config errors.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "poredry/config.hpp"
#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/network.hpp"
#include "poredry/numerics.hpp"
#include "poredry/particles.hpp"
// the vapour solvers are internal to the drying stage: their own test reaches in
#include "testing.hpp"  // the drying's private test switches (coupler/src/drying)
#include "vapour_solver.hpp"
#include "test_util.hpp"

using namespace poredry;

namespace {

std::vector<JumpRecord> dry_all(Drying& d) {
  std::vector<JumpRecord> out;
  JumpRecord r;
  while (d.step(r)) out.push_back(r);
  return out;
}

// the pores' volumes summed as the drying sums its liquid (net.void_volume comes from the
// cells' geometry and differs in the last bits: 1.1e-15 relative on mono500)
double pore_space(const Network& net) {
  NeumaierSum s;
  for (double v : net.pore_volume) s.add(v);
  return s.value();
}

double duration_factor(const DryingOptions& o) {
  const double P = o.pressure_Pa, pv = o.saturation_pressure(), pinf = o.bulk_vapour_pressure();
  return o.stefan ? std::log((P - pinf) / (P - pv)) : (pv - pinf) / P;
}

}  // namespace

class StefanTube : public ::testing::TestWithParam<std::tuple<BoundaryLayerModel, bool>> {};

TEST_P(StefanTube, EmptyingTimeGrowsLinearlyWithDepth) {
  auto [bl, stefan] = GetParam();
  const int n = 30;
  const double V = 2e-12, A = 4e-8, L = 1.5e-4, ds = 5e-5;
  Network net = fixtures::stefan_tube(n, V, A, L, ds);
  DryingOptions o;
  o.boundary_layer = bl;
  o.stefan = stefan;
  o.relative_humidity = 0.3;
  o.boundary_layer_thickness_m = 7e-4;
  o.boundary_layer_cell_size_m = std::sqrt(A);  // one column over the tube: a 1-D problem
  Drying d(net, o);
  auto rec = dry_all(d);
  ASSERT_EQ(rec.size(), static_cast<std::size_t>(n));
  // slope = rho V L R T / (A delta P M ln((P - p_inf)/(P - p*)))
  const double slope = o.liquid_density_kg_m3 * V * L * o.gas_constant_J_kmol_K * o.temperature_K /
                       (A * o.diffusivity_m2_s * o.pressure_Pa * o.molar_mass_kg_kmol * duration_factor(o));
  const double first = slope * (ds + o.boundary_layer_thickness_m) / L;
  double prev = 0, prev_duration = 0;
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(rec[k].emptied_pore, k);  // a receding front
    double duration = rec[k].time_s - prev;
    if (k == 0) EXPECT_NEAR(duration / first, 1.0, 1e-9);
    if (k > 0) EXPECT_NEAR((duration - prev_duration) / slope, 1.0, 1e-9) << "pore " << k;
    prev = rec[k].time_s;
    prev_duration = duration;
  }
  EXPECT_NEAR(d.liquid_mass(), 0.0, 1e-30);
}

INSTANTIATE_TEST_SUITE_P(Models, StefanTube,
                         ::testing::Combine(::testing::Values(BoundaryLayerModel::grid, BoundaryLayerModel::column),
                                            ::testing::Bool()));

// The meniscus in the throat ([vapour] meniscus = "throat"): the front meniscus of the tube
// sits in the throat below the last empty pore, 0.3 L below that pore's centre, and the
// surface pore's at its open face. Pore 0 empties through the layer alone (s_BL), pore k >= 1
// through ds + s_BL + (k - 1) L + 0.3 L.
TEST_P(StefanTube, MeniscusInTheThroat) {
  auto [bl, stefan] = GetParam();
  const int n = 30;
  const double V = 2e-12, A = 4e-8, L = 1.5e-4, ds = 5e-5;
  Network net = fixtures::stefan_tube(n, V, A, L, ds);
  net.throat_centre_to_facet.assign(n - 1, {0.3 * L, 0.7 * L});  // conns[0] is the upper pore
  DryingOptions o;
  o.boundary_layer = bl;
  o.stefan = stefan;
  o.relative_humidity = 0.3;
  o.boundary_layer_thickness_m = 7e-4;
  o.boundary_layer_cell_size_m = std::sqrt(A);
  o.meniscus = MeniscusPosition::throat;
  Drying d(net, o);
  auto rec = dry_all(d);
  ASSERT_EQ(rec.size(), static_cast<std::size_t>(n));
  const double per_length = o.liquid_density_kg_m3 * V * o.gas_constant_J_kmol_K * o.temperature_K /
                            (A * o.diffusivity_m2_s * o.pressure_Pa * o.molar_mass_kg_kmol * duration_factor(o));
  const double s_bl = o.boundary_layer_thickness_m;
  double prev = 0;
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(rec[k].emptied_pore, k);
    const double path = k == 0 ? s_bl : ds + s_bl + (k - 1) * L + 0.3 * L;
    EXPECT_NEAR((rec[k].time_s - prev) / (per_length * path), 1.0, 1e-9) << "pore " << k;
    prev = rec[k].time_s;
  }
  EXPECT_LT(std::abs(d.mass_balance_error()), 1e-13);
}

TEST(Drying, FreeSurfaceRateIsReachedForThickBoundaryLayers) {
  // Fully wet surface: E = E0 s_BL / (s_BL + d), d ~ the depth of the surface pores' centres
  // (a quarter diameter in a dense packing): within 3 % from 20 diameters on.
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/mono500.dump");
  Network net = build_network(ps, {});
  const double diameter = 2 * ps.radius[0];
  double prev_ratio = 0;
  for (double k : {2.0, 5.0, 10.0, 20.0, 50.0}) {
    DryingOptions o;
    o.boundary_layer_thickness_m = k * diameter;
    Drying d(net, o);
    JumpRecord r;
    ASSERT_TRUE(d.step(r));
    double ratio = r.evaporation_rate_kg_s / d.free_surface_rate();
    std::printf("  s_BL = %4.0f diameters: E/E0 = %.5f\n", k, ratio);
    EXPECT_GT(ratio, prev_ratio);  // approaches 1 from below
    EXPECT_LT(ratio, 1.0);
    if (k >= 20) EXPECT_NEAR(ratio, 1.0, 0.03);
    prev_ratio = ratio;
  }
}

TEST(Drying, WetRateIsGridIndependent) {
  // The default lateral spacing (twice the mean pore distance, about one mean diameter here)
  // against grids refined 2x and 4x: the fully wet rate converges (each refinement moves it
  // less); the default is within 1 % of the 4x refined grid (measured 0.12 %).
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  const double h = default_cell_size_m(net);
  double rate[3];
  int i = 0;
  for (double cell : {0.0, h / 2, h / 4}) {
    DryingOptions o;
    o.boundary_layer_cell_size_m = cell;
    Drying d(net, o);
    JumpRecord r;
    ASSERT_TRUE(d.step(r));
    rate[i++] = r.evaporation_rate_kg_s;
  }
  EXPECT_LT(std::abs(rate[1] - rate[2]), std::abs(rate[0] - rate[2]));
  EXPECT_NEAR(rate[0] / rate[2], 1.0, 0.01);
}

// LIGGGHTS packings of 500 particles (poredry pack --particles 500 --seed 1)
class MassBalance : public ::testing::TestWithParam<std::string> {};

TEST_P(MassBalance, LiquidPlusEvaporatedIsConserved) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/" + GetParam());
  Network net = build_network(ps, {});
  Drying d(net, {});
  const double m0 = d.initial_liquid_mass();
  double integral = 0, prev_t = 0, prev_s = 1.0;
  JumpRecord r;
  while (d.step(r)) {
    integral += r.evaporation_rate_kg_s * (r.time_s - prev_t);
    prev_t = r.time_s;
    ASSERT_LE(r.saturation, prev_s);  // saturation never rises
    prev_s = r.saturation;
    // the running total behind the saturation is the pores' own sum: both compensated, they
    // agree to the last bit or two (1.1e-16 measured; a plain running sum drifts with the
    // number of drains, 1.4e-9 after 546,628 jumps at 100,000 particles)
    ASSERT_NEAR(r.saturation, d.liquid_mass() / d.options().liquid_density_kg_m3 / pore_space(net), 1e-15)
        << "jump " << r.step;
  }
  // pores closed in by overlapping particles (all throats of zero area) never see gas
  std::int64_t enclosed = 0;
  for (double v : d.liquid_volume()) enclosed += v > 0;
  if (enclosed) EXPECT_NE(d.stop_reason().find("none evaporating"), std::string::npos);
  EXPECT_LT(d.liquid_mass() / m0, 1e-3);
  EXPECT_NEAR((m0 - d.liquid_mass() - integral) / m0, 0.0, 1e-12);
  EXPECT_NEAR((m0 - d.liquid_mass() - d.evaporated_mass()) / m0, 0.0, 1e-12);
}

INSTANTIATE_TEST_SUITE_P(MonoAndPoly, MassBalance, ::testing::Values("mono500.dump", "poly500.dump"));

TEST(Drying, ExactEqualsReference) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions exact, reference;
  reference.mode = SolverMode::reference;
  Drying a(net, exact), b(net, reference);
  auto ra = dry_all(a), rb = dry_all(b);
  ASSERT_EQ(ra.size(), rb.size());
  for (std::size_t k = 0; k < ra.size(); ++k) {
    ASSERT_EQ(ra[k].emptied_pore, rb[k].emptied_pore) << "jump " << k;
    ASSERT_NEAR(ra[k].time_s / rb[k].time_s, 1.0, 1e-9) << "jump " << k;
  }
}

TEST(Drying, ThresholdTiesBreakOnTheLowerPoreIndex) {
  // docs/theory.md §4.1: two wet pores of one cluster with equal thresholds to the gas, the same
  // in every respect but their index: the lower index drains first. Pore 0 at the top; pores
  // 1 and 2 below it, linked to it and to each other by equal throats.
  Network net = fixtures::stefan_tube(2, 1e-12, 1e-8, 1e-4, 3e-5);
  net.pore_volume.push_back(net.pore_volume[1]);
  net.pore_centre.push_back(net.pore_centre[1]);
  net.pore_spheres.push_back({-1, -1, -1, -1});
  net.pore_surface.push_back(false);
  net.pore_surface_area.push_back(0.0);
  net.pore_surface_distance.push_back(0.0);
  net.pore_surface_entry_pressure.push_back(std::numeric_limits<double>::infinity());
  for (std::array<std::int64_t, 2> c : {std::array<std::int64_t, 2>{0, 2}, std::array<std::int64_t, 2>{1, 2}}) {
    net.throat_conns.push_back(c);
    net.throat_area.push_back(net.throat_area[0]);
    net.throat_radius.push_back(net.throat_radius[0]);
    net.throat_length.push_back(net.throat_length[0]);
    net.throat_entry_pressure.push_back(net.throat_entry_pressure[0]);
  }
  net.void_volume += net.pore_volume[2];
  Drying d(net, {});
  auto rec = dry_all(d);
  ASSERT_EQ(rec.size(), 3u);
  EXPECT_EQ(rec[0].emptied_pore, 0);
  EXPECT_EQ(rec[1].emptied_pore, 1);  // the tie: pore 2 has the same threshold, volume and rate
  EXPECT_EQ(rec[2].emptied_pore, 2);
}

TEST(Drying, LatticeTiesAreDeterministic) {
  // FCC: every throat has the same entry pressure; ties break on the pore index. The first
  // jumps are frozen: a change of the tie rule (or of how the lattice's pores are numbered)
  // changes them from the first jump on.
  auto ps = fixtures::fcc_block(2, 1e-4);
  Network net = build_network(ps, {});
  Drying a(net, {}), b(net, {});
  auto ra = dry_all(a), rb = dry_all(b);
  ASSERT_EQ(ra.size(), rb.size());
  for (std::size_t k = 0; k < ra.size(); ++k) ASSERT_EQ(ra[k].emptied_pore, rb[k].emptied_pore);
  EXPECT_EQ(a.liquid_mass(), 0.0);
  const std::vector<std::int64_t> frozen = {104, 245, 37, 128, 129, 131, 204, 215, 216, 231, 233, 243, 266, 273, 275,
                                             210, 195, 130, 285, 202, 23,  127, 92,  12,  229, 26,  290, 232, 8,   87};
  std::vector<std::int64_t> first;
  for (std::size_t k = 0; k < frozen.size() && k < ra.size(); ++k) first.push_back(ra[k].emptied_pore);
  EXPECT_EQ(first, frozen) << ::testing::PrintToString(first);
}

TEST(Drying, ExtremesStayFiniteAndConserveMass) {
  auto ps = fixtures::random_packing(150, 1e-4, 3e-4, 2e-3, 12, 0.0);
  Network net = build_network(ps, {});
  for (auto [T, rh] : {std::pair{353.15, 0.0}, std::pair{293.15, 0.99}}) {
    DryingOptions o;
    o.temperature_K = T;
    o.relative_humidity = rh;
    Drying d(net, o);
    auto rec = dry_all(d);
    ASSERT_FALSE(rec.empty());
    for (const auto& r : rec) ASSERT_TRUE(std::isfinite(r.time_s) && r.evaporation_rate_kg_s > 0);
    EXPECT_NEAR((d.initial_liquid_mass() - d.liquid_mass() - d.evaporated_mass()) / d.initial_liquid_mass(), 0.0, 1e-12);
  }
}

TEST(Drying, OnePoreAndAClusterWithoutGasAccess) {
  Network one = fixtures::stefan_tube(1, 1e-12, 1e-8, 1e-4, 3e-5);
  Drying d(one, {});
  auto rec = dry_all(d);
  ASSERT_EQ(rec.size(), 1u);
  EXPECT_EQ(d.stop_reason(), "dry: every pore is empty");
  // cut the chain: pores below a closed throat never see gas
  Network cut = fixtures::stefan_tube(5, 1e-12, 1e-8, 1e-4, 3e-5);
  cut.throat_entry_pressure[2] = std::numeric_limits<double>::infinity();
  cut.throat_area[2] = 0.0;
  Drying e(cut, {});
  rec = dry_all(e);
  EXPECT_EQ(rec.size(), 3u);
  EXPECT_NE(e.stop_reason().find("1 liquid cluster(s) left, none evaporating"), std::string::npos) << e.stop_reason();
  EXPECT_NEAR(e.liquid_mass(), 2 * 1e-12 * 998.2, 1e-24);
}

namespace {
void expect_config_error(const std::string& toml, const std::string& fragment) {
  try {
    parse_config(toml, "cfg.toml");
    FAIL() << "no error for:\n" << toml;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Config, DefaultsParseAndBadValuesAreRefused) {
  RunConfig c = parse_config(default_config_toml(), "defaults");
  EXPECT_EQ(c.drying.pressure_Pa, 101325.0);
  EXPECT_NEAR(c.drying.saturation_pressure(), 2338.8, 1.0);  // docs/theory.md: older tables' 2338.8 Pa at 20 C
  expect_config_error("[environment]\ntemperature_K = 380.0\n", "temperature_K = 380: water boils at 373.");
  expect_config_error("[liquid]\nvapour_pressure_Pa = 2e5\n", "vapour_pressure_Pa = 200000 is not below");
  expect_config_error("[environment]\nrelative_humidity = 1.2\n", "relative_humidity = 1.2: must be in [0, 1)");
  expect_config_error("[environment]\nrelative_humidity = -0.1\n", "relative_humidity = -0.1");
  expect_config_error("[boundary_layer]\nthickness_m = 0.0\n", "[boundary_layer] thickness_m = 0: must be a positive");
  expect_config_error("[vapour]\ndiffusivity_m2_s = -1.0\n", "[vapour] diffusivity_m2_s = -1: must be a positive");
  expect_config_error("[environment]\ntemperatur_K = 300.0\n", "cfg.toml:2: [environment] temperatur_K: unknown key (did you mean 'temperature_K'?)");
  expect_config_error("[enviroment]\n", "unknown table [enviroment] (did you mean 'environment'?)");
  expect_config_error("[solver]\njumps_per_solve = 5\n", "needs mode = \"batched\"");
  expect_config_error("[solver]\nfull_solver = \"amg\"\n", "full_solver = \"amg\" is for the approximate modes");
  expect_config_error("[solver]\nheld_flux_tolerance = 1.5\n", "[solver] held_flux_tolerance = 1.5: must be in [0, 1]");
  expect_config_error("[solver]\nmode = \"compensated\"\nfull_solver = \"amg\"\namg_flux_tolerance = 0.7\n",
                      "[solver] amg_flux_tolerance = 0.7: must be in [0, 0.5]");
  expect_config_error("[solver]\namg_flux_tolerance = -0.1\n", "[solver] amg_flux_tolerance = -0.1: must be in [0, 0.5]");
  expect_config_error("[solver]\nmode = \"compensate\"\n", "\"local\" or \"compensated\"");
  expect_config_error("[boundary_layer]\nmodel = \"grdi\"\n", "use \"grid\" or \"column\"");
}

TEST(Drying, BatchedSolvesApproximateTheExactRun) {
  // Reusing the vapour field for K jumps is an approximation: the run still conserves mass
  // to round-off and ends dry; its total drying time stays close to the exact one and the
  // error grows with K (measured: +0.55 % at K = 2, +4.4 % at K = 10; bounds twice that).
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  Drying exact(net, {});
  auto re = dry_all(exact);
  const std::map<int, double> bound = {{2, 0.011}, {10, 0.088}};
  for (int k : {2, 10}) {
    DryingOptions o;
    o.mode = SolverMode::batched;
    o.jumps_per_solve = k;
    Drying b(net, o);
    auto rb = dry_all(b);
    double err = b.time() / exact.time() - 1.0;
    std::printf("  jumps_per_solve = %d: total drying time %+.3f %% vs exact\n", k, 100 * err);
    EXPECT_NEAR((b.initial_liquid_mass() - b.liquid_mass() - b.evaporated_mass()) / b.initial_liquid_mass(), 0.0, 1e-12);
    EXPECT_NEAR(b.liquid_mass(), exact.liquid_mass(), 1e-20);
    EXPECT_LT(std::abs(err), bound.at(k));
    EXPECT_GT(std::abs(err), 0.0);  // it is an approximation: not the exact sequence
  }
}

// the approximate modes that carry their rates: local, local with 1 hop and a full solve
// every 50 jumps, batched 10, compensated
std::vector<DryingOptions> carried_rate_modes() {
  std::vector<DryingOptions> cases(4);
  cases[3].mode = SolverMode::compensated;
  cases[0].mode = SolverMode::local;
  cases[1].mode = SolverMode::local;
  cases[1].full_solve_every = 50;
  cases[1].local_hops = 1;
  cases[2].mode = SolverMode::batched;
  cases[2].jumps_per_solve = 10;
  return cases;
}

TEST(Drying, CarriedRatesEqualRatesSummedAfresh) {
  // local and batched carry the cluster rates between full solves and sum again only the
  // pores a jump touched (re-solved neighbours, new gas links, new menisci, split clusters).
  // Summed afresh at every jump instead, the rates differ by round-off alone, so the runs
  // must empty the same pores at the same times: 1e-12 is ~1e4 round-offs of a rate, and a
  // flux missed or counted twice moves a time by far more (a pore's share of a rate).
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  std::vector<DryingOptions> cases = carried_rate_modes();
  cases.resize(6);
  cases[4].mode = SolverMode::local;
  cases[4].meniscus = MeniscusPosition::throat;
  cases[5].mode = SolverMode::local;
  cases[5].viscosity = true;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    SCOPED_TRACE(k);
    Drying a(net, cases[k]);
    std::unique_ptr<Drying> fresh;
    {
      drying::testing::ScopedSwitches sums_afresh({.incremental_rates = false});
      fresh = std::make_unique<Drying>(net, cases[k]);
    }
    Drying& b = *fresh;
    auto ra = dry_all(a), rb = dry_all(b);
    ASSERT_EQ(ra.size(), rb.size());
    for (std::size_t j = 0; j < ra.size(); ++j) {
      ASSERT_EQ(ra[j].emptied_pore, rb[j].emptied_pore) << "jump " << j;
      ASSERT_NEAR(ra[j].time_s / rb[j].time_s, 1.0, 1e-12) << "jump " << j;
      ASSERT_NEAR(ra[j].evaporation_rate_kg_s / rb[j].evaporation_rate_kg_s, 1.0, 1e-12) << "jump " << j;
    }
    EXPECT_EQ(a.stop_reason(), b.stop_reason());
    EXPECT_LT(std::abs(a.mass_balance_error()), 1e-12);
  }
}

TEST(Drying, LazyDrainsEqualDrainsAtEveryJump) {
  // Lazy draining keeps each cluster's emptying time in a heap and writes a drain into its
  // pore only when it ends; the eager pass drains every cluster at every jump.
  // The same drying to round-off: the same pores at the same times (1e-12, as above), the
  // same rates and cluster counts, and at every jump the saturation is the pores' own sum
  // with the drains so far taken out (1e-15: a few round-offs of a saturation of order 1). The
  // pores' liquid agrees to 1e-10 of their volume: the eager pass takes a drain out in as
  // many rounded pieces as it lasts jumps, the lazy one at once (measured: 2.1e-12 at most).
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  const std::vector<DryingOptions> cases = carried_rate_modes();
  for (std::size_t k = 0; k < cases.size(); ++k) {
    SCOPED_TRACE(k);
    Drying a(net, cases[k]), unread(net, cases[k]);
    std::unique_ptr<Drying> eager;
    {
      drying::testing::ScopedSwitches every_jump({.lazy_draining = false});
      eager = std::make_unique<Drying>(net, cases[k]);
    }
    Drying& b = *eager;
    const double rho = cases[k].liquid_density_kg_m3;
    JumpRecord ra, rb, ru;
    std::int64_t jumps = 0;
    double worst = 0;  // the liquid's largest difference, relative to its pore's volume
    while (a.step(ra)) {
      ASSERT_TRUE(b.step(rb)) << "jump " << jumps;
      ASSERT_EQ(ra.emptied_pore, rb.emptied_pore) << "jump " << jumps;
      ASSERT_EQ(ra.n_emptied, rb.n_emptied) << "jump " << jumps;
      ASSERT_NEAR(ra.time_s / rb.time_s, 1.0, 1e-12) << "jump " << jumps;
      ASSERT_NEAR(ra.evaporation_rate_kg_s / rb.evaporation_rate_kg_s, 1.0, 1e-12) << "jump " << jumps;
      ASSERT_EQ(ra.n_clusters, rb.n_clusters) << "jump " << jumps;
      // a run whose liquid is never read dries to the bit as this one
      ASSERT_TRUE(unread.step(ru));
      ASSERT_EQ(ra.time_s, ru.time_s) << "jump " << jumps;
      ASSERT_EQ(ra.saturation, ru.saturation) << "jump " << jumps;
      if (jumps % 7 == 0) {  // the liquid as read: the drains so far taken out of a copy
        std::set<std::int64_t> labels;
        for (std::int64_t l : a.cluster_labels())
          if (l >= 0) labels.insert(l);
        ASSERT_EQ(ra.n_clusters, static_cast<std::int64_t>(labels.size())) << "jump " << jumps;
        ASSERT_NEAR(ra.saturation, a.liquid_mass() / rho / pore_space(net), 1e-15) << "jump " << jumps;
        for (std::size_t p = 0; p < net.pore_volume.size(); ++p)
          worst = std::max(worst, std::abs(a.liquid_volume()[p] - b.liquid_volume()[p]) / net.pore_volume[p]);
      }
      ++jumps;
    }
    EXPECT_FALSE(b.step(rb));
    EXPECT_EQ(a.stop_reason(), b.stop_reason());
    EXPECT_GT(jumps, 1000);
    EXPECT_LT(worst, 1e-10);
    std::printf("lazy draining, case %zu: liquid differs by %.2g of a pore's volume at most\n", k, worst);
    EXPECT_LT(std::abs(a.mass_balance_error()), 1e-12);
  }
}

TEST(Drying, LookaheadDriesAsWithout) {
  // exact mode's lookahead takes the fields of forecast jumps from one block solve: the same
  // drying to round-off (pores, times and rates to 1e-12, as the carried rates above), with
  // most jumps answered from a block (1,000 particles, measured: 85 % at lookahead 7)
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions gravity;
  gravity.gravity = true;
  for (const DryingOptions& base : {DryingOptions{}, gravity})
    for (int count : {3, 7, 15}) {
      SCOPED_TRACE(testing::Message() << (base.gravity ? "gravity" : "paper") << ", lookahead " << count);
      DryingOptions with = base, without = base;
      with.lookahead = count;
      without.lookahead = 0;
      Drying a(net, with), b(net, without);
      JumpRecord ra, rb;
      std::int64_t jumps = 0;
      while (a.step(ra)) {
        ASSERT_TRUE(b.step(rb)) << "jump " << jumps;
        ASSERT_EQ(ra.emptied_pore, rb.emptied_pore) << "jump " << jumps;
        ASSERT_NEAR(ra.time_s / rb.time_s, 1.0, 1e-12) << "jump " << jumps;
        ASSERT_NEAR(ra.evaporation_rate_kg_s / rb.evaporation_rate_kg_s, 1.0, 1e-12) << "jump " << jumps;
        ASSERT_EQ(ra.n_clusters, rb.n_clusters) << "jump " << jumps;
        ++jumps;
      }
      EXPECT_FALSE(b.step(rb));
      EXPECT_GT(jumps, 1000);
      const SolverStats sa = a.solver_stats();
      EXPECT_EQ(b.solver_stats().lookahead_hits, 0);
      std::printf("lookahead %d%s: %lld jumps, %lld blocks, %lld from a block\n", count, base.gravity ? ", gravity" : "",
                  static_cast<long long>(jumps), static_cast<long long>(sa.lookahead_blocks),
                  static_cast<long long>(sa.lookahead_hits));
      EXPECT_GT(sa.lookahead_hits, jumps / 2);
      EXPECT_LT(std::abs(a.mass_balance_error()), 1e-12);
    }
  // Kelvin changes the wet values at every solve: no lookahead
  DryingOptions kelvin;
  kelvin.kelvin = true;
  Drying k(net, kelvin);
  JumpRecord rk;
  for (int j = 0; j < 50 && k.step(rk); ++j) {
  }
  EXPECT_EQ(k.solver_stats().lookahead_hits + k.solver_stats().lookahead_blocks, 0);
}

// an approximate mode with its knobs at the exact end: the exact run's pores, at its times
// and rates (1e-9: the solves' round-off over a few thousand jumps)
void expect_exact_drying(const Network& net, const DryingOptions& o, const std::vector<JumpRecord>& exact) {
  Drying a(net, o);
  auto ra = dry_all(a);
  ASSERT_EQ(ra.size(), exact.size());
  for (std::size_t k = 0; k < exact.size(); ++k) {
    ASSERT_EQ(ra[k].emptied_pore, exact[k].emptied_pore) << "jump " << k;
    ASSERT_NEAR(ra[k].time_s / exact[k].time_s, 1.0, 1e-9) << "jump " << k;
    ASSERT_NEAR(ra[k].evaporation_rate_kg_s / exact[k].evaporation_rate_kg_s, 1.0, 1e-9) << "jump " << k;
  }
}

TEST(Drying, LocalSolvesApproximateTheExactRun) {
  // mode = "local": a full solve every jump is the reference itself; fewer full solves
  // hold the field beyond local_hops, and a larger neighbourhood must be closer to exact
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  Drying exact(net, {});
  auto re = dry_all(exact);
  DryingOptions every;
  every.mode = SolverMode::local;
  every.full_solve_every = 1;
  expect_exact_drying(net, every, re);
  double err[2];
  int i = 0;
  for (int hops : {1, 8}) {
    DryingOptions o;
    o.mode = SolverMode::local;
    o.local_hops = hops;
    o.full_solve_every = 50;
    Drying d(net, o);
    dry_all(d);
    err[i++] = std::abs(d.time() / exact.time() - 1);
    EXPECT_NEAR((d.initial_liquid_mass() - d.liquid_mass() - d.evaporated_mass()) / d.initial_liquid_mass(), 0.0, 1e-12);
    EXPECT_EQ(d.stop_reason(), exact.stop_reason());
  }
  std::printf("local mode, full solve every 50 jumps: drying-time error %.3g (1 hop), %.3g (8 hops)\n", err[0], err[1]);
  // measured 0.152 (1 hop) and 0.041 (8 hops): bounds twice that
  EXPECT_LT(err[1], err[0]);
  EXPECT_LT(err[0], 0.30);
  EXPECT_LT(err[1], 0.082);
}

TEST(Drying, CompensatedSolvesApproximateTheExactRun) {
  // mode = "compensated": held_flux_tolerance 0 solves the whole field after every jump
  // whose local re-solve held any flux, which is the exact drying; above 0 the run conserves
  // mass, its recorded rates integrate to the evaporated mass over the compensated clock,
  // and it beats the local mode at no fewer full solves
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  Drying exact(net, {});
  auto re = dry_all(exact);
  DryingOptions limit;
  limit.mode = SolverMode::compensated;
  limit.held_flux_tolerance = 0;
  expect_exact_drying(net, limit, re);
  for (double tol : {0.1, 0.3}) {
    SCOPED_TRACE(tol);
    DryingOptions o;
    o.mode = SolverMode::compensated;
    o.held_flux_tolerance = tol;
    Drying d(net, o);
    auto rd = dry_all(d);
    const double err = std::abs(d.time() / exact.time() - 1);
    const std::int64_t solves = d.solver_stats().solves;
    EXPECT_NEAR(d.mass_balance_error(), 0.0, 1e-12);
    EXPECT_EQ(d.stop_reason(), exact.stop_reason());
    EXPECT_NEAR(d.liquid_mass(), exact.liquid_mass(), 1e-20);
    // each jump's recorded rate over its step of drying time is what it took out: the clock
    // and the rate carry the same factor (1e-9: the partial drains of ~2,700 jumps)
    NeumaierSum out;
    double t = 0, s = 1;
    for (const JumpRecord& r : rd) {
      out.add(r.evaporation_rate_kg_s * (r.time_s - t));
      EXPECT_LE(r.saturation, s);
      t = r.time_s, s = r.saturation;
    }
    EXPECT_NEAR(out.value() / d.evaporated_mass(), 1.0, 1e-9);
    // a local mode with at least as many full solves, at a fixed cadence and uncompensated
    DryingOptions l;
    l.mode = SolverMode::local;
    l.full_solve_every = static_cast<int>(static_cast<std::int64_t>(rd.size()) / solves);
    Drying ld(net, l);
    dry_all(ld);
    const double err_local = std::abs(ld.time() / exact.time() - 1);
    std::printf("compensated, held_flux_tolerance %.1f: %lld full solves, drying-time error %.3g; local every %d "
                "jumps (%lld full solves): %.3g\n",
                tol, static_cast<long long>(solves), err, l.full_solve_every,
                static_cast<long long>(ld.solver_stats().solves), err_local);
    EXPECT_GE(ld.solver_stats().solves, solves);
    EXPECT_LT(err, err_local);
    // measured 0.0048 (102 full solves) and 0.012 (48), against 0.052 and 0.10 for the local
    // mode: bounds about twice
    EXPECT_LT(err, tol < 0.2 ? 0.01 : 0.025);
    EXPECT_GT(err, 0.0);  // an approximation: not the exact times
  }
}

namespace {
// poly500 dried in each mode with full solves (at its default knobs, batched every 10
// jumps), once with the factor's full solves and once with amg's at amg_flux_tolerance
struct FactorAndAmg {
  SolverMode mode;
  std::vector<JumpRecord> factor, amg;
  std::string factor_stop, amg_stop;
  double amg_mass_balance;
  std::int64_t factor_solves, amg_solves;
};
std::vector<FactorAndAmg> factor_and_amg(double flux_tolerance) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  std::vector<FactorAndAmg> runs;
  for (SolverMode mode : {SolverMode::compensated, SolverMode::local, SolverMode::batched}) {
    DryingOptions o;
    o.mode = mode;
    if (mode == SolverMode::batched) o.jumps_per_solve = 10;
    Drying factor(net, o);
    o.full_solver = FullSolver::amg;
    o.amg_flux_tolerance = flux_tolerance;
    Drying amg(net, o);
    auto rf = dry_all(factor), ra = dry_all(amg);
    runs.push_back({mode, rf, ra, factor.stop_reason(), amg.stop_reason(), amg.mass_balance_error(),
                    factor.solver_stats().solves, amg.solver_stats().solves});
  }
  return runs;
}
}  // namespace

TEST(Drying, AmgFullSolvesDryAsTheFactor) {
  // full_solver = "amg" with amg_flux_tolerance 0: conjugate gradients to 1e-6 of the drive
  // instead of the row-add factor. The approximate modes then empty the same pores at the
  // same times but for the solves' residual (measured: 1.1e-4 at most, local mode; bounded at
  // 2e-4, a hundredth of these modes' own error: local's drying time is 2 % off on poly2000,
  // docs/tradeoffs.md), but for pores whose emptying times tie to that
  // residual: batched, two pores 2,207 jumps in empty in the other order (the rows in the
  // solver's nested-dissection order; in the network's order none did). At most two such
  // swaps (four jumps) are allowed.
  for (const FactorAndAmg& run : factor_and_amg(0.0)) {
    SCOPED_TRACE(to_string(run.mode));
    const auto &rf = run.factor, &ra = run.amg;
    ASSERT_EQ(ra.size(), rf.size());
    double worst = 0;
    std::size_t other = 0;
    for (std::size_t k = 0; k < rf.size(); ++k) {
      other += ra[k].emptied_pore != rf[k].emptied_pore;
      worst = std::max(worst, std::abs(ra[k].time_s / rf[k].time_s - 1));
    }
    std::printf("%s with amg full solves: times within %.2g of the factor's, %zu of %zu jumps empty another pore, "
                "%lld solves\n",
                to_string(run.mode), worst, other, rf.size(), static_cast<long long>(run.amg_solves));
    EXPECT_LT(worst, 2e-4);
    EXPECT_LE(other, 4u);
    EXPECT_EQ(run.amg_solves, run.factor_solves);
    EXPECT_EQ(run.amg_stop, run.factor_stop);
    EXPECT_LT(std::abs(run.amg_mass_balance), 1e-12);
  }
}

// amg_flux_tolerance (0.1 by default) stops the conjugate gradients once the flux imbalance
// they leave is a tenth of what the local re-solves held: the drying may then empty other
// pores at some jumps, but its clock stays that of the factor's full solves within a small
// part of the modes' own error (measured on poly500: the drying time within 1.8e-4 and the
// clock at every tenth of the liquid within 6.2e-4, batched; 6.5e-4 and 8.2e-4 with the rows
// in the network's order; compensated misses exact by 4.7e-3), and every invariant holds.
TEST(Drying, AmgFluxToleranceKeepsTheFactorsClock) {
  const double flux_tolerance = DryingOptions{}.amg_flux_tolerance;
  ASSERT_EQ(flux_tolerance, 0.1);
  for (const FactorAndAmg& run : factor_and_amg(flux_tolerance)) {
    SCOPED_TRACE(to_string(run.mode));
    const auto &rf = run.factor, &ra = run.amg;
    EXPECT_EQ(run.amg_stop, run.factor_stop);
    EXPECT_LT(std::abs(run.amg_mass_balance), 1e-12);
    for (std::size_t k = 1; k < ra.size(); ++k) ASSERT_LE(ra[k].saturation, ra[k - 1].saturation) << "jump " << k;
    // the time at which each tenth of the liquid is gone
    auto time_at = [](const std::vector<JumpRecord>& r, double s) {
      for (const JumpRecord& j : r)
        if (j.saturation <= s) return j.time_s;
      return r.back().time_s;
    };
    double worst = 0;
    for (double s = 0.9; s > 0.05; s -= 0.1) worst = std::max(worst, std::abs(time_at(ra, s) / time_at(rf, s) - 1));
    const double total = std::abs(ra.back().time_s / rf.back().time_s - 1);
    std::printf("%s, amg_flux_tolerance 0.1: drying time within %.2g of the factor's, clock within %.2g, %zu/%zu jumps\n",
                to_string(run.mode), total, worst, ra.size(), rf.size());
    EXPECT_LT(total, 1e-3);
    EXPECT_LT(worst, 2e-3);
  }
}

namespace {
std::vector<JumpRecord> dry_with(const Network& net, DryingOptions o) {
  Drying d(net, o);
  auto rec = dry_all(d);
  EXPECT_EQ(d.stop_reason(), "dry: every pore is empty");
  EXPECT_LT(std::abs(d.mass_balance_error()), 1e-12);
  return rec;
}
void expect_same_run(const std::vector<JumpRecord>& a, const std::vector<JumpRecord>& b, double time_tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].emptied_pore, b[k].emptied_pore) << "jump " << k;
    ASSERT_NEAR(a[k].time_s, b[k].time_s, time_tol * b[k].time_s) << "jump " << k;
  }
}
}  // namespace

// The throat meniscus changes a gas pore's links as its neighbours empty (a downdate of the
// factor before each row-add): the exact mode must still equal the reference, which
// assembles and factorises every state afresh (1e-9: measured about 1e-12), over the first
// 600 jumps (a quarter of the drying; the reference's refactorisations make the whole run
// take 35 s).
TEST(Meniscus, ThroatExactEqualsReference) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/mono500.dump");
  Network net = build_network(ps, {});
  ASSERT_EQ(net.throat_centre_to_facet.size(), net.n_throats());
  for (std::size_t t = 0; t < net.n_throats(); ++t) {  // the split is the facet's, within [0.05, 0.95] L
    const auto& d = net.throat_centre_to_facet[t];
    EXPECT_NEAR(d[0] + d[1], net.throat_length[t], 1e-12 * net.throat_length[t]);
    EXPECT_GE(d[0], 0.05 * net.throat_length[t] * (1 - 1e-12));
    EXPECT_GE(d[1], 0.05 * net.throat_length[t] * (1 - 1e-12));
  }
  for (auto bl : {BoundaryLayerModel::grid, BoundaryLayerModel::column}) {
    DryingOptions o;
    o.meniscus = MeniscusPosition::throat;
    o.boundary_layer = bl;
    auto first_jumps = [&](const DryingOptions& opt) {
      Drying d(net, opt);
      std::vector<JumpRecord> out;
      JumpRecord r;
      while (out.size() < 600 && d.step(r)) out.push_back(r);
      return out;
    };
    auto exact = first_jumps(o);
    o.mode = SolverMode::reference;
    expect_same_run(exact, first_jumps(o), 1e-9);
  }
}

// With every gas-side length the full one and the surface pores at the top face, the throat
// meniscus is the pore-centre one: the same run (times to round-off of A / L * L / L).
TEST(Meniscus, FullLengthsAreThePoreCentreRun) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/mono500.dump");
  Network net = build_network(ps, {});
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    net.throat_centre_to_facet[t] = {net.throat_length[t], net.throat_length[t]};
  for (auto& d : net.pore_surface_distance) d = 0.0;
  for (auto bl : {BoundaryLayerModel::grid, BoundaryLayerModel::column}) {
    DryingOptions o;
    o.boundary_layer = bl;
    auto centre = dry_with(net, o);
    o.meniscus = MeniscusPosition::throat;
    expect_same_run(dry_with(net, o), centre, 1e-12);
  }
}

// Shorter links to the menisci: every pore evaporates faster, so the drying is shorter; and a
// network without the facet split is refused, naming what is missing.
TEST(Meniscus, ThroatDriesFasterAndNeedsTheFacetSplit) {
  ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  Network net = build_network(ps, {});
  DryingOptions o;
  const double centre = dry_with(net, o).back().time_s;
  o.meniscus = MeniscusPosition::throat;
  const double throat = dry_with(net, o).back().time_s;
  std::printf("drying time: meniscus at the pore centre %.6g s, in the throat %.6g s (%.3f)\n", centre, throat,
              throat / centre);
  EXPECT_LT(throat, centre);
  EXPECT_GT(throat, 0.5 * centre);
  net.throat_centre_to_facet.clear();
  try {
    Drying d(net, o);
    FAIL() << "no error without throat.centre_to_facet";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("throat.centre_to_facet"), std::string::npos) << e.what();
  }
}

// The exact solver's update path (a solve after row-adds is x += A^-1 r from the changed
// rows alone, a full solve every 64) and its multithreaded backward solve, against a fresh
// factorisation of every state: a 10x10x10 lattice with random conductances, its top layer
// open to the air, nodes turning to gas in random order one to five at a time between
// solves (the batched and local modes call it that way), with the meniscus at the pore
// centre and in the throat.
namespace {
drying::VapourGraph random_lattice(int m, bool throat, std::mt19937& rng) {
  std::uniform_real_distribution<double> g(0.2, 5.0);
  drying::VapourGraph gr;
  gr.n = static_cast<std::int64_t>(m) * m * m;
  auto id = [m](int i, int j, int k) { return (static_cast<std::int64_t>(k) * m + j) * m + i; };
  std::vector<std::vector<std::pair<std::int64_t, double>>> links(gr.n);
  for (int k = 0; k < m; ++k)
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < m; ++i) {
        const std::int64_t a = id(i, j, k);
        if (i + 1 < m) links[a].push_back({id(i + 1, j, k), g(rng)});
        if (j + 1 < m) links[a].push_back({id(i, j + 1, k), g(rng)});
        if (k + 1 < m) links[a].push_back({id(i, j, k + 1), g(rng)});
      }
  std::vector<std::vector<std::pair<std::int64_t, double>>> sym(gr.n);
  for (std::int64_t a = 0; a < gr.n; ++a)
    for (auto [b, v] : links[a]) sym[a].push_back({b, v}), sym[b].push_back({a, v});
  gr.start.push_back(0);
  for (std::int64_t a = 0; a < gr.n; ++a) {
    for (auto [b, v] : sym[a]) gr.adj.push_back(b), gr.g.push_back(v);
    gr.start.push_back(static_cast<std::int64_t>(gr.adj.size()));
    gr.bulk.push_back(a >= id(0, 0, m - 1) ? g(rng) : 0.0);
  }
  if (throat) {  // a link to a meniscus is shorter: larger, and not symmetric
    for (double v : gr.g) gr.g_gas_wet.push_back(v * 1.7), gr.g_wet_gas.push_back(v * 1.3);
    for (double v : gr.bulk) gr.bulk_wet.push_back(v * 1.5);
  }
  return gr;
}
}  // namespace

// The amg solver's stopping rule on a 10x10x10 lattice with random conductances, nodes
// turning to gas in random order one to five at a time, each solve from the last field:
// with amg_flux_tolerance 0 the evaporation rate is the factor's to the residual's 1e-6; at
// 0.1 the imbalance left is at most a tenth of the smaller of the rate and the imbalance the
// solve started from, and the rate misses the factor's by no more than that imbalance (of a
// source in the gas, part goes to the wet nodes and the rest to the air).
TEST(VapourSolver, AmgStopsAtTheFluxImbalanceAsked) {
  for (bool throat : {false, true}) {
    SCOPED_TRACE(throat ? "meniscus in the throat" : "meniscus at the pore centre");
    std::mt19937 rng(11);
    const int m = 10;
    auto gr = random_lattice(m, throat, rng);
    std::vector<std::uint8_t> gas(gr.n, 0);
    for (std::int64_t a = gr.n - m * m; a < gr.n; ++a) gas[a] = 1;
    std::vector<std::int64_t> order;
    for (std::int64_t a = 0; a < gr.n - m * m; ++a) order.push_back(a);
    std::shuffle(order.begin(), order.end(), rng);
    auto tight = drying::make_amg_solver(gr, 1e-6, 0.0), loose = drying::make_amg_solver(gr, 1e-6, 0.1);
    auto factor = drying::make_rowadd_solver(gr, gas, 1);
    std::vector<double> ut(gr.n, 1.0), ul(gr.n, 1.0), uf(gr.n, 1.0);
    // per gas node: the flux the neighbours and the air give it (0 when solved), and the
    // evaporation rate, with u = 1 on the wet nodes and 0 in the air
    auto imbalance = [&](const std::vector<double>& u) {
      double sum = 0;
      for (std::int64_t a = 0; a < gr.n; ++a) {
        if (!gas[a]) continue;
        double r = gr.bulk[a] * (0.0 - u[a]);
        for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e)
          r += gr.link(e, true, gas[gr.adj[e]] != 0) * (u[gr.adj[e]] - u[a]);
        sum += std::abs(r);
      }
      return sum;
    };
    auto rate = [&](const std::vector<double>& u) {
      double sum = 0;
      for (std::int64_t a = 0; a < gr.n; ++a)
        if (gas[a])
          for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e)
            if (!gas[gr.adj[e]]) sum += gr.to_wet(e) * (u[gr.adj[e]] - u[a]);
      return sum;
    };
    std::uniform_int_distribution<int> group(1, 5);
    std::size_t next = 0, solves = 0;
    double worst_tight = 0, worst_loose = 0;
    while (next < order.size()) {
      for (int q = group(rng); q > 0 && next < order.size(); --q) {
        const std::int64_t k = order[next++];
        factor->set_gas(k);
        gas[k] = 1;
      }
      const double start = imbalance(ul);
      factor->solve(gas, 0.0, uf);
      tight->solve(gas, 0.0, ut);
      loose->solve(gas, 0.0, ul);
      const double exact = rate(uf);
      if (exact <= 0) continue;  // every node gas: nothing evaporates
      ++solves;
      worst_tight = std::max(worst_tight, std::abs(rate(ut) / exact - 1));
      // the rule as the solver sees it (the rate at its own answer), or the residual already
      // at 1e-6 of the drive (an imbalance of 1e-4 of the rate at most on these 1,000 nodes),
      // and what the rule guarantees
      const double left = imbalance(ul), allowed = 0.1 * std::min(start, rate(ul));
      ASSERT_LE(left, std::max(allowed * (1 + 1e-9), 1e-4 * exact)) << "after " << next << " nodes";
      ASSERT_LE(std::abs(rate(ul) - exact), left * (1 + 1e-9) + 1e-9 * exact) << "after " << next << " nodes";
      worst_loose = std::max(worst_loose, std::abs(rate(ul) / exact - 1));
    }
    std::printf("%zu solves: the rate within %.2g of the factor's at tolerance 0, within %.2g at 0.1\n", solves,
                worst_tight, worst_loose);
    EXPECT_GT(solves, 100u);
    EXPECT_LT(worst_tight, 1e-5);
  }
}

TEST(VapourSolver, UpdatesAndThreadsEqualAFreshFactorisation) {
  for (bool throat : {false, true}) {
    std::mt19937 rng(7);
    const int m = 10;
    auto gr = random_lattice(m, throat, rng);
    std::vector<std::uint8_t> gas(gr.n, 0);
    for (std::int64_t a = gr.n - m * m; a < gr.n; ++a) gas[a] = 1;  // the top layer
    std::vector<std::int64_t> order;
    for (std::int64_t a = 0; a < gr.n - m * m; ++a) order.push_back(a);
    std::shuffle(order.begin(), order.end(), rng);
    auto one = drying::make_rowadd_solver(gr, gas, 1), three = drying::make_rowadd_solver(gr, gas, 3);
    // the exact mode's solver: values exact where they are read again (gas nodes next to a
    // wet node, and their gas neighbours), stale elsewhere until a full solve
    auto read = drying::make_rowadd_solver(gr, gas, 2, false);
    std::vector<double> u1(gr.n, 1.0), u3(gr.n, 1.0), ur(gr.n, 1.0), u_read(gr.n, 1.0);
    double worst_read = 0, worst_unread = 0;
    std::size_t read_nodes = 0;
    std::uniform_int_distribution<int> group(1, 5);
    double worst = 0;
    std::size_t next = 0, solves = 0;
    while (next < order.size()) {
      for (int q = group(rng); q > 0 && next < order.size(); --q) {
        const std::int64_t k = order[next++];
        one->set_gas(k);
        three->set_gas(k);
        read->set_gas(k);
        gas[k] = 1;
      }
      one->solve(gas, 0.0, u1);
      three->solve(gas, 0.0, u3);
      read->solve(gas, 0.0, u_read);
      std::fill(ur.begin(), ur.end(), 1.0);
      drying::make_reference_solver(gr, gas)->solve(gas, 0.0, ur);
      ++solves;
      std::vector<std::uint8_t> near_wet(gr.n, 0);
      for (std::int64_t a = 0; a < gr.n; ++a)
        for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e) near_wet[a] |= !gas[gr.adj[e]];
      for (std::int64_t a = 0; a < gr.n; ++a) {
        ASSERT_EQ(u1[a], u3[a]) << "threads change the field at node " << a << " after " << next << " nodes";
        worst = std::max(worst, std::abs(u1[a] - ur[a]));
        bool is_read = gas[a] && near_wet[a];
        for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e) is_read |= gas[a] && gas[gr.adj[e]] && near_wet[gr.adj[e]];
        if (is_read) {
          worst_read = std::max(worst_read, std::abs(u_read[a] - ur[a]));
          ++read_nodes;
        } else if (gas[a]) {
          worst_unread = std::max(worst_unread, std::abs(u_read[a] - ur[a]));
        }
      }
    }
    std::printf("  meniscus %s: %zu solves, largest difference from a fresh factorisation %.2e (u* = 1)\n",
                throat ? "in the throat" : "at the centre", solves, worst);
    EXPECT_GT(solves, 64u * 3);  // updates and several full solves
    // u in [0, 1]; a direct solve of this well-conditioned lattice is good to about 1e-15,
    // 64 updates add their round-off: 1e-12 leaves two decades for it
    EXPECT_LT(worst, 1e-12);
    std::printf("  the read set alone (%zu node-solves): largest difference %.2e\n", read_nodes, worst_read);
    EXPECT_LT(worst_read, 1e-12);
    EXPECT_GT(read_nodes, solves * 10);
    EXPECT_GT(worst_unread, 1e-6);  // the others were left stale: the skip was taken
    auto st = one->stats();
    EXPECT_EQ(st.solves, static_cast<std::int64_t>(solves));
    EXPECT_GT(st.factor_nonzeros, gr.n);
    EXPECT_EQ(st.ordering, "nesdis");
    EXPECT_EQ(st.threads, 1);
    EXPECT_EQ(three->stats().threads, 3);  // the nested-dissection tree split three ways
  }
}

// Lookahead: a block solve prepares the fields after forecast nodes turn to gas, and the
// solves that follow take them from there while the forecast holds. Against the solver
// without it, at the nodes the exact mode reads (gas nodes next to a wet one and their gas
// neighbours), for forecasts right, half right, wrong, empty and malformed, one to five
// nodes turning to gas between solves, each block width (3, 7, 15 forecast nodes).
TEST(VapourSolver, LookaheadFieldsEqualUpdatesWhateverTheForecast) {
  for (bool throat : {false, true})
    for (int count : {3, 7, 15}) {
      SCOPED_TRACE(testing::Message() << (throat ? "throat" : "centre") << ", lookahead " << count);
      std::mt19937 rng(11);
      const int m = 10;
      auto gr = random_lattice(m, throat, rng);
      // links to the air below the top layer too (the column boundary layer's surface
      // pores have them): a forecast node's own bulk term
      for (std::int64_t a = 0; a < gr.n; a += 7) {
        gr.bulk[a] = 0.3 + 0.1 * static_cast<double>(a % 5);
        if (throat) gr.bulk_wet[a] = 1.5 * gr.bulk[a];
      }
      std::vector<std::uint8_t> gas(gr.n, 0);
      for (std::int64_t a = gr.n - m * m; a < gr.n; ++a) gas[a] = 1;
      std::vector<std::int64_t> order;
      for (std::int64_t a = 0; a < gr.n - m * m; ++a) order.push_back(a);
      std::shuffle(order.begin(), order.end(), rng);
      auto plain = drying::make_rowadd_solver(gr, gas, 2, false), ahead = drying::make_rowadd_solver(gr, gas, 2, false);
      std::size_t next = 0;
      int call = 0;
      ahead->set_lookahead(
          [&](int n) {
            std::vector<std::int64_t> f;
            const int kind = call++ % 5;
            if (next == order.size()) return f;  // every node is gas
            for (int q = 0; q < n; ++q) {
              const std::size_t at = next + static_cast<std::size_t>(q);
              const bool right = kind == 0 || (kind == 1 && q < n / 2);
              if (kind == 3) break;                      // nothing forecast
              if (kind == 4) f.push_back(q % 2 ? -5 : gr.n - 1);  // out of range, or a gas node
              else if (right && at < order.size()) f.push_back(order[at]);
              else f.push_back(order[std::uniform_int_distribution<std::size_t>(next, order.size() - 1)(rng)]);
            }
            return f;
          },
          count);
      std::vector<double> u0(gr.n, 1.0), u1(gr.n, 1.0), ur(gr.n, 1.0);
      std::uniform_int_distribution<int> group(1, 5);
      double worst = 0;
      std::size_t read_nodes = 0;
      while (next < order.size()) {
        for (int q = group(rng); q > 0 && next < order.size(); --q) {
          const std::int64_t k = order[next++];
          plain->set_gas(k);
          ahead->set_gas(k);
          gas[k] = 1;
        }
        plain->solve(gas, 0.0, u0);
        ahead->solve(gas, 0.0, u1);
        std::fill(ur.begin(), ur.end(), 1.0);
        drying::make_reference_solver(gr, gas)->solve(gas, 0.0, ur);
        std::vector<std::uint8_t> near_wet(gr.n, 0);
        for (std::int64_t a = 0; a < gr.n; ++a)
          for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e) near_wet[a] |= !gas[gr.adj[e]];
        for (std::int64_t a = 0; a < gr.n; ++a) {
          bool is_read = gas[a] && near_wet[a];
          for (std::int64_t e = gr.start[a]; e < gr.start[a + 1]; ++e) is_read |= gas[a] && gas[gr.adj[e]] && near_wet[gr.adj[e]];
          if (!is_read) continue;
          ++read_nodes;
          worst = std::max({worst, std::abs(u1[a] - u0[a]), std::abs(u1[a] - ur[a])});
        }
      }
      const SolverStats st = ahead->stats();
      std::printf("  %s, lookahead %d: %lld solves, %lld blocks, %lld from a block; largest difference %.2e\n",
                  throat ? "throat" : "centre", count, static_cast<long long>(st.solves),
                  static_cast<long long>(st.lookahead_blocks), static_cast<long long>(st.lookahead_hits), worst);
      // as the update path (UpdatesAndThreadsEqualAFreshFactorisation): 1e-12 of u* = 1
      EXPECT_LT(worst, 1e-12);
      EXPECT_GT(read_nodes, 1000u);
      if (throat) {  // links that change with the states: no lookahead
        EXPECT_EQ(st.lookahead_blocks + st.lookahead_hits, 0);
      } else {
        // the right forecasts are taken (one solve in five is forecast right, one or more
        // groups of 1-5 nodes then follow from its block), the wrong ones cost a block
        EXPECT_GT(st.lookahead_hits, st.solves / 20);
        EXPECT_GT(st.lookahead_blocks, st.solves / 3);
      }
    }
}

TEST(VapourSolver, TheBackwardSolveSplitsBelowALongTopSeparator) {
  // a 20x20x20 lattice: nested dissection's top separator is a plane of about 400 nodes, a
  // chain of single children in the elimination tree that the split must descend whole
  std::mt19937 rng(3);
  auto gr = random_lattice(20, false, rng);
  std::vector<std::uint8_t> gas(gr.n, 1);
  EXPECT_EQ(drying::make_rowadd_solver(gr, gas, 2)->stats().threads, 2);
  EXPECT_EQ(drying::make_rowadd_solver(gr, gas, 4)->stats().threads, 4);
  EXPECT_EQ(drying::make_rowadd_solver(gr, gas, 1)->stats().threads, 1);
}

namespace {
// Every option field: its value in a config with every key at the schema's default, and in
// a default-constructed struct. The sizes below make a new field fail to compile until it
// is listed here.
#define POREDRY_DRYING_FIELDS(X)                                                                                  \
  X(temperature_K) X(pressure_Pa) X(relative_humidity) X(surface_tension_N_m) X(liquid_density_kg_m3)            \
  X(vapour_pressure_Pa) X(diffusivity_m2_s) X(stefan) X(meniscus) X(molar_mass_kg_kmol) X(gas_constant_J_kmol_K) \
  X(boundary_layer) X(boundary_layer_thickness_m) X(boundary_layer_cell_size_m) X(mode) X(jumps_per_solve)       \
  X(local_hops) X(full_solve_every) X(held_flux_tolerance) X(full_solver) X(amg_flux_tolerance) X(amg_ranks)     \
  X(solver_threads) X(lookahead) X(kelvin) X(gravity) X(gravity_m_s2) X(viscosity) X(heat) X(held_temperature_tolerance) \
  X(auto_physics)                                                                                                 \
  X(air_conductivity_W_m_K) X(latent_heat_J_kg) X(solid_conductivity_W_m_K) X(liquid_conductivity_W_m_K)        \
  X(heat_bottom) X(bottom_temperature_K) X(bottom_heat_flux_W_m2) X(liquid_viscosity_Pa_s)
#define POREDRY_NETWORK_FIELDS(X) X(entry_radius) X(top) X(surface_tension_N_m) X(min_cell_porosity) X(length_floor_fraction)
#define POREDRY_COUPLING_FIELDS(X)                                                                                   \
  X(fix_id) X(two_way) X(jumps_per_event) X(relax_chunk_steps) X(relax_max_steps) X(relax_kinetic_energy_J)         \
  X(rebuild_displacement) X(one_way_force_range) X(force_ramp_steps) X(rebuild_ramp_steps) X(max_rebuilds_per_event)\
  X(output_every)                                                                                                 \
  X(end_saturation) X(end_time_s) X(max_events) X(checkpoint_every)
#define POREDRY_COUNT(f) +1
static_assert((0 POREDRY_DRYING_FIELDS(POREDRY_COUNT)) == 39 && sizeof(DryingOptions) == 256,
              "DryingOptions changed: list its fields in POREDRY_DRYING_FIELDS and update the count and size");
static_assert((0 POREDRY_NETWORK_FIELDS(POREDRY_COUNT)) == 5 && sizeof(NetworkOptions) == 32,
              "NetworkOptions changed: list its fields in POREDRY_NETWORK_FIELDS and update the count and size");
static_assert((0 POREDRY_COUPLING_FIELDS(POREDRY_COUNT)) == 16 && sizeof(CouplingOptions) == 144,
              "CouplingOptions changed: list its fields in POREDRY_COUPLING_FIELDS and update the count and size");
}  // namespace

TEST(Config, StructDefaultsAreTheSchemasDefaults) {
  // The config schema (docs/config-keys.md) is the one place of every default; the option
  // structs' initialisers must say the same, or a library caller and a config user would run
  // different physics. The grid cell size stays 0 (left to the network) in both.
  const RunConfig schema = parse_config(default_config_toml(), "defaults");
  const DryingOptions drying{};
  const NetworkOptions network{};
  const CouplingOptions coupling{};
#define POREDRY_SAME(owner, f) EXPECT_EQ(schema.owner.f, owner.f) << #owner "." #f;
#define POREDRY_SAME_DRYING(f) POREDRY_SAME(drying, f)
#define POREDRY_SAME_NETWORK(f) POREDRY_SAME(network, f)
#define POREDRY_SAME_COUPLING(f) POREDRY_SAME(coupling, f)
  POREDRY_DRYING_FIELDS(POREDRY_SAME_DRYING)
  POREDRY_NETWORK_FIELDS(POREDRY_SAME_NETWORK)
  POREDRY_COUPLING_FIELDS(POREDRY_SAME_COUPLING)
}
