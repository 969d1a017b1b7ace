// `poredry couple`: the drying's capillary forces fed into a running LIGGGHTS simulation.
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
    "bulk_volume_m3,volumetric_strain,coordination,mean_contact_force_N,evaporated_kg,expelled_kg,mass_balance_error\n";

void write_row(CheckedFile& csv, const EventRecord& r) {
  const auto& m = r.mechanics;
  csv.write(fmt::format("{},{},{:.17g},{:.17g},{},{},{:.9g},{:.3g},{},{},{:.6g},{:.9g},{:.9g},{},{},{},{:.12g},{:.12g},"
                        "{:.9g},{:.6g},{:.6g},{:.9g},{:.9g},{:.3g}\n",
                        r.event, r.dem_step, r.time_s, r.saturation, r.n_jumps, r.n_clusters, r.max_force_N,
                        r.net_force_N, r.relax_steps, r.relax_capped ? 1 : 0, r.kinetic_energy_J, r.max_displacement_m,
                        r.displacement_since_build_m, r.rebuilds_in_event, r.n_rebuilds, r.n_pores, m.height_m,
                        m.bulk_volume_m3, r.volumetric_strain, m.coordination, m.mean_contact_force_N, r.evaporated_kg,
                        r.expelled_kg, r.mass_balance_error));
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
  return st;
}

int run_couple(const CoupleArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  if (a.vars.size() % 2) throw Error("--var takes NAME VALUE pairs");
  const std::string ckpt_h5 = a.out + "/checkpoint.h5", ckpt_restart = a.out + "/checkpoint.restart";

  // LIGGGHTS: the user's script, our variables first (index variables defined first win).
  // Opened before anything else runs on rank 0 alone, so that on_root has its communicator.
  std::vector<std::string> before{fmt::format("variable out index \"{}\"", a.out)};
  if (a.resume) before.push_back(fmt::format("variable restart index \"{}\"", ckpt_restart));
  for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
    before.push_back(fmt::format("variable {} index \"{}\"", a.vars[i], a.vars[i + 1]));
  RunConfig cfg;
  std::string cfg_error;
  try {  // every rank reads the config (a bad one fails everywhere alike, before LIGGGHTS starts)
    cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  } catch (const std::exception& e) {
    cfg_error = e.what();
  }
  if (!cfg_error.empty()) throw Error(cfg_error);
  const CouplingOptions& co = cfg.coupling;
  // rank 0's checks of the folder, inside the collective error handling: an error there
  // must stop every rank, not leave the others waiting in LIGGGHTS for a partner
  std::unique_ptr<OutputFolder> folder;
  io::DryingCheckpoint ck;  // read once, on rank 0, before LIGGGHTS reads the restart it names
  std::string setup_error;
  if (root) {
    try {
      std::vector<std::string> inputs{a.script, a.config};
      for (std::size_t i = 1; i < a.vars.size(); i += 2) inputs.push_back(a.vars[i]);  // e.g. the pack folder
      require_regular_file(a.script, "LIGGGHTS input script");
      folder = std::make_unique<OutputFolder>(a.out, inputs);
      std::error_code ec;
      // LIGGGHTS reads a restart blindly (a truncated one makes every rank spin): each is
      // compared with the fingerprint recorded when poredry wrote it
      auto same_restart = [](const std::string& restart, const std::string& recorded, const std::string& where) {
        if (recorded.empty()) return;
        if (file_fingerprint(restart) != recorded)
          throw Error(fmt::format("{}: its content is not the one {} recorded (truncated, damaged or replaced): "
                                  "pack again, or resume from a checkpoint of this run",
                                  restart, where));
      };
      for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
        if (a.vars[i] == "pack" && !a.resume) {
          const std::string summary = a.vars[i + 1] + "/summary.json", restart = a.vars[i + 1] + "/packing.restart";
          if (std::filesystem::is_regular_file(summary)) {
            std::ifstream in(summary);
            const auto j = nlohmann::json::parse(in, nullptr, false);
            if (!j.is_discarded() && j.is_object() && j.contains("restart_fingerprint") &&
                j["restart_fingerprint"].is_string())
              same_restart(restart, j["restart_fingerprint"].get<std::string>(), summary);
          }
        }
      if (a.resume) {
        for (const auto& f : {ckpt_h5, ckpt_restart})
          if (!std::filesystem::is_regular_file(f))
            throw Error(fmt::format("{}: no checkpoint to resume from (set [coupling] checkpoint_every, or stop a "
                                    "run with Ctrl-C)",
                                    f));
        ck = io::read_checkpoint_h5(ckpt_h5);
        if (ck.event < 0) throw Error(fmt::format("{}: a checkpoint of `poredry dry`, not of a coupled run", ckpt_h5));
        same_restart(ckpt_restart, ck.dem_restart_fingerprint, ckpt_h5);
      } else {  // the events and checkpoint of an earlier run in this folder are not ours
        for (const auto& f : {a.out + "/events.h5", ckpt_h5, ckpt_restart}) std::filesystem::remove(f, ec);
      }
      std::filesystem::create_directories(a.out + "/vtk", ec);
      if (ec) throw Error(fmt::format("{}/vtk: cannot create the folder: {}", a.out, ec.message()));
    } catch (const std::exception& e) {
      setup_error = e.what();
      if (setup_error.empty()) setup_error = "setting up the output folder failed";
    }
  }
  throw_on_any_rank(comm, setup_error);
  MPI_Barrier(comm);
  LiggghtsSession dem(comm, a.script, co.fix_id, a.out + "/log.liggghts", a.liggghts_screen, before);

  // the DEM's material and relaxation threshold, from the script (dem_settings.in of the pack)
  DemParameters par;
  const double youngs = dem.variable("youngs"), poisson = dem.variable("poisson"), ke = dem.variable("ke_threshold");
  if (std::isfinite(youngs)) par.youngs_Pa = youngs;
  if (std::isfinite(poisson)) par.poisson = poisson;
  if (std::isfinite(ke)) par.kinetic_energy_threshold_J = ke;
  CoupledDrying run(dem, co, cfg.network, cfg.drying, par);

  std::unique_ptr<CheckedFile> csv;
  nlohmann::json options;  // what summary.json records and a resume must match
  auto record_options = [&] {
    options = drying_options_json(cfg, run.drying().options());
    options["coupling"] = co.two_way ? "two-way" : "one-way";
    options["jumps_per_event"] = co.jumps_per_event;
    options["relax_chunk_steps"] = co.relax_chunk_steps;
    options["relax_max_steps"] = co.relax_max_steps;
    options["relax_kinetic_energy_J"] = run.relax_threshold_J();
    options["rebuild_displacement"] = co.rebuild_displacement;
    options["output_every"] = co.output_every;
  };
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
      record_options();
      check_same_options(ckpt_h5, ck.options_json, options);
    });
  } else {
    run.set_up();
  }
  dem.on_root([&] {
    record_options();
    csv = std::make_unique<CheckedFile>(a.out + "/coupling.csv.tmp.new");
    csv->write(kCsvHeader);
    if (a.resume) {
      keep_rows_until(a.out + "/coupling.csv", ck.event, csv->get());
      spdlog::info("resuming after event {} (DEM step {}, drying time {:.4g} s, saturation {:.4f})", ck.event,
                   dem.timestep(), run.drying().time(), run.drying().saturation());
    }
    csv->flush();
    csv->rename(a.out + "/coupling.csv.tmp");
    spdlog::info("{} coupling of {} particles, {} pores: {} jumps per event, quasi-static DEM (kinetic energy below "
                 "{:.3g} J, chunks of {} steps, cap {}){}",
                 co.two_way ? "two-way" : "one-way", run.particles().size(), run.network().n_pores(),
                 co.jumps_per_event, run.relax_threshold_J(), co.relax_chunk_steps, co.relax_max_steps,
                 a.resume ? "" : fmt::format("; start relaxed, largest displacement {:.3g} m",
                                             run.set_up_displacement_m()));
  });

  std::vector<io::DryingSnapshot> saved;
  auto save_events = [&] {  // the events since the last save, added to the file
    io::append_snapshots_h5(a.out + "/events.h5", saved);
    saved.clear();
  };
  catch_stop_signals();
  if (root && !a.quiet && std::getenv("OMPI_COMM_WORLD_SIZE") && std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) > 1) {
    // Open MPI's mpirun passes Ctrl-C on as SIGTERM only after odls_base_sigkill_timeout
    // seconds, and kills the ranks as long again after that
    const char* t = std::getenv("OMPI_MCA_odls_base_sigkill_timeout");
    const int timeout = t ? std::atoi(t) : 1;
    if (timeout < 60)
      spdlog::info("to stop at the next event with the results saved: touch {}/STOP, or kill -USR1 the mpirun (Ctrl-C "
                   "of mpirun saves only with mpirun --mca odls_base_sigkill_timeout longer than an event, e.g. 120)",
                   a.out);
  }
  EventRecord rec;
  long capped = 0;
  for (bool more = true; more;) {
    if (stop_signal() || (root && stop_file_seen(a.out))) run.request_stop("interrupted");  // rank 0 decides
    more = run.advance(rec);
    dem.on_root([&] {
      const bool save = rec.event % co.output_every == 0 || !more;
      write_row(*csv, rec);
      capped += rec.relax_capped;
      if (save) {
        // the event's forces, and the state after it on the current network (after a rebuild,
        // the liquid carried over to the new one) with the positions that network was built from
        const Drying& d = run.drying();
        const ParticleSet& ps = run.network_particles();
        saved.push_back({rec.event, rec.time_s, rec.saturation, d.liquid_volume(), d.cluster_labels(), {}, ps.id,
                         run.forces().particle, {run.forces().wall.begin(), run.forces().wall.end()}, ps.centre,
                         ps.radius});
        save_events();  // on disk as they come: a run that stops keeps what it saved
        // every particle where the event left it, with its force (none outside the network)
        std::map<std::int64_t, Vec3> by_id;
        for (std::size_t i = 0; i < ps.size(); ++i) by_id[ps.id[i]] = run.forces().particle[i];
        std::vector<Vec3> f;
        for (auto id : run.particles().id) f.push_back(by_id.count(id) ? by_id[id] : Vec3{0, 0, 0});
        io::write_particles_vtk(fmt::format("{}/vtk/particles_{:06d}.vtp", a.out, rec.event), run.particles(), &f);
      }
      if (!a.quiet) {
        // time left, from the liquid left at the mean pace so far (the events slow down late)
        const double done = 1.0 - rec.saturation, wall = elapsed();
        const std::string left = done > 0.01 ? fmt::format("{:.0f} s", wall * rec.saturation / done) : "?";
        spdlog::info("event {} saturation {:.4f} drying time {:.4g} s, {} clusters, max force {:.3g} N; DEM {} steps{}, "
                     "moved {:.3g} m, strain {:.3g}, {} rebuilds; wall {:.1f} s, about {} left",
                     rec.event, rec.saturation, rec.time_s, rec.n_clusters, rec.max_force_N, rec.relax_steps,
                     rec.relax_capped ? " (CAP)" : "", rec.max_displacement_m, rec.volumetric_strain, rec.n_rebuilds,
                     wall, left);
      }
    });
    const bool interrupted = dem.broadcast(dem.is_root() && run.stop_reason() == "interrupted" ? 1 : 0) != 0;
    if (interrupted || (more && co.checkpoint_every > 0 && run.events_done() % co.checkpoint_every == 0)) {
      // at an event boundary: the DEM state by LIGGGHTS itself (collective), then the drying
      dem.command(fmt::format("write_restart {}.tmp", ckpt_restart));
      dem.on_root([&] {
        rename_file(ckpt_restart + ".tmp", ckpt_restart);
        save_events();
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
  const std::string reason = run.stop_reason();
  const int signal = dem.broadcast(stop_signal());
  dem.on_root([&] {
    csv->close();
    rename_file(a.out + "/coupling.csv.tmp", a.out + "/coupling.csv");
    save_events();
    const auto& t = run.timing();
    const Drying& d = run.drying();
    nlohmann::json j;
    j["events"] = rec.event + 1;
    j["n_jumps"] = run.jumps();
    j["total_drying_time_s"] = d.time();
    j["final_saturation"] = d.saturation();
    j["n_pores"] = d.n_pores();
    j["particles"] = run.particles().size();
    j["dem_steps"] = dem.timestep();
    j["stop_reason"] = reason;
    j["wall_time_s"] = elapsed();
    j["initial_liquid_mass_kg"] = run.initial_liquid_mass_kg();
    j["liquid_mass_kg"] = d.liquid_mass();
    j["evaporated_kg"] = run.evaporated_kg();
    j["free_surface_rate_kg_s"] = d.free_surface_rate();
    j["expelled_kg"] = run.expelled_kg();
    j["mass_balance_error"] = run.liquid_mass_balance_error();
    j["network_rebuilds"] = run.rebuilds();
    j["relaxations_capped"] = capped;
    j["start_displacement_m"] = run.set_up_displacement_m();
    j["final_volumetric_strain"] = rec.volumetric_strain;
    j["final_height_m"] = rec.mechanics.height_m;
    int ranks = 1;
    MPI_Comm_size(comm, &ranks);
    j["mpi_ranks"] = ranks;
    const double coupling = t.drying + t.forces + t.gather + t.rebuild;
    j["timing_s"] = {{"drying", t.drying}, {"forces", t.forces}, {"gather", t.gather}, {"rebuild", t.rebuild},
                     {"dem", t.dem}, {"coupling_over_dem", t.dem > 0 ? coupling / t.dem : 0.0}};
    j["options"] = options;
    j["options"]["fix_id"] = co.fix_id;
    io::write_json_atomic(a.out + "/summary.json", j);
    spdlog::info("{}: {} events, {} jumps, drying time {:.4g} s, saturation {:.4f}, {} network rebuilds, volumetric "
                 "strain {:.3g}, mass balance {:.2g}, wall {:.1f} s",
                 reason, rec.event + 1, run.jumps(), d.time(), d.saturation(), run.rebuilds(), rec.volumetric_strain,
                 run.liquid_mass_balance_error(), elapsed());
    spdlog::info("time: DEM {:.2f} s; coupling {:.2f} s (drying {:.2f}, forces {:.2f}, rebuilds {:.2f}, gather {:.3f})",
                 t.dem, coupling, t.drying, t.forces, t.rebuild, t.gather);
    if (capped)
      spdlog::warn("{} of {} relaxations hit relax_max_steps = {} before the kinetic energy fell below {:.3g} J",
                   capped, rec.event + 1, co.relax_max_steps, run.relax_threshold_J());
    spdlog::info("wrote {0}/coupling.csv, {0}/events.h5 (state and forces), {0}/vtk/particles_*.vtp", a.out);
  });
  return reason == "interrupted" ? 128 + (signal ? signal : SIGINT) : 0;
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
