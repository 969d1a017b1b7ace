// What `couple` and `load` share about the LIGGGHTS session they open.
#include <cctype>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/coupling.hpp"
#include "poredry/error.hpp"
#include "poredry/liggghts.hpp"

namespace poredry::cli {

// The DEM's material and relaxation threshold, from the script (dem_settings.in of the pack).
DemParameters dem_parameters(LiggghtsSession& dem) {
  DemParameters par;
  const double youngs = dem.variable("youngs"), poisson = dem.variable("poisson"), ke = dem.variable("ke_threshold");
  if (std::isfinite(youngs)) par.material.youngs_Pa = youngs;
  if (std::isfinite(poisson)) par.material.poisson = poisson;
  // a script of one's own: what was not defined is said, and the rest threshold derived as
  // `poredry pack` derives it (collective: every rank computes it)
  par.kinetic_energy_threshold_J = std::isfinite(ke) ? ke : dem.quiet_kinetic_energy(par.material);
  dem.on_root([&] {
    if (!std::isfinite(youngs) || !std::isfinite(poisson))
      spdlog::warn("the script defines no variable {}: the contact statistics (mean contact force) take {} "
                   "(define `variable youngs` and `variable poisson` as its fix property/global use)",
                   !std::isfinite(youngs) && !std::isfinite(poisson) ? "youngs nor poisson"
                   : !std::isfinite(youngs)                          ? "youngs"
                                                                     : "poisson",
                   fmt::format("E = {:.3g} Pa, nu = {}", par.material.youngs_Pa, par.material.poisson));
    if (!std::isfinite(ke))
      spdlog::info("the script defines no variable ke_threshold: the relaxation ends below {:.3g} J, the rest "
                   "threshold of `poredry pack` for these particles ([coupling] relax_kinetic_energy_J sets another)",
                   par.kinetic_energy_threshold_J);
  });
  return par;
}

// A text handed to LIGGGHTS' command parser: it ends a command at '#' (a comment), substitutes
// '$', splits at white space and quotes, and joins lines at a trailing '&'. A path with any of
// them would name another file (`--out 'res#2'` wrote `res`), so it is refused.
void check_liggghts_text(const std::string& what, const std::string& text) {
  for (unsigned char c : text)
    if (c == '#' || c == '$' || c == '"' || c == '\'' || c == '&' || c == '\\' || std::isspace(c) || c < 0x20 ||
        c == 0x7f)
      throw Error(fmt::format("{} '{}': LIGGGHTS would read the character '{}' in it as part of its command syntax "
                              "(comment, variable, quote, continuation or separator): choose a name without # $ \" ' & \\ "
                              "or white space",
                              what, text, c < 0x20 || c == 0x7f ? fmt::format("\\x{:02x}", c) : std::string(1, static_cast<char>(c))));
}

void check_liggghts_arguments(const std::string& out, const std::vector<std::string>& vars) {
  if (vars.size() % 2) throw Error("--var takes NAME VALUE pairs");
  check_liggghts_text("--out", out);
  for (std::size_t i = 0; i + 1 < vars.size(); i += 2) {
    check_liggghts_text("--var name", vars[i]);
    check_liggghts_text(fmt::format("--var {}", vars[i]), vars[i + 1]);
  }
}

}  // namespace poredry::cli
