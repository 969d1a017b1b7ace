// The oedometer comparison of a coupled run: a top pressure history on the same packing.
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "poredry/coupling.hpp"
#include "poredry/error.hpp"
#include "poredry/forces.hpp"

namespace poredry {

TopLoad::TopLoad(DemBackend& dem, const TopLoadOptions& opt, const DemParameters& par) : dem_(dem), opt_(opt), par_(par) {
  ke_threshold_ = opt_.relax_kinetic_energy_J > 0 ? opt_.relax_kinetic_energy_J : par.kinetic_energy_threshold_J;
  if (!(ke_threshold_ > 0) || !std::isfinite(ke_threshold_))
    throw Error("[coupling] relax_kinetic_energy_J: no kinetic-energy threshold for the quasi-static relaxation (set "
                "it, or let the script define the variable ke_threshold as poredry pack's dem_settings.in does)");
  if (opt_.relax_chunk_steps < 1) throw Error("[coupling] relax_chunk_steps must be at least 1");
  if (opt_.ramp_steps < 0) throw Error("[coupling] force_ramp_steps must be >= 0");
}

double TopLoad::load(double pressure, long steps) {
  ForceField field;
  double loaded = 0;
  const ParticleSet now = dem_.gather();
  dem_.on_root([&] {
    const TopPressureLoad l = top_pressure_forces(now, pressure, cell_m_, probe_m_);
    field.ids = now.id;
    field.force = l.force;
    field.ramp_steps = steps;
    loaded = l.loaded_area_fraction;
  });
  dem_.set_forces(field);
  return loaded;
}

long TopLoad::relax(double from, double to, double& ke, bool& capped, double& loaded) {
  long steps = 0;
  int quiet = 0;
  capped = false;
  for (;;) {
    if (steps >= opt_.relax_max_steps) {
      capped = true;
      break;
    }
    const long chunk = std::min(opt_.relax_chunk_steps, opt_.relax_max_steps - steps);
    // the pressure at the chunk's end on the surface at its start, reached over the chunk
    const double f = opt_.ramp_steps > 0 ? std::min(1.0, static_cast<double>(steps + chunk) / opt_.ramp_steps) : 1.0;
    loaded = load(from + f * (to - from), chunk);
    dem_.run(chunk);
    steps += chunk;
    ke = dem_.kinetic_energy();
    quiet = ke < ke_threshold_ && f >= 1.0 ? quiet + 1 : 0;
    if (quiet >= 2) break;
  }
  return steps;
}

void TopLoad::set_up() {
  dem_.set_forces(ForceField{});
  const ParticleSet before = dem_.gather();
  dem_.on_root([&] {
    if (before.size() < 1) throw Error("the DEM holds no particles: nothing to load");
    double rmin = HUGE_VAL, rsum = 0;
    for (double r : before.radius) {
      rmin = std::min(rmin, r);
      rsum += r;
    }
    cell_m_ = opt_.cell_m > 0 ? opt_.cell_m : 0.25 * rmin;
    probe_m_ = opt_.probe_m >= 0 ? opt_.probe_m : rsum / static_cast<double>(before.size());
  });
  double ke = 0, loaded = 0;
  bool capped = false;
  relax(0.0, 0.0, ke, capped, loaded);
  const ParticleSet after = dem_.gather();
  dem_.on_root([&] {
    set_up_displacement_ = largest_displacement(before, after);
    current_ = after;
    initial_bulk_ = packing_mechanics(after, par_.material.youngs_Pa, par_.material.poisson).bulk_volume_m3;
  });
}

TopLoadRecord TopLoad::apply(double pressure_Pa) {
  if (!std::isfinite(pressure_Pa)) throw Error(fmt::format("top pressure {} Pa: must be finite", pressure_Pa));
  TopLoadRecord rec;
  double ke = 0, loaded = 0;
  bool capped = false;
  const long steps = relax(pressure_, pressure_Pa, ke, capped, loaded);
  pressure_ = pressure_Pa;
  const ParticleSet now = dem_.gather();
  dem_.on_root([&] {
    rec.stage = stage_;
    rec.dem_step = dem_.timestep();
    rec.pressure_Pa = pressure_Pa;
    rec.relax_steps = steps;
    rec.relax_capped = capped;
    rec.kinetic_energy_J = ke;
    rec.loaded_area_fraction = loaded;
    rec.max_displacement_m = largest_displacement(current_, now);
    current_ = now;
    rec.mechanics = packing_mechanics(now, par_.material.youngs_Pa, par_.material.poisson);
    rec.volumetric_strain = initial_bulk_ > 0 ? rec.mechanics.bulk_volume_m3 / initial_bulk_ - 1.0 : 0.0;
  });
  ++stage_;
  return rec;
}

}  // namespace poredry
