// `poredry dry` and `poredry config`: dry a network, one Haines jump at a time.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "poredry/forces.hpp"
#include "poredry/io.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry::cli {
namespace {

struct DryArgs {
  std::string dump, network, config, out = "dry";
  int snapshot_every = 0;
  std::int64_t max_jumps = 0;
  bool quiet = false;
  bool forces = false;
  bool vtk = false;  // with snapshots: OUT/vtk/pores_NNNNNN.vtp per saved state, OUT/vtk/pores.pvd
  std::int64_t checkpoint_every = 0;
  bool resume = false;
};

// The scene a run dries: the particles (when a dump is given) and the network, its entry
// pressures adopted from the network file where it records them.
struct Scene {
  ParticleSet particles;
  Network net;
};

Scene load_scene(const DryArgs& a, RunConfig& cfg) {
  Scene sc;
  if (a.network.empty()) {
    sc.particles = read_sample(a.dump, cfg.network);
    sc.net = build_network(sc.particles, cfg.network);
    return sc;
  }
  sc.net = io::read_network_h5(a.network);
  if (!a.dump.empty()) {
    // the particles of the forces: the same sample as the file's network (older files, without
    // the attribute, were built up to the box top)
    NetworkOptions as_built = cfg.network;
    const auto top = sc.net.attributes.find("top");
    as_built.top = top == sc.net.attributes.end() ? SampleTop::lid : parse_choice(kSampleTops, top->second, "sample top");
    sc.particles = read_sample(a.dump, as_built);
  }
  adopt_network_physics(cfg, sc.net, a.network);
  if (cfg.entry_pressures_from == "network file")
    spdlog::info("entry pressures of {}: entry_radius \"{}\", surface tension {} N/m (recorded in the file)",
                 a.network, to_string(cfg.network.entry_radius), cfg.drying.surface_tension_N_m);
  else
    spdlog::warn("{} does not record how its entry pressures were computed (attributes option.entry_radius, "
                 "option.surface_tension_N_m): they are used as they are; the config's surface tension {} N/m "
                 "only judges the Kelvin effect (scene analysis)",
                 a.network, cfg.drying.surface_tension_N_m);
  return sc;
}

// The states saved every K jumps (with the capillary forces when asked), gathered in memory
// and appended to snapshots.h5 at each save.
class Snapshots {
 public:
  Snapshots(const DryArgs& a, const Scene& sc, const Drying& dry)
      : path_(a.out + "/snapshots.h5"), every_(a.snapshot_every), sc_(sc), dry_(dry),
        vtk_(a.vtk ? a.out + "/vtk" : std::string()) {
    if (a.forces) forces_ = std::make_unique<CapillaryForceModel>(sc.net, sc.particles);
    if (!vtk_.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(vtk_, ec);
      if (ec) throw Error(fmt::format("{}: cannot create the VTK folder: {}", vtk_, ec.message()));
    }
  }
  bool due(std::int64_t step) const { return every_ > 0 && step % every_ == 0; }
  void take(std::int64_t step) {
    last_ = step;
    io::DryingSnapshot s{step, dry_.time(), dry_.saturation(), dry_.liquid_volume(), dry_.cluster_labels(), {}};
    s.vapour = dry_.vapour_problem(&s.temperature);  // heat: the temperatures of the same solve
    if (forces_) {
      CapillaryForces f = forces_->evaluate(dry_.pore_pressures());
      s.particle_id = sc_.particles.id;
      s.particle_force = f.particle;
      s.wall_force.assign(f.wall.begin(), f.wall.end());
      s.particle_position = sc_.particles.centre;
      s.particle_radius = sc_.particles.radius;
    }
    if (!vtk_.empty()) {
      io::write_pore_state_vtk(fmt::format("{}/pores_{:06d}.vtp", vtk_, step), sc_.net, s.liquid_volume, s.cluster);
      io::write_vtk_series(vtk_, "pores");
    }
    pending_.push_back(std::move(s));
  }
  void save() {  // the states since the last save, added to the file
    if (every_ <= 0 || pending_.empty()) return;
    io::append_snapshots_h5(path_, pending_);
    pending_.clear();
  }
  void finish(std::int64_t step) {  // the final state, if not taken already
    if (every_ <= 0) return;
    if (last_ != step) take(step);
    save();
  }

 private:
  std::string path_;
  int every_;
  const Scene& sc_;
  const Drying& dry_;
  std::string vtk_;  // the folder of the pore states for ParaView (empty: none)
  std::unique_ptr<CapillaryForceModel> forces_;
  std::vector<io::DryingSnapshot> pending_;
  std::int64_t last_ = -1;
};

// user + system time of every thread of this process so far, s
double cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(usage.ru_utime) + s(usage.ru_stime);
}

nlohmann::json dry_summary(const Drying& dry, std::int64_t jumps, std::int64_t peak_clusters, double e0,
                           double wall_s, double cpu_s, const std::string& stop_reason) {
  nlohmann::json j;
  j["total_drying_time_s"] = dry.time();
  j["n_pores"] = dry.n_pores();
  j["n_jumps"] = jumps;
  j["initial_liquid_mass_kg"] = dry.initial_liquid_mass();
  j["remaining_liquid_mass_kg"] = dry.liquid_mass();
  j["evaporated_mass_kg"] = dry.evaporated_mass();
  j["mass_balance_error"] = dry.mass_balance_error();
  j["final_saturation"] = dry.saturation();
  j["peak_clusters"] = peak_clusters;
  j["free_surface_rate_kg_s"] = e0;
  j["wall_time_s"] = wall_s;
  // next to the wall time: on a shared (virtual) machine the wall time also counts the
  // time the cores were given to others, the CPU time does not
  j["cpu_time_s"] = cpu_s;
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  j["peak_memory_mib"] = usage.ru_maxrss / 1024.0;
  j["stop_reason"] = stop_reason;
  const SolverStats st = dry.solver_stats();
  j["vapour_solver"] = {{"ordering", st.ordering},       {"factor_nonzeros", st.factor_nonzeros},
                        {"factorise_s", st.factorise_s}, {"update_s", st.update_s},
                        {"solve_s", st.solve_s},         {"solves", st.solves},
                        {"updates", st.updates},         {"threads", st.threads},
                        {"lookahead_blocks", st.lookahead_blocks}, {"lookahead_hits", st.lookahead_hits}};
  if (dry.options().viscosity)
    j["viscous_flow"] = {{"cluster_solves", st.viscous_flow_solves}, {"bound_decisions", st.viscous_bound_decisions}};
  if (dry.options().heat)
    j["heat"] = {{"coupled_solves", st.heat_coupled_solves},
                 {"held_temperature_tolerance", dry.options().held_temperature_tolerance}};
  return j;
}

int dry_on_root(const DryArgs& a, RunConfig& cfg, MPI_Comm solver_comm) {
  const OutputFolder folder(a.out, {a.dump, a.network, a.config});
  auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  const double cpu0 = cpu_seconds();

  const Scene sc = load_scene(a, cfg);
  // the snapshots' pore indices refer to this network: a DUMP's is kept beside them
  if (a.network.empty()) {
    io::write_network_h5(a.out + "/network.h5", sc.net);
    spdlog::info("network of {}: {} pores, kept as {}/network.h5 (the pores the outputs number)", a.dump,
                 sc.net.n_pores(), a.out);
  }
  Drying dry(sc.net, cfg.drying, solver_comm);
  if (cfg.drying.auto_physics) {
    const DryingOptions& on = dry.options();
    auto word = [](bool b) { return b ? "on" : "off"; };
    spdlog::info("model = \"auto\" turned kelvin {}, gravity {}, viscosity {}, heat {} for this scene (`poredry "
                 "scene` gives the numbers)",
                 word(on.kelvin), word(on.gravity), word(on.viscosity), word(on.heat));
  }
  const double e0 = dry.free_surface_rate();
  spdlog::info("drying {} pores ({} boundary-layer nodes), initial liquid {:.4g} kg, solver {}, free-surface rate "
               "E0 = {:.4g} kg/s",
               dry.n_pores(), dry.n_boundary_nodes(), dry.initial_liquid_mass(), to_string(cfg.drying.mode), e0);

  const std::string csv_path = a.out + "/drying.csv", csv_tmp = csv_path + ".tmp";
  const std::string ckpt_path = a.out + "/checkpoint.h5";
  double volume_sum = 0;
  for (double v : sc.net.pore_volume) volume_sum += v;
  JumpRecord rec;
  std::int64_t peak_clusters = dry.n_clusters();
  // the runs before this one, resumed: their time up to the checkpoint (-1: not recorded)
  double wall_before = 0, cpu_before = 0;
  if (!a.resume) {  // a checkpoint or states of an earlier run in this folder are not ours
    std::error_code ec;
    std::filesystem::remove(ckpt_path, ec);
    std::filesystem::remove(a.out + "/snapshots.h5", ec);
    // and its pore states for ParaView, which the series would list beside ours
    for (auto it = std::filesystem::directory_iterator(a.out + "/vtk", ec);
         !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (name.rfind("pores_", 0) == 0 && it->path().extension() == ".vtp") std::filesystem::remove(it->path(), ec);
    }
    ec.clear();
    std::filesystem::remove(a.out + "/vtk/pores.pvd", ec);
  }
  nlohmann::json options = drying_options_json(cfg, dry.options());
  options["network_fingerprint"] = sc.net.fingerprint();
  if (a.resume) {
    if (!std::filesystem::exists(ckpt_path))
      throw Error(fmt::format("{}: no checkpoint to resume from (run with --checkpoint-every K, or stop a run with "
                              "Ctrl-C, first)",
                              ckpt_path));
    io::DryingCheckpoint c = io::read_checkpoint_h5(ckpt_path);
    if (c.n_pores != dry.n_pores() || std::abs(c.pore_volume_sum - volume_sum) > 1e-12 * volume_sum)
      throw Error(fmt::format("{}: written for a network of {} pores (volume {:.6g} m^3), this one has {} ({:.6g} m^3): "
                              "resume with the same DUMP or --network",
                              ckpt_path, c.n_pores, c.pore_volume_sum, dry.n_pores(), volume_sum));
    check_same_options(ckpt_path, c.options_json, options);
    dry.restore(c.state);
    rec.step = c.step;
    wall_before = c.wall_time_total_s > 0 ? c.wall_time_total_s : -1;
    cpu_before = c.cpu_time_total_s;
    peak_clusters = c.peak_clusters;
    spdlog::info("resuming at jump {} (drying time {:.4g} s, saturation {:.4f}) from {}", c.step, dry.time(),
                 dry.saturation(), ckpt_path);
  }
  // the curve grows under drying.csv.tmp and takes its name only when the run has ended
  CheckedFile csv(csv_tmp + ".new");
  const bool heat = dry.options().heat;
  csv.write(fmt::format("step,time_s,saturation,evaporation_rate_kg_s,normalised_rate,n_clusters,emptied_pore,n_emptied{}\n",
                        heat ? ",meniscus_temperature_mean_K,meniscus_temperature_min_K" : ""));
  if (a.resume) keep_rows_until(csv_path, rec.step, csv.get());
  csv.flush();
  csv.rename(csv_tmp);
  auto checkpoint = [&] {
    csv.flush();
    io::DryingCheckpoint c{rec.step, peak_clusters, dry.n_pores(), volume_sum, options.dump(), dry.state()};
    if (wall_before >= 0) {
      c.wall_time_total_s = wall_before + elapsed();
      c.cpu_time_total_s = cpu_before + cpu_seconds() - cpu0;
    }
    io::write_checkpoint_h5(ckpt_path, c);
  };
  Snapshots snaps(a, sc, dry);
  if (!a.resume && snaps.due(0)) snaps.take(0);

  catch_stop_signals();
  double last_report = 0, worst_energy = 0;
  const double start_saturation = dry.saturation();  // below 1 in a resumed run
  const std::int64_t start_step = rec.step;
  // the pace counts from here: reading, building and factorising come before (a large part
  // of a resumed run, which would make its first estimates far too long)
  const double loop_start = elapsed();
  bool stop_file = false;
  // a step that fails (a solver, a meniscus at boiling) ends the run with what it has done:
  // the curve so far under its name and the summary saying why, the last checkpoint kept
  std::string failure;
  try {
    while (!stop_signal() && !stop_file && (a.max_jumps <= 0 || rec.step < a.max_jumps) && dry.step(rec)) {
      peak_clusters = std::max(peak_clusters, rec.n_clusters);
      csv.write(fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{},{},{}", rec.step, rec.time_s, rec.saturation,
                            rec.evaporation_rate_kg_s, rec.evaporation_rate_kg_s / e0, rec.n_clusters, rec.emptied_pore,
                            rec.n_emptied));
      if (heat) {
        csv.write(fmt::format(",{:.17g},{:.17g}", rec.meniscus_temperature_mean_K, rec.meniscus_temperature_min_K));
        worst_energy = std::max(worst_energy, std::abs(dry.energy_balance_error()));
      }
      csv.write("\n");
      if (snaps.due(rec.step)) snaps.take(rec.step);
      if (a.checkpoint_every > 0 && rec.step % a.checkpoint_every == 0) {
        snaps.save();  // the states so far are on disk with the checkpoint
        checkpoint();
      }
      double now = elapsed();
      if (rec.step % 100 == 0) stop_file = stop_file_seen(a.out);
      if (!a.quiet && now - last_report > 2.0) {
        last_report = now;
        // the saturation this process has dried so far, at the pace it has kept (a resumed run
        // counts from where it resumed; late jumps cost more, so it is a lower bound)
        const double done = start_saturation - rec.saturation;
        spdlog::info("step {} saturation {:.4f} drying time {:.4g} s, {} clusters, wall {:.1f} s, about {:.0f} s left",
                     rec.step, rec.saturation, rec.time_s, rec.n_clusters, now,
                     done > 0 ? (now - loop_start) * rec.saturation / done : 0.0);
      }
    }
  } catch (const Error& e) {
    failure = e.what();
  }
  restore_stop_signals();
  const int signal = stop_signal() ? stop_signal() : stop_file ? SIGINT : 0;
  const bool interrupted = signal != 0;
  // --resume continues from here (after a failed step from the last checkpoint before it: the
  // failed step may have left its field half solved)
  if (failure.empty() && (interrupted || a.checkpoint_every > 0)) checkpoint();
  csv.close();
  rename_file(csv_tmp, csv_path);
  snaps.finish(rec.step);
  const double cpu_s = cpu_seconds() - cpu0;
  nlohmann::json j = dry_summary(dry, rec.step, peak_clusters, e0, elapsed(), cpu_s,
                                 !failure.empty() ? fmt::format("failed at jump {}: {}", rec.step + 1, failure)
                                 : interrupted    ? "interrupted"
                                 : dry.done()     ? dry.stop_reason()
                                                  : "max_jumps reached");
  j["options"] = options;
  if (a.resume) j["resumed"] = true;
  // a drying run in parts: the time of all of them together (up to the checkpoints resumed
  // from; the time of a part after its last checkpoint, lost with it, is not counted)
  if (wall_before >= 0) {
    j["wall_time_total_s"] = wall_before + j["wall_time_s"].get<double>();
    j["cpu_time_total_s"] = cpu_before + cpu_s;
  }
  // the largest |heat in - latent heat out| / latent heat out over this run's solves
  if (heat) j["energy_balance_error_max"] = worst_energy;
  // on disk before anything is printed: a closed stdout (SIGPIPE) must not cost the summary
  io::write_json_atomic(a.out + "/summary.json", j);
  if (!failure.empty())
    throw Error(fmt::format("{} (jump {}; the {} jumps before it are in {} and {}/summary.json{})", failure,
                            rec.step + 1, rec.step, csv_path, a.out,
                            std::filesystem::exists(ckpt_path) ? fmt::format(", the last checkpoint in {}", ckpt_path)
                                                               : std::string()));
  if (heat)
    spdlog::info("heat: energy balance closes to {:.2e} at every {} (the largest relative error)", worst_energy,
                 dry.options().held_temperature_tolerance > 0
                     ? fmt::format("coupled solve ({} of them; the menisci hold their temperatures in between)",
                                   j["heat"]["coupled_solves"].get<std::int64_t>())
                     : std::string("jump"));
  spdlog::info("{}: {} jumps, drying time {:.4g} s, saturation {:.4f}, peak {} clusters, mass balance error {:.2e}, "
               "wall {:.2f} s ({:.0f} jumps/s), CPU {:.2f} s",
               j["stop_reason"].get<std::string>(), rec.step, dry.time(), dry.saturation(), peak_clusters,
               j["mass_balance_error"].get<double>(), elapsed(), (rec.step - start_step) / std::max(elapsed(), 1e-9),
               cpu_s);
  spdlog::info("drying curve: {}; summary: {}/summary.json{}", csv_path, a.out,
               a.snapshot_every > 0 ? fmt::format("; snapshots: {}/snapshots.h5", a.out) : "");
  return interrupted ? 128 + signal : 0;
}

// The drying runs on rank 0. With [solver] amg_ranks > 1 the next amg_ranks - 1 ranks serve
// its amg full solves; rank 0 reads the config and tells them how many they are (0: the
// arguments or the config failed, and rank 0 reports it), and stops them when its drying is
// over or has failed.
int run_dry(const DryArgs& a, MPI_Comm comm) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  RunConfig cfg;
  int solver_ranks = 1;
  if (rank == 0) try {
      if (a.dump.empty() == a.network.empty())
        throw Error("give either a DUMP file or --network net.h5 (one of them)");
      if (a.forces && a.snapshot_every <= 0)
        throw Error("--forces saves forces at every snapshot: add --snapshot-every K");
      if (a.vtk && a.snapshot_every <= 0)
        throw Error("--vtk writes the pores of every snapshot: add --snapshot-every K");
      if (a.forces && a.dump.empty())
        throw Error("--forces needs the particles: give the DUMP (the network is built from it) instead of --network");
      cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
      for (const auto& w : cfg.unused_keys) spdlog::warn("{}", w);
      solver_ranks = cfg.drying.amg_ranks;
    } catch (...) {
      solver_ranks = 0;
      if (size > 1) MPI_Bcast(&solver_ranks, 1, MPI_INT, 0, comm);
      throw;
    }
  MPI_Comm solver_comm = MPI_COMM_SELF;
  if (size > 1) {
    MPI_Bcast(&solver_ranks, 1, MPI_INT, 0, comm);
    if (solver_ranks == 0) return 0;
    const bool serves = solver_ranks > 1 && rank < std::min(solver_ranks, size);
    MPI_Comm split = MPI_COMM_NULL;
    MPI_Comm_split(comm, serves ? 0 : MPI_UNDEFINED, rank, &split);
    if (serves) solver_comm = split;
    if (rank != 0) {
      if (serves) {
        // a stop signal (mpirun forwards them to every rank) is rank 0's to act on: it ends
        // its drying, writes what it has, and stops this rank
        catch_stop_signals();
        drying::serve_amg_solves(solver_comm);
        restore_stop_signals();
        MPI_Comm_free(&solver_comm);
      }
      return 0;
    }
  }
  struct StopServers {
    MPI_Comm comm;
    ~StopServers() {
      if (comm == MPI_COMM_SELF) return;
      drying::stop_amg_solves(comm);
      MPI_Comm_free(&comm);
    }
  } stop{solver_comm};
  return dry_on_root(a, cfg, solver_comm);
}

struct SceneArgs {
  std::string dump, network, config;
};

int run_scene(const SceneArgs& a, MPI_Comm comm) {
  if (!is_root(comm)) return 0;
  if (a.dump.empty() == a.network.empty()) throw Error("give either a DUMP file or --network net.h5 (one of them)");
  RunConfig cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  Network net = a.network.empty() ? build_network(read_sample(a.dump, cfg.network), cfg.network) : io::read_network_h5(a.network);
  const DryingOptions& o = cfg.drying;
  SceneAnalysis s = analyse_scene(net, o);
  // the numbers weigh gravity, viscosity and Kelvin against the spread of the throats' entry
  // pressures: without an open throat there is none (they came out inf, and advised both)
  if (s.open_throats == 0)
    throw Error(fmt::format("{}: the network has no open throat: no entry pressures to weigh the physics against "
                            "(every pore is closed off from the others); check the network",
                            a.network.empty() ? a.dump : a.network));
  auto onoff = [](bool b) { return b ? "on" : "off"; };
  auto yesno = [](bool b) { return b ? "yes" : "no"; };
  const bool kelvin_on = o.auto_physics ? s.kelvin_matters() : o.kelvin;
  const bool gravity_on = o.auto_physics ? s.gravity_matters() : o.gravity;
  const bool viscosity_on = o.auto_physics ? s.viscosity_matters() : o.viscosity;
  const bool heat_on = o.auto_physics ? s.heat_matters() : o.heat;
  fmt::print("scene {}: {} pores, {} open throats, sample height {:.4g} m, porosity {:.4f}\n",
             a.network.empty() ? a.dump : a.network, net.n_pores(), s.open_throats, s.sample_height_m, s.porosity);
  fmt::print("entry pressures of the open throats: P10 {:.4g} Pa, median {:.4g} Pa, P90 {:.4g} Pa, P95 {:.4g} Pa\n",
             s.entry_pressure_p10_Pa, s.entry_pressure_p50_Pa, s.entry_pressure_p90_Pa, s.entry_pressure_p95_Pa);
  fmt::print("\n{:<58} {:>11} {:>10} {:>8} {:>14}\n", "dimensionless number", "value", "threshold", "matters",
             "this config");
  fmt::print("{:<58} {:>11.3g} {:>10.3g} {:>8} {:>14}\n", "Bond: rho g H / (P_e,90 - P_e,10)", s.bond_number,
             SceneAnalysis::bond_threshold, yesno(s.gravity_matters()), fmt::format("gravity {}", onoff(gravity_on)));
  fmt::print("{:<58} {:>11.3g} {:>10.3g} {:>8} {:>14}\n", "Kelvin: (1 - exp(-P_e,95 M/(rho R T))) / (1 - RH)",
             s.kelvin_effect, SceneAnalysis::kelvin_threshold, yesno(s.kelvin_matters()),
             fmt::format("kelvin {}", onoff(kelvin_on)));
  fmt::print("{:<58} {:>11.5g} {:>10.3g} {:>8} {:>14}\n", "Stefan: ln((P - p_inf)/(P - p_v*)) / ((p_v* - p_inf)/P)",
             s.stefan_factor, 1 + SceneAnalysis::stefan_threshold, yesno(s.stefan_matters()),
             fmt::format("stefan {}", onoff(o.stefan)));
  fmt::print("{:<58} {:>11.3g} {:>10.3g} {:>8} {:>14}\n", "heat: 1 - E(T_wet bulb) / E(T_air), heat from the air only",
             1 - s.wet_bulb_rate_factor, SceneAnalysis::heat_threshold, yesno(s.heat_matters()),
             fmt::format("heat {}", onoff(heat_on)));
  fmt::print("{:<58} {:>11.3g} {:>10.3g} {:>8} {:>14}\n", "capillary: dp_visc(E0) / (P_e,90 - P_e,10)", s.capillary_number,
             SceneAnalysis::capillary_threshold, yesno(s.viscosity_matters()),
             fmt::format("viscosity {}", onoff(viscosity_on)));
  fmt::print("{:<58} {:>11.3g} {:>10} {:>8} {:>14}\n", "boundary layer / sample: s_BL (D_eff/delta) / H",
             s.boundary_layer_to_sample_resistance, "-", "-",
             to_string(o.boundary_layer));
  fmt::print("\ndry effective diffusivity D_eff / delta: {:.8g} on the network (bottom to top), {:.4g} by Bruggeman "
             "(eps^1.5){}\n",
             s.network_diffusivity_ratio, s.bruggeman_diffusivity_ratio,
             s.network_diffusivity_ratio > 0 ? "" : "; no path from the bottom pores to the top: Bruggeman's is used");
  fmt::print("Kelvin radius l_K = 2 gamma M / (rho R T) = {:.3g} m; smallest open throat {:.3g} m, 5 % of the "
             "throats below {:.3g} m\n",
             s.kelvin_length_m, s.throat_radius_min_m, s.throat_radius_p05_m);
  fmt::print("what it implies:\n");
  fmt::print("  gravity: {}\n", s.gravity_matters()
                                   ? "the hydrostatic head over the sample is comparable with the spread of the entry "
                                     "pressures: the front is stabilised (drains top-down); turn gravity on"
                                   : "the head over the sample is small against the threshold spread: invasion is "
                                     "capillary; gravity can stay off");
  fmt::print("  Kelvin: {}\n", s.kelvin_matters()
                                  ? "the menisci of the smallest throats lower the vapour pressure noticeably "
                                    "(sub-micrometre pores or very humid air); turn kelvin on"
                                  : "curvature changes the vapour pressure by far less than the driving force; "
                                    "kelvin can stay off");
  fmt::print("  Stefan: {}\n", s.stefan_matters() ? "the Stefan flow adds more than 1 % to the flux; keep stefan = true"
                                                  : "the Stefan correction is below 1 %; stefan = false changes little");
  if (std::isfinite(s.wet_bulb_temperature_K))
    fmt::print("  heat: with heat from the air alone a wet surface cools to {:.2f} K ({:.2f} K below the air) and "
               "evaporates at {:.3f} of the isothermal rate; {}\n",
               s.wet_bulb_temperature_K, o.temperature_K - s.wet_bulb_temperature_K, s.wet_bulb_rate_factor,
               s.heat_matters() ? "the isothermal model (the paper's) holds only where heat reaches the menisci "
                                  "otherwise (a heated support, radiation, a warm gas stream); turn heat on (exact: "
                                  "hundreds of times the isothermal cost; [heat] held_temperature_tolerance = 0.01: "
                                  "some 20 times, within 0.2 % in drying time, docs/tradeoffs.md)"
                                : "evaporative cooling changes the rate by less than 1 %; heat can stay off");
  else
    fmt::print("  heat: p_v* is given as a number ([liquid] vapour_pressure_Pa), so its fall with temperature is "
               "unknown: no wet-bulb estimate\n");
  fmt::print("  viscosity: carrying the free-surface rate through the saturated sample takes {:.3g} Pa against a "
             "threshold spread of {:.3g} Pa: {}\n",
             s.viscous_pressure_drop_Pa, s.entry_pressure_p90_Pa - s.entry_pressure_p10_Pa,
             s.viscosity_matters() ? "the liquid's friction reorders the invasion (menisci far from the draining "
                                     "pore fail first); turn viscosity on"
                                   : "the invasion is capillary; viscosity can stay off");
  const double r = s.boundary_layer_to_sample_resistance;
  fmt::print("  boundary layer: {}\n",
             r > 10 ? "the boundary layer dominates: the rate stays near E0 long after the surface dries; the "
                      "column model is close to the grid"
             : r < 0.1 ? "the dry sample dominates once the front recedes: falling-rate period governed by internal "
                         "diffusion"
                       : "boundary layer and sample resistances are comparable: both shape the drying curve, use the "
                         "grid model");
  if (o.auto_physics)
    fmt::print("model = \"auto\": a run of this config has kelvin {}, gravity {}, viscosity {} and heat {}\n",
               onoff(kelvin_on), onoff(gravity_on), onoff(viscosity_on), onoff(heat_on));
  return 0;
}

}  // namespace

// The input of `dry` and `scene`: a dump or a network file, and a config.
static void add_scene_inputs(CLI::App* sub, std::string& dump, std::string& network, std::string& config) {
  sub->add_option("dump", dump, "LIGGGHTS dump to build the network from");
  sub->add_option("--network", network, "network file (HDF5) instead of a dump");
  sub->add_option("--config", config, "TOML config (poredry config --defaults prints every key)");
}

Command add_scene(CLI::App& app) {
  auto args = std::make_shared<SceneArgs>();
  auto* sub = app.add_subcommand("scene", "Dimensionless numbers of a scene and which physics they say matter");
  add_scene_inputs(sub, args->dump, args->network, args->config);
  return [args](MPI_Comm comm) { return run_scene(*args, comm); };
}

Command add_dry(CLI::App& app) {
  auto args = std::make_shared<DryArgs>();
  auto* sub = app.add_subcommand("dry", "Dry a pore network one Haines jump at a time");
  add_scene_inputs(sub, args->dump, args->network, args->config);
  sub->add_option("--out", args->out, "output folder")->capture_default_str();
  sub->add_option("--snapshot-every", args->snapshot_every, "save the state every K jumps to snapshots.h5 (0: never)");
  sub->add_option("--max-jumps", args->max_jumps, "stop after this many jumps (0: until dry)");
  sub->add_flag("--forces", args->forces, "also save the capillary forces at every snapshot (needs DUMP)");
  sub->add_flag("--vtk", args->vtk,
                "also write every snapshot's pores (saturation, cluster) to OUT/vtk/pores_NNNNNN.vtp, with "
                "OUT/vtk/pores.pvd for ParaView");
  sub->add_option("--checkpoint-every", args->checkpoint_every,
                  "write OUT/checkpoint.h5 every K jumps (and always on Ctrl-C) for --resume");
  sub->add_flag("--resume", args->resume, "continue the run in OUT from OUT/checkpoint.h5 (same input and config)");
  sub->add_flag("--quiet", args->quiet, "no progress lines");
  return [args](MPI_Comm comm) { return run_dry(*args, comm); };
}

Command add_config(CLI::App& app) {
  auto defaults = std::make_shared<bool>(false);
  auto markdown = std::make_shared<bool>(false);
  auto check = std::make_shared<std::string>();
  auto* sub = app.add_subcommand("config", "Print the documented default config, or check a config file");
  sub->add_flag("--defaults", *defaults, "print every key at its default, documented");
  sub->add_flag("--markdown", *markdown, "with --defaults: the key reference as Markdown (docs/config-keys.md)");
  sub->add_option("--check", *check, "parse and validate this config file");
  return [defaults, markdown, check](MPI_Comm comm) {
    if (!is_root(comm)) return 0;
    if (!check->empty()) {
      const RunConfig cfg = load_config(*check);
      for (const auto& w : cfg.unused_keys) std::printf("warning: %s\n", w.c_str());
      std::printf("%s: ok\n", check->c_str());
      return 0;
    }
    std::fputs((*markdown ? default_config_markdown() : default_config_toml()).c_str(), stdout);
    return 0;
  };
}

}  // namespace poredry::cli
