// What `poredry dry` and `poredry couple` share about their runs: the options a summary
// records and a resume must match, and the rows of a curve kept when a run resumes.
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "commands.hpp"
#include "poredry/error.hpp"

namespace poredry::cli {

const char* solver_mode_name(SolverMode m) {
  switch (m) {
    case SolverMode::exact: return "exact";
    case SolverMode::reference: return "reference";
    case SolverMode::batched: return "batched";
    case SolverMode::local: return "local";
  }
  return "?";
}

nlohmann::json drying_options_json(const RunConfig& cfg, const DryingOptions& o) {
  return {{"temperature_K", o.temperature_K},
          {"pressure_Pa", o.pressure_Pa},
          {"relative_humidity", o.relative_humidity},
          {"vapour_pressure_Pa", o.saturation_pressure()},
          {"surface_tension_N_m", o.surface_tension_N_m},
          {"density_kg_m3", o.liquid_density_kg_m3},
          {"diffusivity_m2_s", o.diffusivity_m2_s},
          {"stefan", o.stefan},
          {"boundary_layer", o.boundary_layer == BoundaryLayerModel::grid ? "grid" : "column"},
          {"boundary_layer_thickness_m", o.boundary_layer_thickness_m},
          {"boundary_layer_cell_size_m", o.boundary_layer_cell_size_m},
          {"solver_mode", solver_mode_name(o.mode)},
          {"jumps_per_solve", o.jumps_per_solve},
          {"local_hops", o.mode == SolverMode::local ? o.local_hops : 0},
          {"full_solve_every", o.mode == SolverMode::local ? o.full_solve_every : 0},
          {"entry_radius", to_string(cfg.network.entry_radius)},
          {"physics_model", o.auto_physics ? "auto" : "paper"},
          {"kelvin", o.kelvin},
          {"gravity", o.gravity},
          {"gravity_m_s2", o.gravity ? o.gravity_m_s2 : 0.0}};
}

void check_same_options(const std::string& checkpoint, const std::string& then_json, const nlohmann::json& now) {
  const auto then = nlohmann::json::parse(then_json);
  for (auto it = then.begin(); it != then.end(); ++it)
    if (!now.contains(it.key()) || now[it.key()] != it.value())
      throw Error(fmt::format("{}: the run used {} = {}, this config has {}: resume with the same --config", checkpoint,
                              it.key(), it.value().dump(), now.contains(it.key()) ? now[it.key()].dump() : "nothing"));
}

void keep_rows_until(const std::string& csv_path, long long last, std::FILE* out) {
  const std::string src = std::filesystem::exists(csv_path + ".tmp") ? csv_path + ".tmp" : csv_path;
  std::ifstream in(src);
  if (!in) throw Error(fmt::format("{}: the curve of the run to resume is missing", csv_path));
  std::string line;
  std::getline(in, line);  // header: written anew
  while (std::getline(in, line)) {
    const auto comma = line.find(',');
    if (comma == std::string::npos) break;  // a row cut short by a kill
    if (std::stoll(line.substr(0, comma)) > last) break;
    std::fprintf(out, "%s\n", line.c_str());
  }
}

}  // namespace poredry::cli
