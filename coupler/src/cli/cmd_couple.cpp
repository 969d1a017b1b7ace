// `poredry couple`: the drying's capillary forces fed into a running LIGGGHTS simulation.
#include <cctype>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/coupling.hpp"
#include "poredry/liggghts.hpp"
#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/files.hpp"
#include "poredry/forces.hpp"
#include "poredry/io.hpp"
#include "poredry/network.hpp"

namespace poredry::cli {
namespace {

struct CoupleArgs {
  std::string script, config, out = "couple";
  std::vector<std::string> vars;  // NAME VALUE pairs
  bool quiet = false, liggghts_screen = false, resume = false;
};

const char* kCsvHeader =
    "event,dem_step,time_s,saturation,n_jumps,n_clusters,max_force_N,net_force_N,relax_steps,relax_capped,"
    "kinetic_energy_J,max_displacement_m,displacement_since_build_m,rebuilds_in_event,n_rebuilds,n_pores,height_m,"
    "bulk_volume_m3,volumetric_strain,coordination,mean_contact_force_N,evaporated_kg,expelled_kg,mass_balance_error,"
    "capillary_pressure_Pa,capillary_pressure_end_Pa,largest_body_liquid_share,wet_top_share\n";

void write_row(CheckedFile& csv, const EventRecord& r) {
  const auto& m = r.mechanics;
  csv.write(fmt::format("{},{},{:.17g},{:.17g},{},{},{:.9g},{:.3g},{},{},{:.6g},{:.9g},{:.9g},{},{},{},{:.12g},{:.12g},"
                        "{:.9g},{:.6g},{:.6g},{:.9g},{:.9g},{:.3g},{:.9g},{:.9g},{:.9g},{:.9g}\n",
                        r.event, r.dem_step, r.time_s, r.saturation, r.n_jumps, r.n_clusters, r.max_force_N,
                        r.net_force_N, r.relax_steps, r.relax_capped ? 1 : 0, r.kinetic_energy_J, r.max_displacement_m,
                        r.displacement_since_build_m, r.rebuilds_in_event, r.n_rebuilds, r.n_pores, m.height_m,
                        m.bulk_volume_m3, r.volumetric_strain, m.coordination, m.mean_contact_force_N, r.evaporated_kg,
                        r.expelled_kg, r.mass_balance_error, r.capillary_pressure_Pa, r.capillary_pressure_end_Pa,
                        r.largest_body_liquid_share, r.wet_top_share));
  csv.flush();  // a run that stops keeps every event it finished
}

// A coupled run's state and its checkpoint file's record, one field for one field.
io::DryingCheckpoint checkpoint(const CouplingState& st) {
  io::DryingCheckpoint ck;
  ck.step = st.jumps;
  ck.state = st.drying;
  ck.event = st.event;
  ck.rebuilds = st.rebuilds;
  ck.expelled_kg = st.expelled_kg;
  ck.initial_mass_kg = st.initial_mass_kg;
  ck.initial_bulk_volume_m3 = st.initial_bulk_volume_m3;
  ck.initial = st.initial;
  ck.network_particles = st.network_particles;
  ck.network_order = st.network_order;
  const EventInProgress& e = st.in_event;
  ck.in_event = {e.active, e.relax_steps, e.quiet_checks, e.rebuilds, e.n_jumps, e.n_clusters, e.time_s,
                 e.saturation, e.max_force_N, e.net_force_N, e.capillary_pressure_Pa, e.start, e.stop_reason};
  return ck;
}
CouplingState coupling_state(const io::DryingCheckpoint& ck) {
  CouplingState st;
  st.jumps = ck.step;
  st.drying = ck.state;
  st.event = ck.event;
  st.rebuilds = ck.rebuilds;
  st.expelled_kg = ck.expelled_kg;
  st.initial_mass_kg = ck.initial_mass_kg;
  st.initial_bulk_volume_m3 = ck.initial_bulk_volume_m3;
  st.initial = ck.initial;
  st.network_particles = ck.network_particles;
  st.network_order = ck.network_order;
  const auto& e = ck.in_event;
  st.in_event = {e.active, e.relax_steps, static_cast<int>(e.quiet_checks), e.rebuilds, e.n_jumps, e.n_clusters,
                 e.time_s, e.saturation, e.max_force_N, e.net_force_N, e.capillary_pressure_Pa, e.start, e.stop_reason};
  // recorded with the options (the value every network of the run used)
  const auto options = nlohmann::json::parse(ck.options_json, nullptr, false);
  if (options.is_object() && options.contains("boundary_layer_cell_size_m") &&
      options["boundary_layer_cell_size_m"].is_number())
    st.boundary_layer_cell_size_m = options["boundary_layer_cell_size_m"].get<double>();
  return st;
}

// LIGGGHTS reads a restart blindly (a truncated one makes every rank spin): each is compared
// with the fingerprint recorded when poredry wrote it.
void check_restart(const std::string& restart, const std::string& recorded, const std::string& where) {
  if (recorded.empty()) return;
  if (file_fingerprint(restart) != recorded)
    throw Error(fmt::format("{}: its content is not the one {} recorded (truncated, damaged or replaced): "
                            "pack again, or resume from a checkpoint of this run",
                            restart, where));
}

// Rank 0's checks of the inputs and the output folder before LIGGGHTS starts; returns the
// checkpoint to resume from (read before LIGGGHTS reads the restart it names).
io::DryingCheckpoint prepare_output(const CoupleArgs& a, std::unique_ptr<OutputFolder>& folder) {
  const std::string ckpt_h5 = a.out + "/checkpoint.h5", ckpt_restart = a.out + "/checkpoint.restart";
  std::vector<std::string> inputs{a.script, a.config};
  for (std::size_t i = 1; i < a.vars.size(); i += 2) inputs.push_back(a.vars[i]);  // e.g. the pack folder
  require_regular_file(a.script, "LIGGGHTS input script");
  folder = std::make_unique<OutputFolder>(a.out, inputs);
  std::error_code ec;
  for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
    if (a.vars[i] == "pack" && !a.resume) {
      const std::string summary = a.vars[i + 1] + "/summary.json", restart = a.vars[i + 1] + "/packing.restart";
      // without the fingerprint the pack recorded, a truncated restart cannot be told from a
      // whole one before LIGGGHTS reads it, and then every rank spins
      std::string recorded;
      if (std::filesystem::is_regular_file(summary)) {
        std::ifstream in(summary);
        const auto j = nlohmann::json::parse(in, nullptr, false);
        if (!j.is_discarded() && j.is_object() && j.contains("restart_fingerprint") &&
            j["restart_fingerprint"].is_string())
          recorded = j["restart_fingerprint"].get<std::string>();
      }
      if (recorded.empty() && std::filesystem::exists(restart))
        throw Error(fmt::format("{}: no restart_fingerprint in {} (missing or not poredry's): the restart cannot be "
                                "checked before LIGGGHTS reads it; make the packing with `poredry pack --out {}`",
                                restart, summary, a.vars[i + 1]));
      check_restart(restart, recorded, summary);
    }
  io::DryingCheckpoint ck;
  if (a.resume) {
    for (const auto& f : {ckpt_h5, ckpt_restart})
      if (!std::filesystem::is_regular_file(f))
        throw Error(fmt::format("{}: no checkpoint to resume from (set [coupling] checkpoint_every, or stop a "
                                "run with Ctrl-C)",
                                f));
    ck = io::read_checkpoint_h5(ckpt_h5);
    if (ck.event < 0) throw Error(fmt::format("{}: a checkpoint of `poredry dry`, not of a coupled run", ckpt_h5));
    check_restart(ckpt_restart, ck.dem_restart_fingerprint, ckpt_h5);
  } else {  // the events and checkpoint of an earlier run in this folder are not ours
    for (const auto& f : {a.out + "/events.h5", ckpt_h5, ckpt_restart}) std::filesystem::remove(f, ec);
  }
  std::filesystem::create_directories(a.out + "/vtk", ec);
  if (ec) throw Error(fmt::format("{}/vtk: cannot create the folder: {}", a.out, ec.message()));
  return ck;
}

// What summary.json records of the options and a resume must match.
nlohmann::json couple_options(const RunConfig& cfg, const CoupledDrying& run) {
  const CouplingOptions& co = cfg.coupling;
  nlohmann::json options = drying_options_json(cfg, run.drying().options());
  options["coupling"] = co.two_way ? "two-way" : "one-way";
  options["jumps_per_event"] = co.jumps_per_event;
  options["relax_chunk_steps"] = co.relax_chunk_steps;
  options["relax_max_steps"] = co.relax_max_steps;
  options["relax_kinetic_energy_J"] = run.relax_threshold_J();
  options["rebuild_displacement"] = co.rebuild_displacement;
  options["force_ramp_steps"] = co.force_ramp_steps;
  options["max_rebuilds_per_event"] = co.max_rebuilds_per_event;
  if (co.two_way) options["rebuild_ramp_steps"] = co.rebuild_ramp_steps >= 0 ? co.rebuild_ramp_steps : co.force_ramp_steps;
  if (!co.two_way) options["one_way_force_range"] = co.one_way_force_range;
  options["output_every"] = co.output_every;
  return options;
}

// Rank 0's record of the events: coupling.csv row by row, and every output_every events the
// state and forces (events.h5) and the particles (vtk/).
class EventOutput {
 public:
  EventOutput(const std::string& out, const CoupledDrying& run) : out_(out), run_(run) {}
  void open(bool resume, std::int64_t last_event) {
    csv_ = std::make_unique<CheckedFile>(out_ + "/coupling.csv.tmp.new");
    csv_->write(kCsvHeader);
    if (resume) keep_rows_until(out_ + "/coupling.csv", last_event, csv_->get());
    csv_->flush();
    csv_->rename(out_ + "/coupling.csv.tmp");
  }
  void record(const EventRecord& rec, bool keep_state) {
    write_row(*csv_, rec);
    if (!keep_state) return;
    // the event's forces, and the state after it on the current network (after a rebuild,
    // the liquid carried over to the new one) with the positions that network was built from
    const Drying& d = run_.drying();
    const ParticleSet& ps = run_.network_particles();
    const CapillaryForces& f = run_.forces();
    pending_.push_back({rec.event, rec.time_s, rec.saturation, d.liquid_volume(), d.cluster_labels(), {}, ps.id,
                        f.particle, {f.wall.begin(), f.wall.end()}, ps.centre, ps.radius, d.pore_temperatures()});
    save();  // on disk as they come: a run that stops keeps what it saved
    // every particle where the event left it, with its force (none outside the network)
    std::map<std::int64_t, Vec3> by_id;
    for (std::size_t i = 0; i < ps.size(); ++i) by_id[ps.id[i]] = f.particle[i];
    std::vector<Vec3> per_particle;
    for (auto id : run_.particles().id) per_particle.push_back(by_id.count(id) ? by_id[id] : Vec3{0, 0, 0});
    io::write_particles_vtk(fmt::format("{}/vtk/particles_{:06d}.vtp", out_, rec.event), run_.particles(),
                            &per_particle);
    io::write_vtk_series(out_ + "/vtk", "particles");  // one ParaView time series of the events
  }
  void save() {  // the events since the last save, added to the file
    io::append_snapshots_h5(out_ + "/events.h5", pending_);
    pending_.clear();
  }
  void close() {
    csv_->close();
    rename_file(out_ + "/coupling.csv.tmp", out_ + "/coupling.csv");
    save();
  }

 private:
  std::string out_;
  const CoupledDrying& run_;
  std::unique_ptr<CheckedFile> csv_;
  std::vector<io::DryingSnapshot> pending_;
};

// The pace counts from the first event of this process and from its saturation then: a resumed
// run has read its checkpoint and relaxed before, and has dried only part of the sample.
void report_event(const EventRecord& rec, double wall, double loop_start, double start_saturation) {
  // time left, from the liquid left at the mean pace so far (the events slow down late)
  const double done = start_saturation - rec.saturation;
  const std::string left =
      done > 0.01 ? fmt::format("{:.0f} s", (wall - loop_start) * rec.saturation / done) : "?";
  spdlog::info("event {} saturation {:.4f} drying time {:.4g} s, {} clusters, max force {:.3g} N; DEM {} steps{}, "
               "moved {:.3g} m, strain {:.3g}, {} rebuilds; wall {:.1f} s, about {} left",
               rec.event, rec.saturation, rec.time_s, rec.n_clusters, rec.max_force_N, rec.relax_steps,
               rec.relax_capped ? " (CAP)" : "", rec.max_displacement_m, rec.volumetric_strain, rec.n_rebuilds, wall,
               left);
}

void hint_how_to_stop(const std::string& out) {
  if (!std::getenv("OMPI_COMM_WORLD_SIZE") || std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) <= 1) return;
  // Open MPI's mpirun passes Ctrl-C on as SIGTERM only after odls_base_sigkill_timeout
  // seconds, and kills the ranks as long again after that
  const char* t = std::getenv("OMPI_MCA_odls_base_sigkill_timeout");
  const int timeout = t ? std::atoi(t) : 1;
  if (timeout < 60)
    spdlog::info("to stop at the next event with the results saved: touch {}/STOP, or kill -USR1 the mpirun (Ctrl-C "
                 "of mpirun saves only with mpirun --mca odls_base_sigkill_timeout longer than an event, e.g. 120)",
                 out);
}

// rec: the last event finished in this process, or null (a stop inside its first event)
nlohmann::json couple_summary(const CoupledDrying& run, const EventRecord* rec, long capped, double wall_s,
                              long dem_steps, MPI_Comm comm) {
  const auto& t = run.timing();
  const Drying& d = run.drying();
  nlohmann::json j;
  j["events"] = run.events_done();
  j["n_jumps"] = run.jumps();
  j["total_drying_time_s"] = d.time();
  j["final_saturation"] = d.saturation();
  j["n_pores"] = d.n_pores();
  j["particles"] = run.particles().size();
  j["dem_steps"] = dem_steps;
  j["stop_reason"] = run.stop_reason();
  j["wall_time_s"] = wall_s;
  j["initial_liquid_mass_kg"] = run.initial_liquid_mass_kg();
  j["liquid_mass_kg"] = d.liquid_mass();
  j["evaporated_kg"] = run.evaporated_kg();
  j["free_surface_rate_kg_s"] = d.free_surface_rate();
  j["expelled_kg"] = run.expelled_kg();
  j["mass_balance_error"] = run.liquid_mass_balance_error();
  j["network_rebuilds"] = run.rebuilds();
  j["relaxations_capped"] = capped;
  j["start_displacement_m"] = run.set_up_displacement_m();
  j["final_volumetric_strain"] = rec ? nlohmann::json(rec->volumetric_strain) : nlohmann::json();
  j["final_height_m"] = rec ? nlohmann::json(rec->mechanics.height_m) : nlohmann::json();
  int ranks = 1;
  MPI_Comm_size(comm, &ranks);
  j["mpi_ranks"] = ranks;
  const double coupling = t.drying + t.forces + t.gather + t.rebuild;
  j["timing_s"] = {{"drying", t.drying}, {"forces", t.forces}, {"gather", t.gather}, {"rebuild", t.rebuild},
                   {"dem", t.dem}, {"coupling_over_dem", t.dem > 0 ? coupling / t.dem : 0.0}};
  return j;
}

int run_couple(const CoupleArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  check_liggghts_arguments(a.out, a.vars);
  const std::string ckpt_h5 = a.out + "/checkpoint.h5", ckpt_restart = a.out + "/checkpoint.restart";

  // LIGGGHTS: the user's script, our variables first (index variables defined first win).
  // Opened before anything else runs on rank 0 alone, so that on_root has its communicator.
  std::vector<std::string> before{fmt::format("variable out index \"{}\"", a.out)};
  if (a.resume) before.push_back(fmt::format("variable restart index \"{}\"", ckpt_restart));
  for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
    before.push_back(fmt::format("variable {} index \"{}\"", a.vars[i], a.vars[i + 1]));
  // every rank reads the config (a bad one fails everywhere alike, before LIGGGHTS starts)
  const RunConfig cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  if (root)
    for (const auto& w : cfg.unused_keys) spdlog::warn("{}", w);
  const CouplingOptions& co = cfg.coupling;
  // rank 0's checks of the folder, inside the collective error handling: an error there
  // must stop every rank, not leave the others waiting in LIGGGHTS for a partner
  std::unique_ptr<OutputFolder> folder;
  io::DryingCheckpoint ck;
  std::string setup_error;
  if (root) {
    try {
      ck = prepare_output(a, folder);
    } catch (const std::exception& e) {
      setup_error = e.what();
      if (setup_error.empty()) setup_error = "setting up the output folder failed";
    }
  }
  throw_on_any_rank(comm, setup_error);
  MPI_Barrier(comm);
  LiggghtsSession dem(comm, a.script, co.fix_id, a.out + "/log.liggghts", a.liggghts_screen, before);
  CoupledDrying run(dem, co, cfg.network, cfg.drying, dem_parameters(dem));

  nlohmann::json options;
  if (a.resume) {
    CouplingState st;
    dem.on_root([&] {
      if (ck.dem_step != dem.timestep())
        throw Error(fmt::format("{}: DEM step {} but {} is at step {} (written while stopping?): the two files do "
                                "not belong together",
                                ckpt_h5, ck.dem_step, ckpt_restart, dem.timestep()));
      st = coupling_state(ck);
    });
    run.resume(st);
    dem.on_root([&] {
      if (ck.initial.id != run.particles().id)
        throw Error(fmt::format("{}: the particles of the script are not those of the checkpointed run", ckpt_h5));
      check_same_options(ckpt_h5, ck.options_json, couple_options(cfg, run));
    });
  } else {
    run.set_up();
  }
  EventOutput output(a.out, run);
  dem.on_root([&] {
    options = couple_options(cfg, run);
    output.open(a.resume, ck.event);
    if (a.resume && ck.in_event.active)
      spdlog::info("resuming inside event {}, {} steps into its relaxation (DEM step {}, drying time {:.4g} s, "
                   "saturation {:.4f})",
                   ck.event + 1, ck.in_event.relax_steps, dem.timestep(), run.drying().time(),
                   run.drying().saturation());
    else if (a.resume)
      spdlog::info("resuming after event {} (DEM step {}, drying time {:.4g} s, saturation {:.4f})", ck.event,
                   dem.timestep(), run.drying().time(), run.drying().saturation());
    spdlog::info("{} coupling of {} particles, {} pores: {} jumps per event, quasi-static DEM (kinetic energy below "
                 "{:.3g} J, chunks of {} steps, cap {}){}",
                 co.two_way ? "two-way" : "one-way", run.particles().size(), run.network().n_pores(),
                 co.jumps_per_event, run.relax_threshold_J(), co.relax_chunk_steps, co.relax_max_steps,
                 a.resume ? "" : fmt::format("; start relaxed, largest displacement {:.3g} m",
                                             run.set_up_displacement_m()));
    if (!a.quiet) hint_how_to_stop(a.out);
  });

  catch_stop_signals();
  // a stop asked for while the DEM relaxes is taken at its next chunk (once the forces' last
  // change is ramped in), one asked for after the relaxation at the event's end
  run.set_stop_request([&] { return stop_signal() || stop_file_seen(a.out); });
  EventRecord rec;
  long capped = 0;
  const double loop_start = elapsed();
  double start_saturation = 1.0;  // the drying lives on rank 0 alone
  dem.on_root([&] { start_saturation = run.drying().saturation(); });
  bool have_record = false;  // an event finished in this process (a stop may come inside the first)
  for (bool more = true; more;) {
    more = run.advance(rec);
    const bool inside = run.event_interrupted();  // no record: the event continues on --resume
    // a stop asked for after the relaxation ends the run at this event's end (rank 0 decides)
    const bool stop_asked = !inside && dem.broadcast(root && (stop_signal() || stop_file_seen(a.out)) ? 1 : 0) != 0;
    const bool interrupted = inside || (more && stop_asked);
    if (interrupted) {
      dem.on_root([&] { run.stop_now("interrupted"); });
      more = false;
    }
    if (!inside) {
      have_record = true;
      dem.on_root([&] {
        capped += rec.relax_capped;
        output.record(rec, rec.event % co.output_every == 0 || !more);
        if (!a.quiet) report_event(rec, elapsed(), loop_start, start_saturation);
      });
    }
    if (interrupted || (more && co.checkpoint_every > 0 && run.events_done() % co.checkpoint_every == 0)) {
      // at an event boundary: the DEM state by LIGGGHTS itself (collective), then the drying
      dem.command(fmt::format("write_restart {}.tmp", ckpt_restart));
      dem.on_root([&] {
        rename_file(ckpt_restart + ".tmp", ckpt_restart);
        output.save();
        ck = checkpoint(run.state());
        ck.dem_step = dem.timestep();
        ck.n_pores = run.drying().n_pores();
        ck.options_json = options.dump();
        ck.dem_restart_fingerprint = file_fingerprint(ckpt_restart);
        io::write_checkpoint_h5(ckpt_h5, ck);
      });
    }
  }
  restore_stop_signals();
  const int signal = dem.broadcast(stop_signal());
  const bool interrupted = dem.broadcast(root && run.stop_reason() == "interrupted" ? 1 : 0) != 0;
  dem.on_root([&] {
    output.close();
    nlohmann::json j = couple_summary(run, have_record ? &rec : nullptr, capped, elapsed(), dem.timestep(), comm);
    j["options"] = options;
    j["options"]["fix_id"] = co.fix_id;
    io::write_json_atomic(a.out + "/summary.json", j);
    const auto& t = run.timing();
    spdlog::info("{}{}: {} events, {} jumps, drying time {:.4g} s, saturation {:.4f}, {} network rebuilds, "
                 "volumetric strain {}, mass balance {:.2g}, wall {:.1f} s",
                 run.stop_reason(),
                 run.event_interrupted() ? fmt::format(" inside event {} (it continues on --resume)", run.events_done())
                                         : "",
                 run.events_done(), run.jumps(), run.drying().time(), run.drying().saturation(), run.rebuilds(),
                 have_record ? fmt::format("{:.3g}", rec.volumetric_strain) : "-", run.liquid_mass_balance_error(),
                 elapsed());
    spdlog::info("time: DEM {:.2f} s; coupling {:.2f} s (drying {:.2f}, forces {:.2f}, rebuilds {:.2f}, gather {:.3f})",
                 t.dem, t.drying + t.forces + t.gather + t.rebuild, t.drying, t.forces, t.rebuild, t.gather);
    if (capped)
      spdlog::warn("{} of {} relaxations hit relax_max_steps = {} before the kinetic energy fell below {:.3g} J",
                   capped, run.events_done(), co.relax_max_steps, run.relax_threshold_J());
    spdlog::info("wrote {0}/coupling.csv, {0}/events.h5 (state and forces), {0}/vtk/particles_*.vtp (series: "
                 "{0}/vtk/particles.pvd)",
                 a.out);
  });
  return interrupted ? 128 + (signal ? signal : SIGINT) : 0;
}

}  // namespace

Command add_couple(CLI::App& app) {
  auto args = std::make_shared<CoupleArgs>();
  auto* sub = app.add_subcommand("couple", "Dry a packing inside a running LIGGGHTS simulation (two-way coupling by default)");
  sub->add_option("--in", args->script, "LIGGGHTS input script defining `fix ID all external pf/callback 1 1`")->required();
  sub->add_option("--config", args->config, "TOML config ([coupling] and the drying tables)");
  sub->add_option("--out", args->out, "output folder")->capture_default_str();
  sub->add_option("--var", args->vars, "NAME VALUE: an index variable for the script (repeatable)")->expected(2)->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  sub->add_flag("--liggghts-screen", args->liggghts_screen, "show LIGGGHTS' own screen output");
  sub->add_flag("--quiet", args->quiet, "no progress lines");
  sub->add_flag("--resume", args->resume,
                "continue the run in --out from its checkpoint (same script, config and --var; the script reads ${restart})");
  return [args](MPI_Comm comm) { return run_couple(*args, comm); };
}

}  // namespace poredry::cli
