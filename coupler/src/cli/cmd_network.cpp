// `poredry network`: the pore network of a particle dump.
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/error.hpp"
#include "poredry/io.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry::cli {
namespace {

// Peak resident memory of this process so far, MiB.
double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

struct NetworkArgs {
  std::string dump;
  std::string out = "network.h5";
  std::string vtk;
  int frame = -1;
  std::string config;
  std::string entry_radius;    // empty: the config's (default "inscribed")
  double surface_tension = 0;  // 0: the config's
};

// The network options: the config's [network] table and [liquid] surface tension, with
// the command-line flags on top; a flag that contradicts a key the config sets is refused
// (one network, one value, named in its file).
NetworkOptions network_options(const NetworkArgs& a) {
  RunConfig cfg = a.config.empty() ? parse_config("", "(defaults)") : load_config(a.config);
  NetworkOptions opt = cfg.network;
  if (!a.entry_radius.empty()) {
    EntryRadius m;
    try {
      m = parse_entry_radius(a.entry_radius);
    } catch (const Error& e) {
      throw Error(fmt::format("--entry-radius: {}", e.what()));
    }
    if (cfg.given.count("network.entry_radius") && m != opt.entry_radius)
      throw Error(fmt::format("--entry-radius {} contradicts {}: [network] entry_radius = \"{}\": give one of them",
                              a.entry_radius, cfg.given.at("network.entry_radius"), to_string(opt.entry_radius)));
    opt.entry_radius = m;
  }
  if (a.surface_tension != 0) {
    if (!(a.surface_tension > 0) || !std::isfinite(a.surface_tension))
      throw Error(fmt::format("--surface-tension {}: must be positive (N/m)", a.surface_tension));
    if (cfg.given.count("liquid.surface_tension_N_m") && a.surface_tension != opt.surface_tension_N_m)
      throw Error(fmt::format("--surface-tension {} contradicts {}: [liquid] surface_tension_N_m = {}: give one of them",
                              a.surface_tension, cfg.given.at("liquid.surface_tension_N_m"), opt.surface_tension_N_m));
    opt.surface_tension_N_m = a.surface_tension;
  }
  return opt;
}

int run_network(const NetworkArgs& a, MPI_Comm comm) {
  if (!is_root(comm)) return 0;  // serial stage: rank 0 does it, the others wait
  std::error_code ec;
  if (std::filesystem::equivalent(a.dump, a.out, ec))
    throw Error(fmt::format("--out {}: is the dump itself; the network would replace it: choose another --out", a.out));
  if (!a.vtk.empty())
    for (const char* name : {"pores.vtp", "throats.vtp", "particles.vtp"}) {
      const auto written = std::filesystem::path(a.vtk) / name;
      for (const std::string& in : {a.dump, a.config, a.out})
        if (!in.empty() && std::filesystem::equivalent(written, in, ec))
          throw Error(fmt::format("--vtk {}: its {} would replace {}: choose another --vtk folder", a.vtk, name, in));
    }
  const NetworkOptions opt = network_options(a);  // a bad config is refused before the dump is read
  auto t0 = std::chrono::steady_clock::now();
  ParticleSet ps = read_sample(a.dump, opt, a.frame);
  double t_read = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double mem_read = peak_rss_mib();
  NetworkReport rep;
  Network net = build_network(ps, opt, &rep);
  double mem_network = peak_rss_mib();
  auto t1 = std::chrono::steady_clock::now();
  io::write_network_h5(a.out, net);
  if (!a.vtk.empty()) io::write_network_vtk(a.vtk, net, ps);
  double t_write = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::int64_t n_surface = 0;
  for (auto s : net.pore_surface) n_surface += s;
  spdlog::info("network of {} (frame {}): {} particles, {} hidden spheres", a.dump, a.frame, rep.particles,
               rep.hidden_spheres);
  spdlog::info("  {} pores, {} throats, {} surface pores ({} open facets, {} wall facets)", net.n_pores(),
               net.n_throats(), n_surface, rep.surface_facets, rep.wall_facets);
  spdlog::info("  entry pressures: entry_radius \"{}\", surface tension {} N/m{}", to_string(opt.entry_radius),
               opt.surface_tension_N_m, a.config.empty() ? "" : fmt::format(" (config {})", a.config));
  spdlog::info("  porosity of the network {:.4f} (void {:.4g} m^3, hull {:.4g} m^3, solid {:.4g} m^3)",
               net.void_volume / net.hull_volume, net.void_volume, net.hull_volume, net.solid_volume);
  const SampleDiffusivity dry = dry_effective_diffusivity(net);
  spdlog::info("  dry effective diffusivity D_eff / delta = {:.8g} from the bottom pores to the surface pores ({:.4g} m "
               "apart, footprint {:.4g} m^2; Bruggeman eps^1.5 = {:.4g})",
               dry.ratio, dry.length_m, dry.area_m2, std::pow(net.void_volume / net.hull_volume, 1.5));
  spdlog::info("  corrected cells: {} lens add-back, {} sector past a face, {} clamped, {} flat; {} closed throats, "
               "{} constrictions bounded by their face's edges, {} floored lengths{}",
               rep.cells_with_overlap, rep.cells_sector_crossing, rep.cells_clamped, rep.flat_cells,
               rep.closed_throats, rep.edge_bounded_throats, rep.floored_lengths,
               opt.entry_radius == EntryRadius::msp ? fmt::format(", {} MS-P fallbacks", rep.msp_fallbacks) : "");
  spdlog::info("  time: read {:.3f} s, triangulation {:.3f} s, geometry {:.3f} s, write {:.3f} s, total {:.3f} s",
               t_read, rep.seconds_triangulation, rep.seconds_geometry, t_write, total);
  spdlog::info("  peak memory: {:.0f} MiB after reading, {:.0f} MiB after the network, {:.0f} MiB after writing",
               mem_read, mem_network, peak_rss_mib());
  const auto vtk_files = (std::filesystem::path(a.vtk) / "{pores,throats,particles}.vtp").lexically_normal();
  spdlog::info("wrote {}{}", a.out, a.vtk.empty() ? "" : " and " + vtk_files.string());
  return 0;
}

}  // namespace

ParticleSet read_sample(const std::string& dump, const NetworkOptions& opt, int frame) {
  const ParticleSet packing = read_dump(dump, frame);
  SampleCut cut;
  ParticleSet sample = network_sample(packing, opt.top, &cut);
  const double diameter = 2 * cut.mean_radius_m;
  if (opt.top == SampleTop::surface && cut.surface_m >= cut.box_top_m) {
    spdlog::info("sample of {}: the aggregate reaches the box top (its surface, the 99th percentile of the particle "
                 "tops, is {:.3g} mean diameters above it): the box top z = {:.6g} m is its open top",
                 dump, -cut.headspace_m() / diameter, cut.box_top_m);
  } else if (opt.top == SampleTop::surface) {
    spdlog::info("sample of {}: the aggregate's surface at z = {:.6g} m (99th percentile of the particle tops) is its "
                 "open top, {:.3g} mean diameters below the box top; {} particle(s) above it left out",
                 dump, sample.box_hi[2], cut.headspace_m() / diameter, cut.left_out);
  } else if (cut.headspace_m() > diameter) {
    spdlog::warn("sample of {}: [network] top = \"lid\" takes the box top z = {:.6g} m as the open top, {:.3g} mean "
                 "particle diameters above the aggregate's surface (z = {:.6g} m): the network fills that headspace "
                 "with liquid. Without a real lid there, leave the key out (top = \"surface\")",
                 dump, cut.box_top_m, cut.headspace_m() / diameter, cut.surface_m);
  }
  return sample;
}

Command add_network(CLI::App& app) {
  auto args = std::make_shared<NetworkArgs>();
  auto* sub = app.add_subcommand("network", "Build the pore network of a LIGGGHTS dump (regular triangulation)");
  sub->add_option("dump", args->dump, "LIGGGHTS dump custom file (id x y z radius)")->required();
  sub->add_option("--out", args->out, "network file (HDF5)")->capture_default_str();
  sub->add_option("--vtk", args->vtk, "also write VTK files for ParaView into this folder");
  sub->add_option("--frame", args->frame, "snapshot of the dump, 0-based; -1 = last")->capture_default_str();
  sub->add_option("--config", args->config,
                  "run config (TOML): its [network] table and [liquid] surface_tension_N_m, as `dry` uses them");
  sub->add_option("--entry-radius", args->entry_radius,
                  "throat entry radius: inscribed | msp (default: the config's, else inscribed)");
  sub->add_option("--surface-tension", args->surface_tension,
                  fmt::format("for the entry pressures [N/m] (default: the config's, else {})",
                              kWaterSurfaceTension_N_m));
  return [args](MPI_Comm comm) { return run_network(*args, comm); };
}

}  // namespace poredry::cli
