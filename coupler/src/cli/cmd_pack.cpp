// `poredry pack`: a preset aggregate made by LIGGGHTS.
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/error.hpp"
#include "poredry/io.hpp"
#include "poredry/liggghts.hpp"
#include "poredry/particles.hpp"

namespace poredry::cli {
namespace {

struct PackArgs {
  std::string preset = "poly";
  std::int64_t particles = 2000;
  // volume-equivalent radius: the default poly preset then spans exactly 50-150 um
  double radius = 50e-6 * std::cbrt(10.0);
  double solid_fraction = 0.62;
  double density = 2500;
  int seed = 1;
  std::string out = "pack";
  std::string script;
  bool quiet = false;
};

std::string default_script() {
  if (const char* env = std::getenv("POREDRY_LIGGGHTS_INPUTS")) return std::string(env) + "/pack.in";
  return std::string(POREDRY_LIGGGHTS_INPUTS) + "/pack.in";
}

int run_pack(const PackArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  auto t0 = std::chrono::steady_clock::now();
  SizeDistribution dist = preset_distribution(a.preset, a.radius);
  if (!(a.solid_fraction > 0.3 && a.solid_fraction < 0.74))
    throw Error(fmt::format("--solid-fraction {}: choose a target between 0.3 and 0.74 (random packings jam near 0.62)",
                            a.solid_fraction));
  if (!(a.density > 0)) throw Error(fmt::format("--density {}: must be positive (kg/m^3)", a.density));
  PackingRun run;
  run.script = a.script.empty() ? default_script() : a.script;
  run.out_dir = a.out;
  run.distribution = dist;
  run.particles = a.particles;
  run.box_edge = std::cbrt(static_cast<double>(a.particles) * dist.mean_volume() / a.solid_fraction);
  run.density = a.density;
  run.seed = a.seed;
  run.screen = !a.quiet;
  int nranks = 1;
  MPI_Comm_size(comm, &nranks);
  spdlog::info("packing preset '{}': {} particles, radii {:.4g}-{:.4g} m, box {:.4g} m, target solid fraction {}, "
               "{} rank(s)",
               a.preset, a.particles, dist.classes.front().radius, dist.classes.back().radius, run.box_edge,
               a.solid_fraction, nranks);
  PackingOutcome res = run_packing(run, comm);
  double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!root) return 0;

  ParticleSet ps = read_dump(res.dump_path);
  PackingStats st = packing_stats(ps);
  nlohmann::json j;
  j["preset"] = a.preset;
  j["particles"] = st.particles;
  j["box_lo"] = ps.box_lo;
  j["box_hi"] = ps.box_hi;
  j["solid_fraction"] = st.solid_fraction;
  j["interior_solid_fraction"] = st.interior_solid_fraction;
  j["target_solid_fraction"] = a.solid_fraction;
  j["radius"] = {{"min", st.radius_min}, {"max", st.radius_max}, {"mean", st.radius_mean}, {"std", st.radius_std},
                 {"ratio_max_min", st.radius_max / st.radius_min}, {"volume_equivalent", a.radius}};
  j["coarse_volume_fraction"] = st.volume_fraction_type1;
  j["target_coarse_volume_fraction"] = dist.volume_fraction_of_type(1);
  j["contacts_per_particle"] = st.contacts_per_particle;
  // a jammed random packing has about 4 or more contacts per particle (rattlers included)
  const bool jammed = st.contacts_per_particle >= 3.0;
  j["jammed"] = jammed;
  j["mean_overlap"] = st.mean_overlap;
  j["max_overlap"] = st.max_overlap;
  j["final_kinetic_energy_J"] = res.kinetic_energy;
  j["kinetic_energy_threshold_J"] = res.ke_threshold;
  j["relaxed"] = res.kinetic_energy < res.ke_threshold;
  j["steps"] = res.steps;
  j["seed"] = a.seed;
  j["mpi_ranks"] = nranks;
  j["density_kg_m3"] = a.density;
  j["wall_time_s"] = wall;
  j["dump"] = std::filesystem::path(res.dump_path).filename().string();
  j["restart"] = std::filesystem::path(res.restart_path).filename().string();
  io::write_json_atomic(a.out + "/summary.json", j);

  spdlog::info("packed {} particles in {:.1f} s: solid fraction {:.4f} (interior {:.4f}), radii {:.4g}-{:.4g} m, "
               "{:.2f} contacts/particle, mean overlap {:.2f} %, kinetic energy {:.3g} J (threshold {:.3g} J){}",
               st.particles, wall, st.solid_fraction, st.interior_solid_fraction, st.radius_min, st.radius_max,
               st.contacts_per_particle, 100 * st.mean_overlap, res.kinetic_energy, res.ke_threshold,
               res.kinetic_energy < res.ke_threshold ? "" : " NOT RELAXED: raise max_checks");
  if (!jammed)
    spdlog::warn("the packing is not jammed ({:.2f} contacts per particle): the target solid fraction {} is below "
                 "this size distribution's jamming density in this box; raise --solid-fraction (0.64-0.66 for large "
                 "polydisperse packings)",
                 st.contacts_per_particle, a.solid_fraction);
  spdlog::info("wrote {}, {}, {}/summary.json", res.dump_path, res.restart_path, a.out);
  return 0;
}

}  // namespace

Command add_pack(CLI::App& app) {
  auto args = std::make_shared<PackArgs>();
  auto* sub = app.add_subcommand("pack", "Make a preset aggregate with LIGGGHTS (insertion + compaction by radius growth)");
  sub->add_option("--preset", args->preset, "mono | bi30 | bi70 | poly")
      ->check(CLI::IsMember({"mono", "bi30", "bi70", "poly"}))
      ->capture_default_str();
  sub->add_option("--particles", args->particles, "number of particles")->check(CLI::Range(4, 100000000))->capture_default_str();
  sub->add_option("--radius", args->radius,
                  "volume-equivalent radius [m]: every preset has mean particle volume 4/3 pi r^3, so equal "
                  "--particles gives the same box")
      ->capture_default_str();
  sub->add_option("--solid-fraction", args->solid_fraction, "target solid fraction of the box")->capture_default_str();
  sub->add_option("--density", args->density, "particle density [kg/m^3]")->capture_default_str();
  sub->add_option("--seed", args->seed, "random seed (same seed and rank count: same packing)")->capture_default_str();
  sub->add_option("--out", args->out, "output folder")->capture_default_str();
  sub->add_option("--script", args->script, "LIGGGHTS packing script (default: liggghts_inputs/pack.in)");
  sub->add_flag("--quiet", args->quiet, "no LIGGGHTS screen output");
  return [args](MPI_Comm comm) { return run_pack(*args, comm); };
}

}  // namespace poredry::cli
