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
#include "poredry/files.hpp"
#include "poredry/io.hpp"
#include "poredry/liggghts.hpp"
#include "poredry/particles.hpp"

namespace poredry::cli {
constexpr std::int64_t kMinPackParticles = 50;
namespace {

struct PackArgs {
  std::string preset = "poly";
  std::int64_t particles = 2000;
  // volume-equivalent radius: the default poly preset then spans exactly 50-150 um
  double radius = 50e-6 * std::cbrt(10.0);
  double solid_fraction = 0.62;
  double density = 2500;
  double pressure = 200.0;
  double gravity = 9.81;
  int seed = 1;
  std::string out = "pack";
  std::string script;
  bool quiet = false;
  bool list_presets = false;
};

std::string default_script() {
  if (const char* env = std::getenv("POREDRY_LIGGGHTS_INPUTS")) return std::string(env) + "/pack.in";
  return std::string(POREDRY_LIGGGHTS_INPUTS) + "/pack.in";
}

int run_pack(const PackArgs& a, MPI_Comm comm) {
  const bool root = is_root(comm);
  if (a.list_presets) {
    if (root) std::fputs(preset_descriptions().c_str(), stdout);
    return 0;
  }
  auto t0 = std::chrono::steady_clock::now();
  // the seed sets LIGGGHTS' insertion primes; a negative one gave the packing of its absolute value
  // Fewer grains make a box a few of its largest grains across, and LIGGGHTS cannot insert
  // them ("Unable to calculate region volume"; measured up to 27 particles with poly, 32 with
  // bi30, at solid fraction 0.62; 50 pack with every preset up to 0.73)
  if (a.particles < kMinPackParticles)
    throw Error(fmt::format("--particles {}: a packing needs at least {} particles (fewer leave a box only a few of "
                            "its largest grains across, where LIGGGHTS cannot insert them)",
                            a.particles, kMinPackParticles));
  if (a.seed < 0 || a.seed > 1000000)
    throw Error(fmt::format("--seed {}: choose a seed from 0 to 1,000,000", a.seed));
  if (!a.script.empty()) require_regular_file(a.script, "LIGGGHTS packing script");
  if (!(a.radius > 0) || !std::isfinite(a.radius))
    throw Error(fmt::format("--radius {} m: the radius must be a positive length in metres", a.radius));
  if (!(a.solid_fraction > 0.3 && a.solid_fraction < 0.74))
    throw Error(fmt::format("--solid-fraction {}: choose a target between 0.3 and 0.74 (random packings jam near 0.62)",
                            a.solid_fraction));
  if (!(a.density > 0) || !std::isfinite(a.density))
    throw Error(fmt::format("--density {}: must be positive (kg/m^3)", a.density));
  if (!(a.pressure > 0 && std::isfinite(a.pressure)))
    throw Error(fmt::format("--pressure {}: the confining pressure that ends the compaction must be positive (Pa)",
                            a.pressure));
  if (!(a.gravity >= 0 && std::isfinite(a.gravity)))
    throw Error(fmt::format("--gravity {}: must be a finite number >= 0 (m/s^2, along -z)", a.gravity));
  SizeDistribution dist = preset_distribution(a.preset, a.radius);
  PackingRun run;
  run.script = a.script.empty() ? default_script() : a.script;
  run.out_dir = a.out;
  run.distribution = dist;
  run.particles = a.particles;
  run.target_solid_fraction = a.solid_fraction;
  run.density = a.density;
  run.seed = a.seed;
  run.screen = !a.quiet;
  run.target_pressure_Pa = a.pressure;
  run.gravity_m_s2 = a.gravity;
  int nranks = 1;
  MPI_Comm_size(comm, &nranks);
  spdlog::info("packing preset '{}': {} particles, radii {:.4g}-{:.4g} m, box {:.4g} m, target solid fraction {}, "
               "{} rank(s)",
               a.preset, a.particles, dist.classes.front().radius, dist.classes.back().radius,
               packing_box_edge(dist, run.particles, run.target_solid_fraction),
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
  j["particles_outside_box"] = st.outside_box;  // 0 for a contained packing (walls on every side)
  const bool jammed = res.jammed;
  j["jammed"] = jammed;
  j["compaction_end"] = res.compaction_end;
  j["target_pressure_Pa"] = a.pressure;
  j["compacted_pressure_Pa"] = res.compacted_pressure_Pa;
  j["jam_pressure_Pa"] = res.jam_pressure_Pa;
  j["compacted_contacts_per_particle"] = res.compacted_contacts_per_particle;
  j["pressure_Pa"] = res.pressure_Pa;  // at the end: lid removed, settled under gravity
  j["gravity_m_s2"] = a.gravity;
  j["growth_factor"] = res.growth_factor;
  j["mean_overlap"] = st.mean_overlap;
  j["max_overlap"] = st.max_overlap;
  j["final_kinetic_energy_J"] = res.kinetic_energy;
  j["kinetic_energy_threshold_J"] = res.ke_threshold;
  j["relaxed"] = res.kinetic_energy < res.ke_threshold;
  j["settled_by"] = res.settled_by;
  j["steps"] = res.steps;
  j["seed"] = a.seed;
  j["mpi_ranks"] = nranks;
  j["density_kg_m3"] = a.density;
  const DemMaterial& m = run.material;
  j["dem_material"] = {{"youngs_Pa", m.youngs_Pa},     {"poisson", m.poisson},
                       {"restitution", m.restitution}, {"friction", m.friction},
                       {"friction_compaction", m.friction_compaction}, {"rolling_friction", m.rolling_friction}};
  j["wall_time_s"] = wall;
  j["dump"] = std::filesystem::path(res.dump_path).filename().string();
  j["restart"] = std::filesystem::path(res.restart_path).filename().string();
  // `poredry couple` compares it before LIGGGHTS reads the restart (a damaged one hangs MPI ranks)
  j["restart_fingerprint"] = file_fingerprint(res.restart_path);
  io::write_json_atomic(a.out + "/summary.json", j);

  spdlog::info("packed {} particles in {:.1f} s: compacted to {:.4g} Pa with {:.2f} contacts/particle, box {:.5g} m; "
               "settled under gravity without lid: solid fraction {:.4f} (interior {:.4f}), pressure {:.3g} Pa, {:.2f} "
               "contacts/particle, mean overlap {:.3f} %, kinetic energy {:.3g} J (threshold {:.3g} J, {}){}",
               st.particles, wall, res.compacted_pressure_Pa, res.compacted_contacts_per_particle,
               ps.box_hi[0] - ps.box_lo[0], st.solid_fraction, st.interior_solid_fraction, res.pressure_Pa,
               st.contacts_per_particle, 100 * st.mean_overlap, res.kinetic_energy, res.ke_threshold,
               res.settled_by, res.kinetic_energy < res.ke_threshold ? "" : " NOT RELAXED: raise max_checks");
  if (!jammed && res.compaction_end == "increments ran out")
    spdlog::warn("the packing is not jammed: the compaction stopped at {:.3g} Pa, below the target {} Pa (the "
                 "increments ran out; raise max_increments in the script or start from a higher --solid-fraction)",
                 res.compacted_pressure_Pa, a.pressure);
  else if (!jammed)
    spdlog::warn("the packing is not jammed: it crossed the target {} Pa ({}) but relaxed to {:.3g} Pa in the lid "
                 "(a load that was still relaxing; raise max_confirm_checks or confirm_ratio in a copy of pack.in "
                 "and pass it with --script)",
                 a.pressure, res.compaction_end.empty() ? "a script without jam confirmation" : res.compaction_end,
                 res.compacted_pressure_Pa);
  if (st.outside_box > 0)
    spdlog::warn("{} particle centres lie outside the box {} .. {}: the walls did not hold them (summary.json "
                 "particles_outside_box)",
                 st.outside_box, fmt::join(ps.box_lo, " "), fmt::join(ps.box_hi, " "));
  spdlog::info("wrote {}, {}, {}/summary.json", res.dump_path, res.restart_path, a.out);
  return 0;
}

}  // namespace

Command add_pack(CLI::App& app) {
  auto args = std::make_shared<PackArgs>();
  auto* sub = app.add_subcommand("pack", "Make a preset aggregate with LIGGGHTS (insertion + compaction by radius growth)");
  sub->add_option("--preset", args->preset, fmt::format("{}", fmt::join(preset_names(), " | ")))
      ->check(CLI::IsMember(preset_names()))
      ->capture_default_str();
  sub->add_option("--particles", args->particles, "number of particles")->check(CLI::Range(1, 100000000))->capture_default_str();
  sub->add_option("--radius", args->radius,
                  "volume-equivalent radius [m]: every preset has mean particle volume 4/3 pi r^3, so equal "
                  "--particles gives the same box")
      ->capture_default_str();
  sub->add_option("--solid-fraction", args->solid_fraction,
                  "solid fraction of the insertion box at the target radii (the compaction then continues or stops "
                  "short on --pressure, and the box is scaled with the packing)")
      ->capture_default_str();
  sub->add_option("--density", args->density, "particle density [kg/m^3]")->capture_default_str();
  sub->add_option("--pressure", args->pressure,
                  "confining pressure [Pa] at which the compaction ends (the packing is then scaled to the exact "
                  "radii, the lid removed and the packing settled under gravity)")
      ->capture_default_str();
  sub->add_option("--gravity", args->gravity, "gravity [m/s^2] along -z after the lid is removed")->capture_default_str();
  sub->add_option("--seed", args->seed, "random seed (same seed and rank count: same packing)")->capture_default_str();
  sub->add_option("--out", args->out, "output folder")->capture_default_str();
  sub->add_option("--script", args->script, "LIGGGHTS packing script (default: liggghts_inputs/pack.in)");
  sub->add_flag("--quiet", args->quiet, "no LIGGGHTS screen output");
  sub->add_flag("--presets", args->list_presets, "print the presets, one per line (name, then its distribution), and exit");
  return [args](MPI_Comm comm) { return run_pack(*args, comm); };
}

}  // namespace poredry::cli
