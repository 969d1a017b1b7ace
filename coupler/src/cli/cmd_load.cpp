// `poredry load`: the oedometer comparison of a coupled run, a top pressure history on the
// same packing in the same LIGGGHTS script, without liquid.
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/coupling.hpp"
#include "poredry/error.hpp"
#include "poredry/files.hpp"
#include "poredry/io.hpp"
#include "poredry/liggghts.hpp"

namespace poredry::cli {
namespace {

struct LoadArgs {
  std::string script, config, pressures, out = "load";
  std::vector<std::string> vars;  // NAME VALUE pairs
  bool quiet = false, liggghts_screen = false;
};

// The stages: the column top_pressure_Pa of a CSV with a header line (other columns are
// ignored: a coupled run's coupling.csv with that column added is one).
std::vector<double> read_pressures(const std::string& path) {
  require_regular_file(path, "pressure history (CSV)");
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) throw Error(fmt::format("{}: empty: expected a header line with top_pressure_Pa", path));
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) {
      while (!c.empty() && (c.back() == '\r' || c.back() == ' ')) c.pop_back();
      header.push_back(c);
    }
  }
  const auto col = std::find(header.begin(), header.end(), "top_pressure_Pa") - header.begin();
  if (col == static_cast<long>(header.size()))
    throw Error(fmt::format("{}:1: no column top_pressure_Pa in the header ({}): one stage per row, the pressure on "
                            "the packing's top in Pa",
                            path, line.substr(0, 200)));
  std::vector<double> p;
  for (long row = 2; std::getline(in, line); ++row) {
    if (line.empty() || line == "\r") continue;
    std::stringstream ss(line);
    std::string cell;
    for (long k = 0; k <= col; ++k)
      if (!std::getline(ss, cell, ','))
        throw Error(fmt::format("{}:{}: {} columns, the header has {}", path, row, k, header.size()));
    char* end = nullptr;
    const double v = std::strtod(cell.c_str(), &end);
    while (end && (*end == ' ' || *end == '\r')) ++end;
    if (cell.empty() || !end || *end != '\0' || !std::isfinite(v))
      throw Error(fmt::format("{}:{}: top_pressure_Pa '{}' is not a finite number", path, row, cell));
    if (v < 0)
      throw Error(fmt::format("{}:{}: top_pressure_Pa = {} < 0: a membrane on the top can only press", path, row, v));
    p.push_back(v);
  }
  if (p.empty()) throw Error(fmt::format("{}: no stages (a header and no rows)", path));
  return p;
}

int run_load(const LoadArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  check_liggghts_arguments(a.out, a.vars);
  // every rank reads the config and the stages (a bad one fails everywhere alike)
  const RunConfig cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  if (root)
    for (const auto& w : cfg.unused_keys) spdlog::warn("{}", w);
  const std::vector<double> stages = read_pressures(a.pressures);
  std::unique_ptr<OutputFolder> folder;
  std::string setup_error;
  if (root) {
    try {
      require_regular_file(a.script, "LIGGGHTS input script");
      std::vector<std::string> inputs{a.script, a.pressures};
      if (!a.config.empty()) inputs.push_back(a.config);
      for (std::size_t i = 1; i < a.vars.size(); i += 2) inputs.push_back(a.vars[i]);
      folder = std::make_unique<OutputFolder>(a.out, inputs);
    } catch (const std::exception& e) {
      setup_error = e.what();
      if (setup_error.empty()) setup_error = "setting up the output folder failed";
    }
  }
  throw_on_any_rank(comm, setup_error);
  MPI_Barrier(comm);
  std::vector<std::string> before{fmt::format("variable out index \"{}\"", a.out)};
  for (std::size_t i = 0; i + 1 < a.vars.size(); i += 2)
    before.push_back(fmt::format("variable {} index \"{}\"", a.vars[i], a.vars[i + 1]));
  const CouplingOptions& co = cfg.coupling;
  LiggghtsSession dem(comm, a.script, co.fix_id, a.out + "/log.liggghts", a.liggghts_screen, before);
  TopLoadOptions opt;
  opt.relax_chunk_steps = co.relax_chunk_steps;
  opt.relax_max_steps = co.relax_max_steps;
  opt.relax_kinetic_energy_J = co.relax_kinetic_energy_J;
  opt.ramp_steps = co.force_ramp_steps;
  TopLoad load(dem, opt, dem_parameters(dem));
  load.set_up();

  std::unique_ptr<CheckedFile> csv;
  dem.on_root([&] {
    spdlog::info("top load on {} particles: {} stages, {:.4g} to {:.4g} Pa; quasi-static DEM (kinetic energy below "
                 "{:.3g} J, chunks of {} steps); start relaxed, largest displacement {:.3g} m",
                 load.particles().size(), stages.size(), *std::min_element(stages.begin(), stages.end()),
                 *std::max_element(stages.begin(), stages.end()), load.relax_threshold_J(), opt.relax_chunk_steps,
                 load.set_up_displacement_m());
    csv = std::make_unique<CheckedFile>(a.out + "/load.csv.tmp");
    csv->write("stage,top_pressure_Pa,dem_step,relax_steps,relax_capped,kinetic_energy_J,loaded_area_fraction,"
               "max_displacement_m,height_m,bulk_volume_m3,volumetric_strain,coordination,mean_contact_force_N\n");
  });
  catch_stop_signals();
  TopLoadRecord rec;
  std::string stop_reason = "all stages done";
  long capped = 0, done = 0;
  for (double p : stages) {
    rec = load.apply(p);
    ++done;
    dem.on_root([&] {
      const auto& m = rec.mechanics;
      capped += rec.relax_capped;
      csv->write(fmt::format("{},{:.9g},{},{},{},{:.6g},{:.6f},{:.9g},{:.12g},{:.12g},{:.9g},{:.6g},{:.6g}\n", rec.stage,
                             rec.pressure_Pa, rec.dem_step, rec.relax_steps, rec.relax_capped ? 1 : 0,
                             rec.kinetic_energy_J, rec.loaded_area_fraction, rec.max_displacement_m, m.height_m,
                             m.bulk_volume_m3, rec.volumetric_strain, m.coordination, m.mean_contact_force_N));
      csv->flush();
      if (!a.quiet)
        spdlog::info("stage {} of {}: {:.4g} Pa, DEM {} steps{}, strain {:.4g}, loaded {:.3f} of the section; wall {:.1f} s",
                     rec.stage + 1, stages.size(), rec.pressure_Pa, rec.relax_steps, rec.relax_capped ? " (CAP)" : "",
                     rec.volumetric_strain, rec.loaded_area_fraction, elapsed());
    });
    if (dem.broadcast(root && (stop_signal() || stop_file_seen(a.out)) ? 1 : 0) != 0) {
      stop_reason = "interrupted";
      break;
    }
  }
  restore_stop_signals();
  const int signal = dem.broadcast(stop_signal());
  dem.on_root([&] {
    csv->close();
    rename_file(a.out + "/load.csv.tmp", a.out + "/load.csv");
    nlohmann::json j;
    j["stages"] = done;
    j["stop_reason"] = stop_reason;
    j["particles"] = load.particles().size();
    j["dem_steps"] = dem.timestep();
    j["relaxations_capped"] = capped;
    j["start_displacement_m"] = load.set_up_displacement_m();
    j["final_volumetric_strain"] = rec.volumetric_strain;
    j["wall_time_s"] = elapsed();
    j["options"] = {{"relax_chunk_steps", opt.relax_chunk_steps}, {"relax_max_steps", opt.relax_max_steps},
                    {"relax_kinetic_energy_J", load.relax_threshold_J()}, {"force_ramp_steps", opt.ramp_steps},
                    {"pressures", a.pressures}};
    io::write_json_atomic(a.out + "/summary.json", j);
    spdlog::info("{}: {} stages, volumetric strain {:.4g}, wall {:.1f} s; wrote {}/load.csv", stop_reason, done,
                 rec.volumetric_strain, elapsed(), a.out);
  });
  return stop_reason == "interrupted" ? 128 + (signal ? signal : SIGINT) : 0;
}

}  // namespace

Command add_load(CLI::App& app) {
  auto args = std::make_shared<LoadArgs>();
  auto* sub = app.add_subcommand(
      "load", "Load a packing's top with a pressure history in LIGGGHTS (the dry oedometer comparison of a coupled run)");
  sub->add_option("--in", args->script, "LIGGGHTS input script defining `fix ID all external pf/callback 1 1`")->required();
  sub->add_option("--pressures", args->pressures, "CSV with a column top_pressure_Pa: one stage per row")->required();
  sub->add_option("--config", args->config, "TOML config (its [coupling] relaxation keys)");
  sub->add_option("--out", args->out, "output folder")->capture_default_str();
  sub->add_option("--var", args->vars, "NAME VALUE: an index variable for the script (repeatable)")->expected(2)->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  sub->add_flag("--liggghts-screen", args->liggghts_screen, "show LIGGGHTS' own screen output");
  sub->add_flag("--quiet", args->quiet, "no progress lines");
  return [args](MPI_Comm comm) { return run_load(*args, comm); };
}

}  // namespace poredry::cli
