#pragma once
// Coupled drying: the drying's capillary forces acting on a DEM packing, event by event
// (docs/theory.md §8). The event loop is written against DemBackend, which the LIGGGHTS
// adapter (poredry/liggghts.hpp) implements and the tests replace by a double; nothing here
// names LIGGGHTS.
//
// One event: advance the drying by jumps_per_event Haines jumps, compute the capillary
// forces on the packing the network was built from, hand them to the DEM, relax the DEM
// quasi-statically (chunks of steps until the kinetic energy is below a threshold), gather
// the positions and, in two-way coupling, rebuild the network when a particle has moved
// more than a tolerance since the last build, carrying the liquid over.
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "poredry/drying.hpp"
#include "poredry/forces.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry {

// External forces by particle id, as handed to the DEM.
struct ForceField {
  std::vector<std::int64_t> ids;
  std::vector<Vec3> force;  // N
  // With reference positions, a particle's force acts only while it stays within valid_radius
  // of its reference (a force computed for one geometry does not follow a particle that has
  // left it); without, wherever it goes.
  std::vector<Vec3> reference;
  double valid_radius = 0;
  // The change from the forces acting now to these is spread linearly over this many steps
  // (a sudden change of a stiff packing's load would launch particles: quasi-static loading).
  long ramp_steps = 0;
};

// What the event loop needs of a DEM code. Every call is collective (all ranks call it in
// the same order); rank 0 holds the gathered particles and passes the forces.
class DemBackend {
 public:
  virtual ~DemBackend() = default;
  virtual bool is_root() const = 0;
  // Runs f on rank 0; an exception there is raised on every rank with the same message.
  virtual void on_root(const std::function<void()>& f) = 0;
  // Rank 0's value on every rank.
  virtual std::int64_t broadcast(std::int64_t value) = 0;
  // All particles on rank 0, sorted by id, with the simulation box; empty elsewhere.
  virtual ParticleSet gather() = 0;
  // Rank 0's forces (see ForceField); they act during the following runs.
  virtual void set_forces(const ForceField& field) = 0;
  virtual void run(long steps) = 0;
  // Translational kinetic energy of all particles, J, on every rank (a rattler may spin
  // forever: fix viscous damps no rotation, and the packing's threshold is translational).
  virtual double kinetic_energy() = 0;
  virtual long timestep() const = 0;
};

// How `poredry couple` interleaves drying and DEM ([coupling] in the config).
struct CouplingOptions {
  std::string fix_id = "capillary";  // the script's `fix ID all external pf/callback 1 1`
  bool two_way = true;               // mode = "two-way" (default) or "one-way" (the paper)
  int jumps_per_event = 10;          // Haines jumps between force updates
  // quasi-static relaxation of every event: chunks of relax_chunk_steps until the kinetic
  // energy is below relax_kinetic_energy_J (0: the packing's threshold, the script's
  // variable ke_threshold), at most relax_max_steps (a cap that is reported when hit)
  long relax_chunk_steps = 200;
  long relax_max_steps = 200000;
  double relax_kinetic_energy_J = 0.0;
  // two-way: rebuild the network when a particle that carries a capillary force has moved
  // more than this fraction of the smallest radius since the last build
  double rebuild_displacement = 0.05;
  // one-way: a particle's force stops acting once it is this many smallest radii from where
  // the network was built (its menisci are not where they were); 0: wherever it goes
  double one_way_force_range = 2.0;
  // every change of the forces (a drying event, a rebuild) is ramped in over this many steps
  long force_ramp_steps = 400;
  // two-way: the ramp of the change a rebuild makes (the same menisci on a geometry moved by
  // a rebuild tolerance: a small change); < 0: force_ramp_steps
  long rebuild_ramp_steps = -1;
  // two-way: at most this many rebuilds during one event's relaxation; then the forces stay
  // as they are until the packing is at rest (a rattler whose cell flips back and forth as it
  // moves would otherwise keep the relaxation going). A force always stops acting on a particle
  // that has moved ten rebuild tolerances from where it was computed.
  long max_rebuilds_per_event = 100;
  int output_every = 1;              // save every K-th event
  double end_saturation = 0.0;       // stop when the saturation falls to this
  double end_time_s = 0.0;           // stop after this drying time (0: no limit)
  long max_events = 0;               // stop after this many events (0: no limit)
  long checkpoint_every = 0;         // events between checkpoints for --resume (0: only on Ctrl-C)
};

// The mechanical state of a packing on a box whose sides and bottom are walls and whose top
// is free: what the shrinkage curve plots.
struct PackingMechanics {
  double height_m = 0;             // 99th percentile of the particle tops z + r, above the bottom
  double bulk_volume_m3 = 0;       // height x the box's horizontal section
  double coordination = 0;         // particle-particle contacts per particle
  double mean_contact_force_N = 0; // Hertz normal force of the overlaps, mean over contacts
};
// youngs_Pa, poisson: the DEM's contact parameters (E* = E / (2 (1 - nu^2)) for equal materials).
PackingMechanics packing_mechanics(const ParticleSet& ps, double youngs_Pa, double poisson);

// The largest distance a particle moved between two gathers of the same particles (only
// those flagged in `only`, if given); throws if the particles are not the same.
double largest_displacement(const ParticleSet& a, const ParticleSet& b,
                            const std::vector<std::uint8_t>* only = nullptr);

// The sample a coupled network is built on is network_sample()'s with SampleTop::surface:
// the coupled run has no lid, and its top follows the aggregate as it shrinks.

// Liquid carried from one network to a rebuilt one (two-way coupling). A pore whose key (its
// vertices) persists keeps its state; a new pore takes the state of the old pore that contains
// its centre. Every liquid body (old and new clusters linked through these sources) keeps its
// liquid volume to round-off: a deficit is drained from its pores in the order they would
// invade (lowest entry pressure to gas first), an excess fills the gas pores next to it
// (narrowest throat first) and, when there is none (a saturated body pressed by the shrinking
// packing), leaves through the open top (expelled).
struct LiquidTransfer {
  std::vector<double> liquid;     // per new pore, m^3
  double expelled_m3 = 0;         // liquid pressed out of the sample
  std::int64_t kept = 0;          // new pores whose key was an old pore's
  std::int64_t located = 0;       // new pores that took the state of the old pore around their centre
  std::vector<std::int64_t> source;  // per new pore: the old pore it took its state from (-1: none)
  std::int64_t bodies = 0;        // liquid bodies balanced
  double max_body_error = 0;      // largest |old - new - expelled| / old over the bodies
};
// old_locator, new_locator: the networks' own (build_network's), or null to make them here
LiquidTransfer transfer_liquid(const Network& old_net, const ParticleSet& old_particles,
                               const std::vector<double>& old_liquid, const Network& new_net,
                               const ParticleSet& new_particles, const PoreLocator* old_locator = nullptr,
                               const PoreLocator* new_locator = nullptr);

// What the drying on a rebuilt network continues from: the old drying's clock, evaporated mass
// and far-field estimate, the transferred liquid (a pore is wet where it holds some), its gas
// region solved afresh before the next jump. `rebuilt`: a drying on the new network.
DryingState carried_drying_state(const Drying& old, const Drying& rebuilt, const LiquidTransfer& tr);
// The old vapour factor's order for the new network (no nested dissection): each new pore at
// the rank of the old pore it took its state from. Empty when the old drying has none.
EliminationOrder carried_order(const Drying& old, const LiquidTransfer& tr);

// One coupling event as recorded in coupling.csv.
struct EventRecord {
  std::int64_t event = 0, dem_step = 0, n_jumps = 0, n_clusters = 0;
  double time_s = 0, saturation = 0;
  double max_force_N = 0, net_force_N = 0;
  // P_c of the largest liquid body (by liquid volume; with gravity its volume-weighted mean),
  // Pa: after the event's jumps (the load its relaxation starts under) and at its end, on the
  // network its rebuilds left (the load it came to rest under); 0 when no liquid is left
  double capillary_pressure_Pa = 0, capillary_pressure_end_Pa = 0;
  double largest_body_liquid_share = 0;  // of the sample's liquid, at the event's end
  double wet_top_share = 0;  // of the open top's void area, over wet pores, at the event's end
  long relax_steps = 0;             // DEM steps of this event's relaxation
  bool relax_capped = false;        // relax_max_steps hit before the kinetic energy fell
  double kinetic_energy_J = 0;      // at the end of the relaxation
  double max_displacement_m = 0;    // largest particle displacement during the event
  double displacement_since_build_m = 0;
  std::int64_t rebuilds_in_event = 0;  // network rebuilds during this event's relaxation
  std::int64_t n_rebuilds = 0, n_pores = 0;
  PackingMechanics mechanics;
  double volumetric_strain = 0;     // bulk volume / initial bulk volume - 1
  double expelled_kg = 0;           // liquid pressed out of the sample so far
  double evaporated_kg = 0;         // so far
  double mass_balance_error = 0;    // |initial - liquid - evaporated - expelled| / initial
};

// An event stopped inside its relaxation (a stop asked for while the DEM relaxed): where the
// relaxation stood, and what the event's record took at its start (the drying's jumps and the
// forces they gave). The relaxation stops only once the last change of the forces has been
// ramped in, so the forces acting then are those of the current network and drying state.
struct EventInProgress {
  bool active = false;
  long relax_steps = 0;         // DEM steps of the relaxation so far
  int quiet_checks = 0;         // chunks in a row at rest under the full forces so far (0 or 1)
  std::int64_t rebuilds = 0;    // network rebuilds of the relaxation so far
  std::int64_t n_jumps = 0, n_clusters = 0;
  double time_s = 0, saturation = 0, max_force_N = 0, net_force_N = 0, capillary_pressure_Pa = 0;
  ParticleSet start;            // the particles at the event's start (its largest displacement)
  std::string stop_reason;      // the run's end its jumps reached (empty: none; the event's last)
};

// What a coupled run needs to continue (rank 0): the drying state on the current network and
// the particles that network was built from, plus the run's own counters.
struct CouplingState {
  std::int64_t event = -1, jumps = 0, rebuilds = 0;  // event: the last event done
  double initial_mass_kg = 0, expelled_kg = 0, initial_bulk_volume_m3 = 0;
  ParticleSet network_particles;  // every particle the current network's sample was cut from
  ParticleSet initial;            // the packing at the start (displacements, strain)
  DryingState drying;
  EventInProgress in_event;       // active: event + 1 was stopped inside its relaxation
  // the vapour factor's order on the current network (empty: found afresh on resume, with
  // another round-off: an order carried over rebuilds is not the one an analysis finds)
  EliminationOrder network_order;
  // the boundary-layer grid's cell size of the whole run (from its first network when the
  // config leaves it to poredry; 0: not known, take it from the network built)
  double boundary_layer_cell_size_m = 0;
};

// What the loop needs to know of the DEM's material and relaxation.
struct DemParameters {
  DemMaterial material;  // contact model (for the mean contact force)
  double kinetic_energy_threshold_J = 0;  // quasi-static: an event's relaxation ends below this
};

// The dry comparison of a coupled run, an oedometer: the same packing between the same side
// walls and bottom, loaded on its upper surface by a pressure (top_pressure_forces) instead
// of capillary forces. Terzaghi/Bishop: while the liquid is one body at -P_c with its menisci
// at the open top, the skeleton carries what a top pressure P_c would give it. Each stage
// ramps the pressure from the last stage's over ramp_steps and relaxes the DEM as a coupled
// event does (chunks until the kinetic energy is below the threshold twice in a row), the
// membrane following the surface chunk by chunk.
struct TopLoadOptions {
  long relax_chunk_steps = 200;
  long relax_max_steps = 200000;
  double relax_kinetic_energy_J = 0.0;  // 0: the packing's threshold
  long ramp_steps = 400;
  double cell_m = 0.0;    // the membrane's cells; 0: a quarter of the smallest radius
  double probe_m = -1.0;  // the membrane's probe (top_pressure_forces); < 0: the mean radius
};
struct TopLoadRecord {
  std::int64_t stage = 0, dem_step = 0;
  double pressure_Pa = 0;
  long relax_steps = 0;
  bool relax_capped = false;
  double kinetic_energy_J = 0;
  double loaded_area_fraction = 0;  // of the box section, at the end of the stage
  double max_displacement_m = 0;    // during the stage
  PackingMechanics mechanics;
  double volumetric_strain = 0;     // bulk volume / the unloaded start's - 1
};
class TopLoad {
 public:
  TopLoad(DemBackend& dem, const TopLoadOptions& opt, const DemParameters& dem_parameters);
  // Relaxes the packing without load: the reference of the strains, as CoupledDrying::set_up.
  void set_up();
  TopLoadRecord apply(double pressure_Pa);  // one stage (collective; the record on rank 0)
  double relax_threshold_J() const { return ke_threshold_; }
  double set_up_displacement_m() const { return set_up_displacement_; }
  const ParticleSet& particles() const { return current_; }  // rank 0

 private:
  DemBackend& dem_;
  TopLoadOptions opt_;
  DemParameters par_;
  double ke_threshold_ = 0, cell_m_ = 0, probe_m_ = 0, pressure_ = 0, initial_bulk_ = 0, set_up_displacement_ = 0;
  std::int64_t stage_ = 0;
  ParticleSet current_;
  // collective: forces of `pressure` on the surface now, reached linearly over `steps`
  double load(double pressure, long steps);
  long relax(double from, double to, double& ke, bool& capped, double& loaded);
};

class CoupledDrying {
 public:
  // network: how pore networks are built; drying: the drying options. Collective.
  CoupledDrying(DemBackend& dem, const CouplingOptions& opt, const NetworkOptions& network,
                const DryingOptions& drying, const DemParameters& dem_parameters);
  ~CoupledDrying();
  CoupledDrying(const CoupledDrying&) = delete;
  CoupledDrying& operator=(const CoupledDrying&) = delete;

  // A fresh run: relax the DEM with no capillary force (the start must be an equilibrium of
  // the configuration simulated), then build the first network. Collective.
  void set_up();
  // A resumed run: the DEM is already at the checkpointed state. Collective.
  void resume(const CouplingState& state);
  // One event; false once the run should stop (stop_reason says why). Collective; the record
  // is filled on rank 0.
  bool advance(EventRecord& rec);
  // Ends the run after the event just advanced (rank 0; e.g. on Ctrl-C), unless it has ended
  // already.
  void stop_now(const std::string& reason) {
    if (stop_reason_.empty()) stop_reason_ = reason;
  }
  // Asked on rank 0 after every chunk of an event's relaxation (set on every rank): once it has
  // said true, the relaxation stops as soon as the forces' last change is ramped in (at most
  // force_ramp_steps later), advance() returns false with stop_reason "interrupted" and without
  // a record, and state() holds the event in progress, which resume() continues. Without it,
  // a stop waits for the end of the event (minutes of DEM in a large packing).
  void set_stop_request(std::function<bool()> asked) { stop_asked_ = std::move(asked); }
  bool event_interrupted() const { return in_event_.active; }  // on every rank
  const std::string& stop_reason() const { return stop_reason_; }  // rank 0
  std::int64_t events_done() const { return event_; }  // on every rank

  // rank 0 only
  CouplingState state() const;
  const Network& network() const { return *net_; }
  const Drying& drying() const { return *dry_; }
  const ParticleSet& particles() const { return current_; }        // positions after the last event
  const ParticleSet& network_particles() const { return built_; }  // positions of the last build
  const CapillaryForces& forces() const { return forces_; }        // the last event's forces
  double relax_threshold_J() const { return ke_threshold_; }
  double set_up_displacement_m() const { return set_up_displacement_; }
  double liquid_mass_balance_error() const;
  double initial_liquid_mass_kg() const { return initial_mass_; }
  double expelled_kg() const { return expelled_kg_; }
  double evaporated_kg() const { return dry_->evaporated_mass(); }
  std::int64_t rebuilds() const { return rebuilds_; }
  std::int64_t jumps() const { return jumps_; }
  // seconds spent per phase (rank 0's clock)
  struct Timing {
    double drying = 0, forces = 0, dem = 0, gather = 0, rebuild = 0;
  };
  const Timing& timing() const { return timing_; }

 private:
  DemBackend& dem_;
  CouplingOptions opt_;
  NetworkOptions net_opt_;
  DryingOptions dry_opt_;
  DemParameters dem_par_;
  double ke_threshold_ = 0;
  std::unique_ptr<Network> net_;
  std::unique_ptr<PoreLocator> locator_;  // two-way: net_'s triangulation, for the next rebuild's transfer
  std::unique_ptr<Drying> dry_;
  std::unique_ptr<CapillaryForceModel> force_model_;
  CapillaryForces forces_;
  ParticleSet initial_, built_, built_all_, current_;  // built_: the network's particles
  std::int64_t event_ = 0, jumps_ = 0, rebuilds_ = 0;
  double initial_mass_ = 0, expelled_kg_ = 0, initial_bulk_ = 0;
  double rebuild_tolerance_m_ = 0, set_up_displacement_ = 0;
  long ramp_left_ = 0;  // steps until the last change of the forces is complete
  std::vector<std::uint8_t> forced_;  // per particle of built_all_: carries a capillary force
  bool warned_one_way_ = false;
  std::string stop_reason_;
  std::function<bool()> stop_asked_;
  bool stop_seen_ = false;
  // the event being relaxed (rank 0's record fields); active outside advance() only when a
  // stop cut it short or a resume brought it back
  EventInProgress in_event_;
  Timing timing_;

  // rank 0: network, drying and force model from scratch (order: the vapour factor's, or null)
  void build(const ParticleSet& gathered, const EliminationOrder* order = nullptr);
  void rebuild(const ParticleSet& gathered);  // rank 0: a new network with the liquid carried over
  // Quasi-static relaxation (collective). Two-way: the positions are checked after every
  // chunk, and when a particle has moved more than the tolerance since the last build the
  // network is rebuilt and the forces recomputed on it before the relaxation goes on, so that
  // no force outlives the geometry it was computed on.
  // Counts into `progress` (steps, quiet checks, rebuilds), so that a relaxation stopped by
  // a stop request (returns false) continues where it stood. The set-up's relaxation is not
  // stoppable (there is no network to checkpoint yet).
  bool relax(EventInProgress& progress, double& ke, bool& capped, bool stoppable);
  bool stop_requested();  // collective: a stop was asked for during this run
  void check_stop_conditions();  // rank 0: the drying's and the run's own ends, after the jumps
  void start_event();  // collective: the event's jumps, its forces, the record fields they give
  // collective: the forces of the current state on the current network, ramped in over ramp_steps
  void apply_forces(long ramp_steps);
  void finish_start(const ParticleSet& gathered);  // rank 0: tolerances and references
};

}  // namespace poredry
