// The coupled event loop: drying -> forces -> quasi-static DEM -> (two-way) rebuilt network.
#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "poredry/coupling.hpp"
#include "poredry/error.hpp"

namespace poredry {
namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// The largest liquid body (by liquid volume): its P_c (the liquid-volume-weighted mean, one
// value without gravity), Pa, and its share of the sample's liquid; 0, 0 when none is left.
struct LargestBody {
  double capillary_pressure_Pa = 0, liquid_share = 0;
};
LargestBody largest_body(const Drying& dry) {
  const auto labels = dry.cluster_labels();
  const auto& liquid = dry.liquid_volume();
  std::vector<double> volume;
  for (std::size_t p = 0; p < labels.size(); ++p)
    if (labels[p] >= 0) {
      if (static_cast<std::size_t>(labels[p]) >= volume.size()) volume.resize(labels[p] + 1, 0.0);
      volume[labels[p]] += liquid[p];
    }
  if (volume.empty()) return {};
  const auto largest = std::max_element(volume.begin(), volume.end()) - volume.begin();
  double all = 0;
  for (double v : volume) all += v;
  const auto p_l = dry.liquid_pressures();
  double sum = 0, weight = 0;
  for (std::size_t p = 0; p < labels.size(); ++p)
    if (labels[p] == largest) {
      sum -= p_l[p] * liquid[p];
      weight += liquid[p];
    }
  return {weight > 0 ? sum / weight : 0.0, all > 0 ? volume[largest] / all : 0.0};
}

// The share of the open top's void area that lies over wet pores: 1 while the menisci are at
// the top, 0 once the drying front has left it.
double wet_top_share(const Network& net, const std::vector<double>& liquid) {
  double wet = 0, all = 0;
  for (std::size_t p = 0; p < net.n_pores(); ++p)
    if (net.pore_surface[p]) {
      all += net.pore_surface_area[p];
      if (liquid[p] > 0) wet += net.pore_surface_area[p];
    }
  return all > 0 ? wet / all : 0.0;
}

}  // namespace

double largest_displacement(const ParticleSet& a, const ParticleSet& b, const std::vector<std::uint8_t>* only) {
  if (a.id != b.id) throw Error("the DEM's particles changed (ids differ between two gathers): particles were lost");
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (only && !(*only)[i]) continue;
    double d2 = 0;
    for (int d = 0; d < 3; ++d) d2 += (a.centre[i][d] - b.centre[i][d]) * (a.centre[i][d] - b.centre[i][d]);
    m = std::max(m, d2);
  }
  return std::sqrt(m);
}

CoupledDrying::CoupledDrying(DemBackend& dem, const CouplingOptions& opt, const NetworkOptions& network,
                             const DryingOptions& drying, const DemParameters& par)
    : dem_(dem), opt_(opt), net_opt_(network), dry_opt_(drying), dem_par_(par) {
  ke_threshold_ = opt_.relax_kinetic_energy_J > 0 ? opt_.relax_kinetic_energy_J : par.kinetic_energy_threshold_J;
  if (!(ke_threshold_ > 0) || !std::isfinite(ke_threshold_))
    throw Error("[coupling] relax_kinetic_energy_J: no kinetic-energy threshold for the quasi-static relaxation (set "
                "it, or let the script define the variable ke_threshold as poredry pack's dem_settings.in does)");
  if (opt_.relax_chunk_steps < 1) throw Error("[coupling] relax_chunk_steps must be at least 1");
  if (net_opt_.top == SampleTop::lid)
    throw Error("[network] top = \"lid\": the coupled run has no lid (the DEM takes it off), so its sample ends at "
                "the aggregate's surface: remove the key, or set top = \"surface\"");
}

CoupledDrying::~CoupledDrying() = default;

// Chunks of DEM steps until the kinetic energy is below the threshold at two checks in a row
// (one low value can be the turning point of an oscillation), at most relax_max_steps. A stop
// is taken at the top of a chunk (after the last one's rebuild check), where a resumed run
// enters again with the same counters.
bool CoupledDrying::relax(EventInProgress& p, double& ke, bool& capped, bool stoppable) {
  capped = false;
  for (;;) {
    if (stoppable && stop_requested() && ramp_left_ <= 0) return false;
    if (p.relax_steps >= opt_.relax_max_steps) {
      capped = true;
      break;
    }
    const long chunk = std::min(opt_.relax_chunk_steps, opt_.relax_max_steps - p.relax_steps);
    double t = now_s();
    dem_.run(chunk);
    p.relax_steps += chunk;
    ramp_left_ -= chunk;
    ke = dem_.kinetic_energy();
    timing_.dem += now_s() - t;
    if (opt_.two_way && p.rebuilds < opt_.max_rebuilds_per_event) {
      t = now_s();
      ParticleSet now = dem_.gather();
      timing_.gather += now_s() - t;
      std::int64_t moved = 0;
      dem_.on_root([&] {
        moved = largest_displacement(built_all_, now, &forced_) > rebuild_tolerance_m_;
      });
      if (dem_.broadcast(moved)) {
        dem_.on_root([&] { rebuild(now); });
        apply_forces(opt_.rebuild_ramp_steps >= 0 ? opt_.rebuild_ramp_steps : opt_.force_ramp_steps);
        ++p.rebuilds;
        p.quiet_checks = 0;
        continue;
      }
    }
    p.quiet_checks = ke < ke_threshold_ && ramp_left_ <= 0 ? p.quiet_checks + 1 : 0;  // at rest under the full forces
    if (p.quiet_checks >= 2) break;
  }
  return true;
}

bool CoupledDrying::stop_requested() {
  if (!stop_seen_ && stop_asked_)  // the request may be seen once only (a STOP file is removed)
    stop_seen_ = dem_.broadcast(dem_.is_root() && stop_asked_() ? 1 : 0) != 0;
  return stop_seen_;
}

void CoupledDrying::check_stop_conditions() {
  // an event whose last jump emptied the last pore has not asked the drying for another: the
  // drying's own end ("dry: ...") rather than end_saturation = 0 reached
  if (!dry_->done() && dry_->liquid_mass() == 0) {
    JumpRecord none;
    if (dry_->step(none)) throw Error("internal: a Haines jump with no liquid left");
  }
  if (dry_->done()) stop_reason_ = dry_->stop_reason();
  else if (dry_->saturation() <= opt_.end_saturation) stop_reason_ = "end_saturation reached";
  else if (opt_.end_time_s > 0 && dry_->time() >= opt_.end_time_s) stop_reason_ = "end_time_s reached";
  else if (opt_.max_events > 0 && event_ + 1 >= opt_.max_events) stop_reason_ = "max_events reached";
}

void CoupledDrying::apply_forces(long ramp_steps) {
  ForceField field;
  dem_.on_root([&] {
    const double t = now_s();
    forces_ = force_model_->evaluate(dry_->pore_pressures());
    for (std::size_t i = 0; i < forces_.particle.size(); ++i)
      for (double v : forces_.particle[i])
        if (!std::isfinite(v))
          throw Error(fmt::format("internal: the capillary force on particle {} is not finite (event {})",
                                  built_.id[i], event_));
    field.ids = built_.id;  // particles outside the network (on top of the sample) get no force
    field.force = forces_.particle;
    // the particles whose motion makes the forces stale: those that carry one (a grain of the
    // dry region, a rattler, may move without changing any force)
    forced_.assign(built_all_.size(), 0);
    for (std::size_t i = 0, k = 0; i < built_.size(); ++i) {
      while (k < built_all_.size() && built_all_.id[k] != built_.id[i]) ++k;  // both sorted by id
      const auto& f = forces_.particle[i];
      if (k < built_all_.size()) forced_[k] = f[0] != 0 || f[1] != 0 || f[2] != 0;
    }
    field.ramp_steps = ramp_steps;
    // two-way: a force holds only near the geometry it was computed on (ten rebuild
    // tolerances: the check after each chunk rebuilds long before, unless the rebuilds of the
    // event ran out). One-way, the network of the start throughout: within
    // one_way_force_range of the start. Applied wherever a grain goes, the fixed network's
    // pull on a loose grain at the top of a 300-particle packing lifted it 10 radii out of
    // the sample; a range of a fraction of a radius cuts the force off grains that the load
    // only rearranges, and the sample swells.
    if (opt_.two_way) {
      field.reference = built_.centre;
      field.valid_radius = 10.0 * rebuild_tolerance_m_;
    } else if (opt_.one_way_force_range > 0) {
      field.reference = built_.centre;
      field.valid_radius = opt_.one_way_force_range * rebuild_tolerance_m_ / opt_.rebuild_displacement;
    }
    timing_.forces += now_s() - t;
  });
  dem_.set_forces(field);
  ramp_left_ = ramp_steps;
}

void CoupledDrying::build(const ParticleSet& gathered, const EliminationOrder* order) {
  ParticleSet sample = network_sample(gathered, SampleTop::surface);
  force_model_.reset();
  dry_.reset();
  net_ = std::make_unique<Network>(build_network(sample, net_opt_, nullptr, opt_.two_way ? &locator_ : nullptr));
  dry_ = std::make_unique<Drying>(*net_, dry_opt_, MPI_COMM_SELF, order);
  // one boundary layer for the whole run: its cell size (by default from the mean throat
  // length) is the first network's, not each rebuilt network's own
  dry_opt_.boundary_layer_cell_size_m = dry_->options().boundary_layer_cell_size_m;
  force_model_ = std::make_unique<CapillaryForceModel>(*net_, sample);
  built_ = std::move(sample);
  built_all_ = gathered;
}

void CoupledDrying::rebuild(const ParticleSet& gathered) {
  const double t = now_s();
  ParticleSet sample = network_sample(gathered, SampleTop::surface);
  std::unique_ptr<PoreLocator> locator;
  auto net = std::make_unique<Network>(build_network(sample, net_opt_, nullptr, &locator));
  LiquidTransfer tr = transfer_liquid(*net_, built_, dry_->liquid_volume(), *net, sample, locator_.get(), locator.get());
  if (tr.max_body_error > 1e-12)
    throw Error(fmt::format("internal: the liquid transfer to the rebuilt network lost {:.3g} of a body's mass",
                            tr.max_body_error));
  const EliminationOrder order = carried_order(*dry_, tr);
  auto dry = std::make_unique<Drying>(*net, dry_opt_, MPI_COMM_SELF, order.pore_rank.empty() ? nullptr : &order);
  dry->restore(carried_drying_state(*dry_, *dry, tr));
  expelled_kg_ += tr.expelled_m3 * dry_opt_.liquid_density_kg_m3;
  auto forces = std::make_unique<CapillaryForceModel>(*net, sample);
  // the old drying refers to the old network: replace it first
  dry_ = std::move(dry);
  net_ = std::move(net);
  locator_ = std::move(locator);
  force_model_ = std::move(forces);
  built_ = std::move(sample);
  built_all_ = gathered;
  ++rebuilds_;
  timing_.rebuild += now_s() - t;
}

void CoupledDrying::finish_start(const ParticleSet& gathered) {
  current_ = gathered;
  double rmin = HUGE_VAL;
  for (double r : gathered.radius) rmin = std::min(rmin, r);
  rebuild_tolerance_m_ = opt_.rebuild_displacement * rmin;
  initial_bulk_ = packing_mechanics(initial_, dem_par_.material.youngs_Pa, dem_par_.material.poisson).bulk_volume_m3;
}

void CoupledDrying::set_up() {
  dem_.set_forces(ForceField{});
  const ParticleSet before = dem_.gather();
  double ke = 0;
  bool capped = false;
  EventInProgress relaxation;
  const bool two_way = opt_.two_way;
  opt_.two_way = false;  // no network yet: nothing to rebuild
  relax(relaxation, ke, capped, false);
  opt_.two_way = two_way;
  const ParticleSet after = dem_.gather();
  dem_.on_root([&] {
    if (after.size() < 4) throw Error(fmt::format("the DEM holds {} particles: a pore network needs at least 4", after.size()));
    set_up_displacement_ = largest_displacement(before, after);
    if (capped)
      spdlog::warn("the start did not come to rest within relax_max_steps = {} (kinetic energy {:.3g} J, threshold "
                   "{:.3g} J)",
                   opt_.relax_max_steps, ke, ke_threshold_);
    initial_ = after;
    // one-way: the network of the packing as given (identical for every rank count; the
    // relaxation above moves it by round-off where it was at rest), two-way: of the relaxed one
    build(opt_.two_way ? after : before);
    initial_mass_ = dry_->initial_liquid_mass();
    finish_start(after);
  });
}

void CoupledDrying::resume(const CouplingState& st) {
  const ParticleSet now = dem_.gather();
  dem_.on_root([&] {
    initial_ = st.initial;
    if (st.boundary_layer_cell_size_m > 0) dry_opt_.boundary_layer_cell_size_m = st.boundary_layer_cell_size_m;
    EliminationOrder order = st.network_order;
    order.saved = true;
    build(st.network_particles, order.pore_rank.empty() ? nullptr : &order);
    dry_->restore(st.drying);
    event_ = st.event + 1;
    jumps_ = st.jumps;
    rebuilds_ = st.rebuilds;
    initial_mass_ = st.initial_mass_kg;
    expelled_kg_ = st.expelled_kg;
    finish_start(now);
    initial_bulk_ = st.initial_bulk_volume_m3;
    in_event_ = st.in_event;
    if (in_event_.active) {
      const auto& p = in_event_;
      if (p.start.id != now.id)
        throw Error("the checkpoint's particles at the start of the event in progress are not the DEM's");
      if (p.n_jumps != jumps_ || p.relax_steps < 0 || p.relax_steps > opt_.relax_max_steps || p.quiet_checks < 0 ||
          p.quiet_checks > 1 || p.rebuilds < 0 || p.rebuilds > opt_.max_rebuilds_per_event)
        throw Error(fmt::format("the checkpoint's event in progress does not fit the run (its jumps {} against {}, "
                                "relaxation steps {}, quiet checks {}, rebuilds {})",
                                p.n_jumps, jumps_, p.relax_steps, p.quiet_checks, p.rebuilds));
      current_ = p.start;  // the event's largest displacement counts from its start
      stop_reason_ = p.stop_reason;  // as its jumps left it (the rebuilds since change the saturation)
    }
  });
  event_ = dem_.broadcast(event_);
  // (an event in progress continues its relaxation: every rank must know it)
  in_event_.active = dem_.broadcast(in_event_.active ? 1 : 0) != 0;
  apply_forces(0);  // what acted at the checkpoint (fully ramped in): the next change ramps from there
}

double CoupledDrying::liquid_mass_balance_error() const {
  if (!(initial_mass_ > 0)) return 0.0;
  return std::abs(initial_mass_ - dry_->liquid_mass() - dry_->evaporated_mass() - expelled_kg_) / initial_mass_;
}

CouplingState CoupledDrying::state() const {
  CouplingState s;
  s.event = event_ - 1;
  s.jumps = jumps_;
  s.rebuilds = rebuilds_;
  s.initial_mass_kg = initial_mass_;
  s.expelled_kg = expelled_kg_;
  s.initial_bulk_volume_m3 = initial_bulk_;
  // every particle the network was cut from: build() cuts the same sample again (the cut set
  // would be cut once more, at its own lower surface)
  s.network_particles = built_all_;
  s.boundary_layer_cell_size_m = dry_opt_.boundary_layer_cell_size_m;
  s.initial = initial_;
  s.drying = dry_->state();
  s.network_order = dry_->elimination_order();
  s.in_event = in_event_;  // active only when a stop cut the event short (or a resume brought it back)
  return s;
}

void CoupledDrying::start_event() {
  dem_.on_root([&] {
    const double t = now_s();
    JumpRecord jr;
    for (int k = 0; k < opt_.jumps_per_event && dry_->step(jr); ++k) ++jumps_;
    timing_.drying += now_s() - t;
    check_stop_conditions();
  });
  apply_forces(opt_.force_ramp_steps);
  in_event_ = EventInProgress{};
  in_event_.active = true;
  dem_.on_root([&] {
    auto& p = in_event_;
    p.time_s = dry_->time();
    p.saturation = dry_->saturation();
    p.n_jumps = jumps_;
    p.n_clusters = dry_->n_clusters();
    Vec3 total{0, 0, 0};
    for (const auto& v : forces_.particle) {
      p.max_force_N = std::max(p.max_force_N, std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
      for (int d = 0; d < 3; ++d) total[d] += v[d];
    }
    for (const auto& v : forces_.wall)
      for (int d = 0; d < 3; ++d) total[d] += v[d];
    p.net_force_N = std::sqrt(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]);
    p.capillary_pressure_Pa = largest_body(*dry_).capillary_pressure_Pa;
    p.start = current_;
    p.stop_reason = stop_reason_;
  });
}

bool CoupledDrying::advance(EventRecord& rec) {
  if (!in_event_.active) start_event();  // (a resumed event in progress has had its jumps and forces)
  double ke = 0;
  bool capped = false;
  if (!relax(in_event_, ke, capped, true)) {
    dem_.on_root([&] { stop_reason_ = "interrupted"; });  // also over a drying that ended in this event
    return false;
  }
  dem_.on_root([&] {
    const auto& p = in_event_;
    rec = EventRecord{};
    rec.event = event_;
    rec.time_s = p.time_s;
    rec.saturation = p.saturation;
    rec.n_jumps = p.n_jumps;
    rec.n_clusters = p.n_clusters;
    rec.max_force_N = p.max_force_N;
    rec.net_force_N = p.net_force_N;
    rec.capillary_pressure_Pa = p.capillary_pressure_Pa;
  });
  const long steps = in_event_.relax_steps;
  const std::int64_t rebuilds = in_event_.rebuilds;
  in_event_.active = false;
  const double t = now_s();
  ParticleSet now = dem_.gather();
  timing_.gather += now_s() - t;
  dem_.on_root([&] {
    rec.relax_steps = steps;
    rec.relax_capped = capped;
    rec.kinetic_energy_J = ke;
    rec.rebuilds_in_event = rebuilds;
    rec.dem_step = dem_.timestep();
    rec.max_displacement_m = largest_displacement(current_, now);
    rec.displacement_since_build_m = largest_displacement(built_all_, now);
    current_ = now;
    rec.mechanics = packing_mechanics(now, dem_par_.material.youngs_Pa, dem_par_.material.poisson);
    rec.volumetric_strain = initial_bulk_ > 0 ? rec.mechanics.bulk_volume_m3 / initial_bulk_ - 1.0 : 0.0;
    if (!opt_.two_way && rec.displacement_since_build_m > rebuild_tolerance_m_ && !warned_one_way_) {
      warned_one_way_ = true;
      spdlog::warn("one-way coupling: a particle has moved {:.3g} m ({:.3g} of the smallest radius) since the network "
                   "was built; its forces are no longer those of the particles' positions (mode = \"two-way\" "
                   "rebuilds the network)",
                   rec.displacement_since_build_m,
                   rec.displacement_since_build_m / rebuild_tolerance_m_ * opt_.rebuild_displacement);
    }
    rec.n_rebuilds = rebuilds_;
    const LargestBody body = largest_body(*dry_);
    rec.capillary_pressure_end_Pa = body.capillary_pressure_Pa;
    rec.largest_body_liquid_share = body.liquid_share;
    rec.wet_top_share = wet_top_share(*net_, dry_->liquid_volume());
    rec.n_pores = static_cast<std::int64_t>(net_->n_pores());
    rec.expelled_kg = expelled_kg_;
    rec.evaporated_kg = dry_->evaporated_mass();
    rec.mass_balance_error = liquid_mass_balance_error();
  });
  const bool stop = dem_.broadcast(stop_reason_.empty() ? 0 : 1) != 0;
  ++event_;
  return !stop;
}

}  // namespace poredry
