// `poredry couple`: the drying's capillary forces fed into a running LIGGGHTS simulation.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/coupling.hpp"
#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/forces.hpp"
#include "poredry/io.hpp"
#include "poredry/network.hpp"

namespace poredry::cli {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_interrupt(int) { g_stop = 1; }

struct CoupleArgs {
  std::string script, config, out = "couple";
  std::vector<std::string> vars;  // NAME VALUE pairs
  bool quiet = false, liggghts_screen = false, resume = false;
};

// Runs f on rank 0; an Error there ends every rank with the same message.
template <class F>
void on_root(MPI_Comm comm, F&& f) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::string msg;
  if (rank == 0) try {
      f();
    } catch (const std::exception& e) {
      msg = e.what();
    }
  int len = static_cast<int>(msg.size());
  MPI_Bcast(&len, 1, MPI_INT, 0, comm);
  if (len > 0) {
    msg.resize(len);
    MPI_Bcast(msg.data(), len, MPI_CHAR, 0, comm);
    throw Error(msg);
  }
}

int run_couple(const CoupleArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  RunConfig cfg;
  on_root(comm, [&] { cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config); });
  if (!root) cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  const CouplingOptions& co = cfg.coupling;
  if (a.vars.size() % 2) throw Error("--var takes NAME VALUE pairs");
  const std::string ckpt_h5 = a.out + "/checkpoint.h5", ckpt_restart = a.out + "/checkpoint.restart";
  on_root(comm, [&] {
    std::error_code ec;
    std::filesystem::create_directories(a.out + "/vtk", ec);
    if (ec) throw Error(fmt::format("{}: cannot create the output folder: {}", a.out, ec.message()));
    if (!a.resume)  // the events and checkpoint of an earlier run in this folder are not ours
      for (const auto& f : {a.out + "/events.h5", ckpt_h5, ckpt_restart}) std::filesystem::remove(f, ec);
  });
  MPI_Barrier(comm);

  // LIGGGHTS: the user's script, our variables first (index variables defined first win)
  std::vector<std::string> before{fmt::format("variable out index \"{}\"", a.out)};
  if (a.resume) {
    // the script reads its DEM state from ${restart} (liggghts_inputs/couple.in does)
    on_root(comm, [&] {
      for (const auto& f : {ckpt_h5, ckpt_restart})
        if (!std::filesystem::exists(f))
          throw Error(fmt::format("{}: no checkpoint to resume from (set [coupling] checkpoint_every, or stop a run "
                                  "with Ctrl-C)",
                                  f));
    });
    before.push_back(fmt::format("variable restart index \"{}\"", ckpt_restart));
  }
  for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
    before.push_back(fmt::format("variable {} index \"{}\"", a.vars[i], a.vars[i + 1]));
  LiggghtsSession dem(comm, a.script, co.fix_id, a.out + "/log.liggghts", a.liggghts_screen, before);

  ParticleSet initial = dem.gather();
  ParticleSet current = initial;  // the positions the next event's forces act on
  std::unique_ptr<Network> net;
  std::unique_ptr<Drying> dry;
  std::unique_ptr<CapillaryForceModel> forces;
  std::FILE* csv = nullptr;
  long event = 0, jumps = 0;
  nlohmann::json options;  // what summary.json records and a resume must match
  on_root(comm, [&] {
    io::DryingCheckpoint ck;
    if (a.resume) {
      ck = io::read_checkpoint_h5(ckpt_h5);
      if (ck.event < 0) throw Error(fmt::format("{}: a checkpoint of `poredry dry`, not of a coupled run", ckpt_h5));
      if (ck.initial.id != initial.id)
        throw Error(fmt::format("{}: the particles of the script are not those of the checkpointed run", ckpt_h5));
      if (ck.dem_step != dem.timestep())
        throw Error(fmt::format("{}: DEM step {} but {} is at step {} (written while stopping?): the two files do "
                                "not belong together",
                                ckpt_h5, ck.dem_step, ckpt_restart, dem.timestep()));
      initial = ck.initial;  // one-way: the network is the first packing's
    }
    net = std::make_unique<Network>(build_network(initial, cfg.network));
    dry = std::make_unique<Drying>(*net, cfg.drying);
    options = drying_options_json(cfg, dry->options());
    options["jumps_per_event"] = co.jumps_per_event;
    options["dem_steps_per_event"] = co.dem_steps_per_event;
    options["output_every"] = co.output_every;
    if (a.resume) check_same_options(ckpt_h5, ck.options_json, options);
    forces = std::make_unique<CapillaryForceModel>(*net, initial);
    csv = std::fopen((a.out + "/coupling.csv.tmp.new").c_str(), "w");
    if (!csv) throw Error(fmt::format("{}/coupling.csv.tmp: cannot write", a.out));
    std::fprintf(csv, "event,dem_step,time_s,saturation,n_jumps,n_clusters,max_force_N,net_force_N\n");
    if (a.resume) {
      dry->restore(ck.state);
      event = ck.event + 1;
      jumps = ck.step;
      keep_rows_until(a.out + "/coupling.csv", ck.event, csv);
      spdlog::info("resuming after event {} (DEM step {}, drying time {:.4g} s, saturation {:.4f})", ck.event,
                   dem.timestep(), dry->time(), dry->saturation());
    }
    std::fflush(csv);
    std::filesystem::rename(a.out + "/coupling.csv.tmp.new", a.out + "/coupling.csv.tmp");
    spdlog::info("coupling {} particles, {} pores: {} jumps and {} DEM steps per event", initial.size(), net->n_pores(),
                 co.jumps_per_event, co.dem_steps_per_event);
  });

  std::vector<io::DryingSnapshot> saved;
  auto save_events = [&] {  // the events since the last save, added to the file
    io::append_snapshots_h5(a.out + "/events.h5", saved);
    saved.clear();
  };
  std::vector<std::int64_t> ids = current.id;
  std::int64_t n = static_cast<std::int64_t>(ids.size());
  MPI_Bcast(&n, 1, MPI_INT64_T, 0, comm);
  ids.resize(n);
  MPI_Bcast(ids.data(), static_cast<int>(n), MPI_INT64_T, 0, comm);
  std::vector<Vec3> force(n);
  g_stop = 0;
  auto old = std::signal(SIGINT, on_interrupt);
  // where the time goes, per phase (rank 0's clock; the collective phases are the same on all)
  double t_drying = 0, t_forces = 0, t_exchange = 0, t_dem = 0, t_gather = 0, t_output = 0;
  auto now_s = [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); };
  std::string reason;
  JumpRecord rec;
  for (;;) {
    int go = 1;
    on_root(comm, [&] {
      double t = now_s();
      for (int k = 0; k < co.jumps_per_event && dry->step(rec); ++k) ++jumps;
      t_drying += now_s() - t;
      t = now_s();
      if (g_stop) reason = "interrupted";
      else if (dry->done()) reason = dry->stop_reason();
      else if (dry->saturation() <= co.end_saturation) reason = "end_saturation reached";
      else if (co.end_time_s > 0 && dry->time() >= co.end_time_s) reason = "end_time_s reached";
      else if (co.max_events > 0 && event + 1 >= co.max_events) reason = "max_events reached";
      CapillaryForces f = forces->evaluate(dry->pore_pressures());
      force = f.particle;
      t_forces += now_s() - t;
      t = now_s();
      double fmax = 0;
      Vec3 total{0, 0, 0};
      for (const auto& v : f.particle) {
        fmax = std::max(fmax, std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
        for (int d = 0; d < 3; ++d) total[d] += v[d];
      }
      for (const auto& v : f.wall)
        for (int d = 0; d < 3; ++d) total[d] += v[d];
      std::fprintf(csv, "%ld,%ld,%.17g,%.17g,%ld,%lld,%.9g,%.3g\n", event, dem.timestep(), dry->time(),
                   dry->saturation(), jumps, static_cast<long long>(dry->n_clusters()), fmax,
                   std::sqrt(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]));
      std::fflush(csv);
      if (event % co.output_every == 0 || !reason.empty()) {
        io::DryingSnapshot s{event, dry->time(), dry->saturation(), dry->liquid_volume(), dry->cluster_labels(), {},
                             ids, f.particle, {f.wall.begin(), f.wall.end()}, current.centre, current.radius};
        saved.push_back(std::move(s));
      }
      t_output += now_s() - t;
      if (!a.quiet)
        spdlog::info("event {} saturation {:.4f} drying time {:.4g} s, {} clusters, max force {:.3g} N, wall {:.1f} s",
                     event, dry->saturation(), dry->time(), dry->n_clusters(), fmax, elapsed());
    });
    double t = now_s();
    MPI_Bcast(force.data(), static_cast<int>(3 * n), MPI_DOUBLE, 0, comm);
    dem.set_forces(ids, force);
    t_exchange += now_s() - t;
    t = now_s();
    dem.run(co.dem_steps_per_event);
    t_dem += now_s() - t;
    t = now_s();
    const bool save = root && !saved.empty() && saved.back().step == event;
    // positions now (collective); a two-way coupling would rebuild the network from them
    current = dem.gather();
    t_gather += now_s() - t;
    t = now_s();
    if (save) io::write_particles_vtk(fmt::format("{}/vtk/particles_{:06d}.vtp", a.out, event), current, &force);
    int len = static_cast<int>(reason.size());
    MPI_Bcast(&len, 1, MPI_INT, 0, comm);
    int stopping = 0;
    if (root) stopping = reason == "interrupted";
    MPI_Bcast(&stopping, 1, MPI_INT, 0, comm);
    if (stopping || (co.checkpoint_every > 0 && (event + 1) % co.checkpoint_every == 0)) {
      // at an event boundary: the DEM state by LIGGGHTS itself (collective), then the drying
      dem.command(fmt::format("write_restart {}.tmp", ckpt_restart));
      on_root(comm, [&] {
        std::filesystem::rename(ckpt_restart + ".tmp", ckpt_restart);
        std::fflush(csv);
        save_events();
        io::DryingCheckpoint ck;
        ck.step = jumps;
        ck.dem_step = dem.timestep();
        ck.n_pores = dry->n_pores();
        ck.options_json = options.dump();
        ck.state = dry->state();
        ck.event = event;
        ck.initial = initial;
        io::write_checkpoint_h5(ckpt_h5, ck);
      });
    }
    t_output += now_s() - t;
    if (len > 0) go = 0;
    ++event;
    if (!go) break;
  }
  std::signal(SIGINT, old);
  on_root(comm, [&] {
    std::fclose(csv);
    std::filesystem::rename(a.out + "/coupling.csv.tmp", a.out + "/coupling.csv");
    save_events();
    nlohmann::json j;
    j["events"] = event;
    j["n_jumps"] = jumps;
    j["total_drying_time_s"] = dry->time();
    j["final_saturation"] = dry->saturation();
    j["n_pores"] = dry->n_pores();
    j["particles"] = n;
    j["dem_steps"] = dem.timestep();
    j["stop_reason"] = reason;
    j["wall_time_s"] = elapsed();
    int ranks = 1;
    MPI_Comm_size(comm, &ranks);
    j["mpi_ranks"] = ranks;
    const double coupling = t_drying + t_forces + t_exchange + t_gather;
    j["timing_s"] = {{"drying", t_drying},   {"forces", t_forces}, {"exchange", t_exchange}, {"gather", t_gather},
                     {"dem", t_dem},         {"output", t_output},
                     {"coupling_over_dem", t_dem > 0 ? coupling / t_dem : 0.0}};
    j["options"] = options;
    j["options"]["fix_id"] = co.fix_id;
    j["options"]["coupling"] = "one-way";
    io::write_json_atomic(a.out + "/summary.json", j);
    spdlog::info("{}: {} events, {} jumps, drying time {:.4g} s, saturation {:.4f}, wall {:.1f} s", reason, event, jumps,
                 dry->time(), dry->saturation(), elapsed());
    spdlog::info("time: DEM {:.2f} s; coupling {:.2f} s = {:.1f} % of DEM (drying {:.2f}, forces {:.2f}, exchange "
                 "{:.3f}, gather {:.3f}); output {:.2f} s",
                 t_dem, coupling, t_dem > 0 ? 100 * coupling / t_dem : 0.0, t_drying, t_forces, t_exchange, t_gather,
                 t_output);
    spdlog::info("wrote {0}/coupling.csv, {0}/events.h5 (state and forces), {0}/vtk/particles_*.vtp", a.out);
  });
  return reason == "interrupted" ? 130 : 0;
}

}  // namespace

Command add_couple(CLI::App& app) {
  auto args = std::make_shared<CoupleArgs>();
  auto* sub = app.add_subcommand("couple", "Dry a packing inside a running LIGGGHTS simulation (one-way coupling)");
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
