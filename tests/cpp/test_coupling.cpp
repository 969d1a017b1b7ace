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

// The triangulation build_network hands over as the network's locator is the one a locator
// makes afresh: every pore's centre, and points between pores, land in the same pore.
TEST(LiquidTransfer, TheHandedOverLocatorLocatesAsAFreshOne) {
  const ParticleSet ps = fixture();
  std::unique_ptr<PoreLocator> handed;
  const Network net = build_network(ps, NetworkOptions{}, nullptr, &handed);
  ASSERT_TRUE(handed);
  const PoreLocator fresh(ps, net);
  std::int64_t own = 0;
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    const Vec3& c = net.pore_centre[p];
    ASSERT_EQ(handed->locate(c), fresh.locate(c)) << "pore " << p;
    const Vec3& d = net.pore_centre[(p * 7919) % net.n_pores()];
    const Vec3 mid{0.5 * (c[0] + d[0]), 0.5 * (c[1] + d[1]), 0.5 * (c[2] + d[2])};
    ASSERT_EQ(handed->locate(mid), fresh.locate(mid)) << "between pores " << p;
    own += handed->locate(c) == static_cast<std::int64_t>(p);
  }
  // a power centre may lie outside its own cell (an obtuse cell): most lie inside
  EXPECT_GT(own, static_cast<std::int64_t>(net.n_pores()) / 2);
}

// A rebuilt network's vapour factor starts from the order of the network before, carried over
// through the transfer's sources (no nested dissection, most of a new solver's cost): over five
// rebuilds in a row (every particle moved by up to 5 % of the smallest radius, the rebuild
// tolerance) its factor holds a few per cent more entries than a fresh nested dissection's
// (never more than the 1.25 times the solver accepts before it makes one), and the drying
// on it is the drying on the fresh order to round-off (the same system, eliminated in another
// order). A useless order (the pores shuffled) is dropped for a nested dissection.
TEST(LiquidTransfer, TheCarriedOrderFillsAsAFreshOneAndDriesTheSame) {
  ParticleSet ps = fixture();
  auto net = std::make_unique<Network>(build_network(ps, NetworkOptions{}));
  auto dry = std::make_unique<Drying>(*net, DryingOptions{});
  JumpRecord r;
  for (int k = 0; k < 700; ++k) dry->step(r);
  const double rmin = *std::min_element(ps.radius.begin(), ps.radius.end());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0, mean = 0;
  for (int rebuild = 0; rebuild < 5; ++rebuild) {
    SCOPED_TRACE(rebuild);
    ParticleSet moved = ps;
    for (auto& c : moved.centre)
      for (int d = 0; d < 3; ++d) c[d] += 0.05 * rmin * u(rng) / std::sqrt(3.0);
    moved = network_sample(moved, SampleTop::surface);
    auto next = std::make_unique<Network>(build_network(moved, NetworkOptions{}));
    LiquidTransfer tr = transfer_liquid(*net, ps, dry->liquid_volume(), *next, moved);
    ASSERT_EQ(dry->elimination_order().pore_rank.size(), net->n_pores());
    EliminationOrder order = carried_order(*dry, tr);
    ASSERT_EQ(order.pore_rank.size(), next->n_pores());
    std::vector<std::int64_t> rank = order.pore_rank;
    auto carried = std::make_unique<Drying>(*next, DryingOptions{}, MPI_COMM_SELF, &order);
    Drying fresh(*next, DryingOptions{});
    const EliminationOrder c = carried->elimination_order(), f = fresh.elimination_order();
    EXPECT_EQ(c.nd_entries_per_node, order.nd_entries_per_node) << "the carried order was dropped";
    worst = std::max(worst, c.entries_per_node / f.entries_per_node);
    mean += c.entries_per_node / f.entries_per_node / 5;
    EXPECT_LE(c.entries_per_node, 1.25 * f.entries_per_node);

    const DryingState st = carried_drying_state(*dry, *carried, tr);
    carried->restore(st);
    fresh.restore(st);
    for (int k = 0; k < 100; ++k) {
      JumpRecord rc, rf;
      ASSERT_EQ(carried->step(rc), fresh.step(rf));
      ASSERT_EQ(rc.emptied_pore, rf.emptied_pore) << "jump " << k;
      ASSERT_NEAR(rc.time_s, rf.time_s, 1e-12 * rf.time_s) << "jump " << k;
    }
    shuffle(rank.begin(), rank.end(), rng);
    order.pore_rank = rank;
    Drying shuffled(*next, DryingOptions{}, MPI_COMM_SELF, &order);
    const EliminationOrder s = shuffled.elimination_order();
    EXPECT_EQ(s.entries_per_node, f.entries_per_node) << "a shuffled order was kept";
    EXPECT_NE(s.nd_entries_per_node, order.nd_entries_per_node);
    ps = moved;
    net = std::move(next);
    dry = std::move(carried);
  }
  // measured 1.02-1.12, mean 1.06 (two nested dissections of nearly the same graph differ by a few %)
  EXPECT_LE(mean, 1.10);
  std::printf("carried order: %.4f x (mean), at most %.4f x the entries of a fresh nested dissection\n", mean, worst);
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
  int one_body_events = 0;
  double first_top_share = -1;
  while (run.advance(rec)) {
    if (first_top_share < 0) first_top_share = rec.wet_top_share;
    ++events;
    EXPECT_LE(rec.mass_balance_error, 1e-12) << "event " << rec.event;
    EXPECT_LT(rec.mechanics.height_m, last_height);  // the double shrinks at every run
    last_height = rec.mechanics.height_m;
    EXPECT_TRUE(dem.limited_);
    // one liquid body, no gravity: its P_c is every wet pore's suction on the network at the
    // event's end, and a capillary (not hydrostatic) pressure of the order of 2 gamma / r
    if (rec.n_clusters == 1 && run.drying().n_clusters() == 1) {
      const auto p_l = run.drying().liquid_pressures();
      const auto& v = run.drying().liquid_volume();
      for (std::size_t p = 0; p < p_l.size(); ++p)
        if (v[p] > 0) EXPECT_NEAR(rec.capillary_pressure_end_Pa, -p_l[p], 1e-9 * rec.capillary_pressure_end_Pa);
      EXPECT_EQ(rec.largest_body_liquid_share, 1.0);
      EXPECT_GT(rec.capillary_pressure_Pa, 100.0);
      EXPECT_LT(rec.capillary_pressure_Pa, 1e5);
      ++one_body_events;
    }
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
  EXPECT_GT(one_body_events, 0);
  EXPECT_GE(first_top_share, 0.5);  // the surface pores empty first, but not all in the first 100 jumps
  EXPECT_LE(first_top_share, 1.0);
  EXPECT_EQ(rec.wet_top_share, 0.0);  // the last event: dry, or a few bodies deep inside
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

namespace {

// A DEM that settles: a change of the capillary load gives the packing kinetic energy (in
// proportion to the change of the total force), which halves every `half_life` steps while the
// packing creeps towards its bottom in proportion to it. Copying it copies its whole state
// (positions, energy, the forces acting): what a LIGGGHTS restart with the forces set again is.
class SettlingDem : public DemBackend {
 public:
  SettlingDem(ParticleSet ps, double strain, double half_life) : ps_(std::move(ps)), strain_(strain), half_(half_life) {}
  bool is_root() const override { return true; }
  void on_root(const std::function<void()>& f) override { f(); }
  std::int64_t broadcast(std::int64_t v) override { return v; }
  ParticleSet gather() override { return ps_; }
  void set_forces(const ForceField& f) override {
    double total = 0;
    for (const auto& v : f.force) total += std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    energy_ += std::abs(total - total_);  // J per N of load change: the double's own units
    total_ = total;
  }
  void run(long steps) override {
    const double creep = strain_ * energy_ / (energy_ + 1e-6);
    for (auto& c : ps_.centre) c[2] = ps_.box_lo[2] + (1.0 - creep) * (c[2] - ps_.box_lo[2]);
    energy_ *= std::exp2(-static_cast<double>(steps) / half_);
    steps_ += steps;
  }
  double kinetic_energy() override { return energy_; }
  long timestep() const override { return steps_; }

  ParticleSet ps_;
  double strain_, half_, energy_ = 0, total_ = 0;
  long steps_ = 0;
};

}  // namespace

// A stop asked for inside an event's relaxation is taken at the next chunk once the forces are
// ramped in; the exported state (the event in progress with it) continues exactly as the
// uninterrupted run: same events, steps, rebuilds, times, forces and strains, bit for bit
// (the double is deterministic, and so must the loop be).
TEST(CoupledDrying, StopInsideAnEventResumesAsTheUninterruptedRun) {
  CouplingOptions opt;
  opt.jumps_per_event = 100;
  opt.relax_chunk_steps = 50;
  opt.force_ramp_steps = 120;  // not a multiple of the chunk: the stop waits for the ramp's end
  DemParameters par;
  par.kinetic_energy_threshold_J = 1e-9;
  const ParticleSet start = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/poly500.dump");
  const int events = 6, stopped = 3;
  SettlingDem dem_c(start, 4e-4, 60);
  CoupledDrying c(dem_c, opt, NetworkOptions{}, DryingOptions{}, par);
  c.set_up();
  std::vector<EventRecord> full(events);
  for (auto& r : full) ASSERT_TRUE(c.advance(r));
  // the double relaxes each event over many chunks and rebuilds the network inside it
  ASSERT_GT(full[stopped].relax_steps, 6 * opt.relax_chunk_steps);
  ASSERT_GT(full[stopped].rebuilds_in_event, 0);

  SettlingDem dem_a(start, 4e-4, 60);
  CoupledDrying a(dem_a, opt, NetworkOptions{}, DryingOptions{}, par);
  a.set_up();
  // asked 70 steps after the relaxation's first rebuild-free chunks began: inside the ramp of
  // the event's forces or of a rebuild's
  const long ask_at = full[stopped - 1].dem_step + 3 * opt.relax_chunk_steps + 20;
  long asked_at = -1;
  a.set_stop_request([&] {
    if (dem_a.steps_ < ask_at) return false;
    asked_at = dem_a.steps_;
    return true;
  });
  EventRecord ra;
  int done = 0;
  while (a.advance(ra)) {
    ASSERT_LT(done, events);
    EXPECT_EQ(ra.dem_step, full[done].dem_step);
    ++done;
  }
  EXPECT_EQ(done, stopped);
  EXPECT_EQ(a.events_done(), stopped);
  EXPECT_TRUE(a.event_interrupted());
  EXPECT_EQ(a.stop_reason(), "interrupted");
  EXPECT_EQ(ra.event, stopped - 1);  // the unfinished event left no record
  // taken at the first chunk after the request that has the forces fully ramped in
  EXPECT_GE(dem_a.steps_, asked_at);
  EXPECT_LE(dem_a.steps_, asked_at + opt.force_ramp_steps + opt.relax_chunk_steps);
  EXPECT_LT(dem_a.steps_, full[stopped].dem_step);  // well before the event's end
  const CouplingState st = a.state();
  ASSERT_TRUE(st.in_event.active);
  EXPECT_EQ(st.event, stopped - 1);
  EXPECT_EQ(st.in_event.relax_steps, dem_a.steps_ - full[stopped - 1].dem_step);
  EXPECT_EQ(st.in_event.saturation, full[stopped].saturation);

  SettlingDem dem_b = dem_a;
  CoupledDrying b(dem_b, opt, NetworkOptions{}, DryingOptions{}, par);
  b.resume(st);
  for (int k = stopped; k < events; ++k) {
    EventRecord rb;
    ASSERT_TRUE(b.advance(rb));
    const EventRecord& rc = full[k];
    EXPECT_EQ(rb.event, rc.event);
    EXPECT_EQ(rb.n_jumps, rc.n_jumps);
    EXPECT_EQ(rb.dem_step, rc.dem_step) << "event " << k;
    EXPECT_EQ(rb.relax_steps, rc.relax_steps) << "event " << k;
    EXPECT_EQ(rb.rebuilds_in_event, rc.rebuilds_in_event) << "event " << k;
    EXPECT_EQ(rb.n_rebuilds, rc.n_rebuilds);
    EXPECT_EQ(rb.n_pores, rc.n_pores);
    EXPECT_EQ(rb.time_s, rc.time_s);
    EXPECT_EQ(rb.saturation, rc.saturation);
    EXPECT_EQ(rb.max_force_N, rc.max_force_N);
    EXPECT_EQ(rb.capillary_pressure_Pa, rc.capillary_pressure_Pa);
    EXPECT_EQ(rb.capillary_pressure_end_Pa, rc.capillary_pressure_end_Pa);
    EXPECT_EQ(rb.largest_body_liquid_share, rc.largest_body_liquid_share);
    EXPECT_EQ(rb.wet_top_share, rc.wet_top_share);
    EXPECT_EQ(rb.max_displacement_m, rc.max_displacement_m);
    EXPECT_EQ(rb.volumetric_strain, rc.volumetric_strain);
    EXPECT_EQ(rb.kinetic_energy_J, rc.kinetic_energy_J);
    EXPECT_EQ(rb.evaporated_kg, rc.evaporated_kg);
  }
  EXPECT_EQ(b.liquid_mass_balance_error(), c.liquid_mass_balance_error());
}
