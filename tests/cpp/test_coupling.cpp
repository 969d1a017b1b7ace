// The coupling module without LIGGGHTS: liquid carried over to a rebuilt network, and the
// event loop driven by a DEM double.
#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "poredry/coupling.hpp"
#include "poredry/drying.hpp"
#include "poredry/network.hpp"
#include "test_util.hpp"

using namespace poredry;

namespace {

ParticleSet fixture() { return network_sample(read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump"), SampleTop::surface); }

double sum(const std::vector<double>& v) {
  long double s = 0;
  for (double x : v) s += x;
  return static_cast<double>(s);
}

// A drying of `jumps` Haines jumps on the network of ps.
std::vector<double> dried(const Network& net, int jumps) {
  Drying d(net, DryingOptions{});
  JumpRecord r;
  for (int k = 0; k < jumps; ++k) d.step(r);
  return d.liquid_volume();
}

// Every cluster has at most one partial pore, and it touches gas or the open top.
void expect_one_partial_pore_per_cluster_at_the_interface(const Network& net, const std::vector<double>& liquid) {
  Drying d(net, DryingOptions{});
  DryingState st = d.state();
  st.liquid_volume = liquid;
  for (std::size_t p = 0; p < liquid.size(); ++p) st.gas[p] = liquid[p] > 0 ? 0 : 1;
  st.liquid_total_m3 = sum(liquid);
  d.restore(st);
  const auto label = d.cluster_labels();
  std::map<std::int64_t, int> partial;
  std::vector<std::vector<std::int64_t>> nb(net.n_pores());
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_area[t] > 0 && std::isfinite(net.throat_entry_pressure[t])) {
      nb[net.throat_conns[t][0]].push_back(net.throat_conns[t][1]);
      nb[net.throat_conns[t][1]].push_back(net.throat_conns[t][0]);
    }
  for (std::size_t p = 0; p < liquid.size(); ++p) {
    ASSERT_LE(liquid[p], net.pore_volume[p]) << "pore " << p;
    if (liquid[p] > 0 && liquid[p] < net.pore_volume[p]) {
      ++partial[label[p]];
      bool touches = net.pore_surface[p] && net.pore_surface_area[p] > 0;
      for (auto q : nb[p]) touches = touches || liquid[q] == 0;
      EXPECT_TRUE(touches) << "partial pore " << p << " has no gas access";
    }
  }
  for (auto [c, n] : partial) EXPECT_LE(n, 1) << "cluster " << c;
}

}  // namespace

// Rebuilt from the same positions, the network is the same and the liquid is carried over
// exactly: the drying continues as if nothing happened.
TEST(LiquidTransfer, UnchangedPositionsAreTheIdentity) {
  const ParticleSet ps = fixture();
  const Network a = build_network(ps, NetworkOptions{}), b = build_network(ps, NetworkOptions{});
  Drying da(a, DryingOptions{});
  JumpRecord r;
  for (int k = 0; k < 700; ++k) da.step(r);
  LiquidTransfer tr = transfer_liquid(a, ps, da.liquid_volume(), b, ps);
  EXPECT_EQ(tr.kept, static_cast<std::int64_t>(b.n_pores()));
  EXPECT_EQ(tr.located, 0);
  EXPECT_EQ(tr.expelled_m3, 0.0);
  ASSERT_EQ(tr.liquid, da.liquid_volume());  // bit for bit

  Drying db(b, DryingOptions{});
  DryingState st = da.state();
  db.restore(st);
  for (int k = 0; k < 200; ++k) {
    JumpRecord ra, rb;
    ASSERT_EQ(da.step(ra), db.step(rb));
    ASSERT_EQ(ra.emptied_pore, rb.emptied_pore) << "jump " << k;
    ASSERT_NEAR(ra.time_s, rb.time_s, 1e-12 * ra.time_s) << "jump " << k;  // a fresh factorisation: round-off
  }
}

// Moved particles (random displacements of 5 % of the smallest radius and a 1 % vertical
// compression): every liquid body keeps its volume to 1e-12, the clusters have one partial
// pore each, at the interface, and nothing is expelled while gas pores can take the excess.
TEST(LiquidTransfer, MovedParticlesKeepEveryBodysLiquid) {
  const ParticleSet ps = fixture();
  const Network a = build_network(ps, NetworkOptions{});
  double rmin = *std::min_element(ps.radius.begin(), ps.radius.end());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int jumps : {0, 300, 1500}) {
    ParticleSet moved = ps;
    for (auto& c : moved.centre) {
      for (int d = 0; d < 3; ++d) c[d] += 0.05 * rmin * u(rng) / std::sqrt(3.0);
      c[2] = ps.box_lo[2] + 0.99 * (c[2] - ps.box_lo[2]);
    }
    moved = network_sample(moved, SampleTop::surface);
    const Network b = build_network(moved, NetworkOptions{});
    const auto liquid = dried(a, jumps);
    LiquidTransfer tr = transfer_liquid(a, ps, liquid, b, moved);
    SCOPED_TRACE(jumps);
    EXPECT_GT(tr.located, 0);  // some cells changed
    EXPECT_LE(tr.max_body_error, 1e-12);
    const double before = sum(liquid), after = sum(tr.liquid);
    EXPECT_NEAR(after + tr.expelled_m3, before, 1e-12 * before);
    if (jumps == 0) {
      // saturated and compressed by 1 %: the excess leaves through the top
      EXPECT_GT(tr.expelled_m3, 0.0);
      EXPECT_NEAR(tr.expelled_m3, a.void_volume - b.void_volume, 1e-12 * a.void_volume);
    } else {
      EXPECT_EQ(tr.expelled_m3, 0.0);  // gas pores next to every body took the excess
    }
    expect_one_partial_pore_per_cluster_at_the_interface(b, tr.liquid);
  }
}

namespace {

// A DEM without dynamics: every run compresses the packing towards its bottom by `strain`
// per call (an affine shrinkage) and leaves it at rest; forces are recorded, not integrated.
class ShrinkingDem : public DemBackend {
 public:
  ShrinkingDem(ParticleSet ps, double strain) : ps_(std::move(ps)), strain_(strain) {}
  bool is_root() const override { return true; }
  void on_root(const std::function<void()>& f) override { f(); }
  std::int64_t broadcast(std::int64_t v) override { return v; }
  ParticleSet gather() override { return ps_; }
  void set_forces(const ForceField& f) override {
    ids_ = f.ids;
    force_ = f.force;
    limited_ = !f.reference.empty();
    radius_ = f.valid_radius;
  }
  void run(long steps) override {
    ++runs_;
    steps_ += steps;
    for (auto& c : ps_.centre) c[2] = ps_.box_lo[2] + (1.0 - strain_) * (c[2] - ps_.box_lo[2]);
  }
  double kinetic_energy() override { return 0.0; }
  long timestep() const override { return steps_; }

  ParticleSet ps_;
  double strain_;
  long runs_ = 0, steps_ = 0;
  std::vector<std::int64_t> ids_;
  std::vector<Vec3> force_;
  bool limited_ = false;
  double radius_ = 0;
};

}  // namespace

// The event loop: mass balance at every event, rebuilds as the packing shrinks, forces only
// on particles that border a wet pore, and the relaxation ends on the kinetic energy.
TEST(CoupledDrying, EventLoopKeepsTheMassAndForcesOnlyWetParticles) {
  ShrinkingDem dem(read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump"), 2e-4);
  CouplingOptions opt;
  opt.jumps_per_event = 100;
  opt.relax_chunk_steps = 10;
  DemParameters par;
  par.kinetic_energy_threshold_J = 1e-15;
  CoupledDrying run(dem, opt, NetworkOptions{}, DryingOptions{}, par);
  run.set_up();
  EXPECT_EQ(dem.steps_, 20);  // at rest: two quiet checks in a row end the relaxation
  EventRecord rec;
  std::int64_t events = 0;
  double last_height = HUGE_VAL;
  while (run.advance(rec)) {
    ++events;
    EXPECT_LE(rec.mass_balance_error, 1e-12) << "event " << rec.event;
    EXPECT_LT(rec.mechanics.height_m, last_height);  // the double shrinks at every run
    last_height = rec.mechanics.height_m;
    EXPECT_TRUE(dem.limited_);
    // particles with a force are vertices of a wet pore of the network they were computed on
    const Network& net = run.network();
    const auto& liquid = run.drying().liquid_volume();
    std::map<std::int64_t, bool> wet;
    for (std::size_t p = 0; p < net.n_pores(); ++p)
      for (auto id : net.pore_spheres[p])
        if (id >= 0 && liquid[p] > 0) wet[id] = true;
    const auto& ids = run.network_particles().id;
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const auto& f = run.forces().particle[i];
      if (f[0] != 0 || f[1] != 0 || f[2] != 0) EXPECT_TRUE(wet.count(ids[i])) << "particle " << ids[i];
    }
  }
  EXPECT_GT(run.rebuilds(), 0);
  EXPECT_GT(events, 5);
  EXPECT_LE(run.liquid_mass_balance_error(), 1e-12);
  EXPECT_NEAR(run.evaporated_kg() + run.expelled_kg() + run.drying().liquid_mass(), run.initial_liquid_mass_kg(),
              1e-12 * run.initial_liquid_mass_kg());
}

// A state exported and imported continues identically.
TEST(CoupledDrying, ExportedStateResumes) {
  CouplingOptions opt;
  opt.jumps_per_event = 150;
  DemParameters par;
  par.kinetic_energy_threshold_J = 1e-15;
  const ParticleSet start = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  ShrinkingDem dem_a(start, 2e-4);
  CoupledDrying a(dem_a, opt, NetworkOptions{}, DryingOptions{}, par);
  a.set_up();
  EventRecord ra, rb;
  for (int k = 0; k < 4; ++k) a.advance(ra);
  const CouplingState st = a.state();
  ShrinkingDem dem_b(dem_a.ps_, 2e-4);
  CoupledDrying b(dem_b, opt, NetworkOptions{}, DryingOptions{}, par);
  b.resume(st);
  for (int k = 0; k < 4; ++k) {
    a.advance(ra);
    b.advance(rb);
    EXPECT_EQ(ra.event, rb.event);
    EXPECT_EQ(ra.n_jumps, rb.n_jumps);
    EXPECT_NEAR(ra.time_s, rb.time_s, 1e-12 * ra.time_s);
    EXPECT_EQ(ra.n_rebuilds, rb.n_rebuilds);
    EXPECT_NEAR(ra.volumetric_strain, rb.volumetric_strain, 1e-12);
  }
}
