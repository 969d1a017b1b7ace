#pragma once
// Particle sets and the LIGGGHTS `dump custom` reader.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace poredry {

using Vec3 = std::array<double, 3>;

struct ParticleSet {
  std::vector<std::int64_t> id;  // particle ids as in the dump
  std::vector<int> type;         // atom type, 1 if the dump has none
  std::vector<Vec3> centre;      // m
  std::vector<double> radius;    // m
  Vec3 box_lo{0, 0, 0};          // m, the sample box (LIGGGHTS box bounds)
  Vec3 box_hi{0, 0, 0};
  std::int64_t timestep = 0;

  std::size_t size() const { return radius.size(); }
};

// Refuses a particle set no network can be built on, naming `source` and the atom: lengths
// that differ, repeated ids, non-finite or non-positive radii, non-finite centres, an empty or
// non-finite box, a centre outside the box, a box thinner than the smallest radius.
void validate(const ParticleSet& ps, const std::string& source);

// Reads snapshot `frame` (0-based; negative counts from the end, -1 = last) of a LIGGGHTS
// `dump custom` text file. Columns are found by the `ITEM: ATOMS` header in any order; it
// needs `id`, positions (`x y z`, or unwrapped `xu yu zu`, or scaled `xs ys zs`) and
// `radius` (or `diameter`). Throws poredry::Error naming file and line on malformed input.
ParticleSet read_dump(const std::string& path, int frame = -1);

// Number of complete snapshots in a dump (cheap scan of the ITEM lines).
int count_dump_frames(const std::string& path);

// ---- size distributions of the packing presets ----------------------------------------
// A discrete, number-based distribution: class radii and number fractions (sum 1).
struct SizeClass {
  double radius;           // m
  double number_fraction;  // of all particles
  int atom_type;           // 1 = coarse or only class, 2 = fine
};

struct SizeDistribution {
  std::string preset;
  std::vector<SizeClass> classes;
  double mean_volume() const;                   // m^3, number-weighted
  double volume_fraction_of_type(int t) const;  // solid volume share of atom type t
};

// Presets of the paper's four aggregates, scaled so that the mean particle volume is
// (4/3) pi r_v^3 for every preset: equal particle count then means equal solid volume
// and the same box at the same solid fraction.
//   mono  one radius r_v
//   bi30  coarse:fine radius 2:1, coarse particles 30 % of the solid volume
//   bi70  the same with 70 %
//   poly  uniform by number on [r_min, 3 r_min], 21 equally spaced classes
SizeDistribution preset_distribution(const std::string& preset, double volume_equivalent_radius);
std::vector<std::string> preset_names();
// One line per preset: its name and its distribution in words (`poredry pack --presets`).
std::string preset_descriptions();

// The grains' contact model in the DEM (Hertz-Mindlin with the cdt rolling friction of
// LIGGGHTS' gran hertz/history): `poredry pack` gives it to its script and records it in
// dem_settings.in, which the coupled runs' scripts include; the coupling reads E and nu back
// from the script for the mean contact force.
struct DemMaterial {
  // Soft next to glass (63 GPa), for the time step; stiff enough that the capillary load
  // (~10 kPa) strains the packing by ~0.5 % (Hertz: strain ~ (p / E)^(2/3)) and the grains
  // do not rearrange much under it
  double youngs_Pa = 1.0e8;
  double poisson = 0.3;
  double restitution = 0.3;
  double friction_compaction = 0.1;  // sliding friction while compacting (dense random packing)
  double friction = 0.5;             // of the released packing (glass beads)
  double rolling_friction = 0.1;
};

}  // namespace poredry

namespace poredry {

// What a packing is: the numbers `poredry pack` reports and the tests check.
struct PackingStats {
  std::int64_t particles = 0;
  double box_volume = 0;             // m^3
  double solid_volume = 0;           // m^3, sum of sphere volumes (overlaps counted twice)
  double solid_fraction = 0;         // solid_volume / box_volume
  double interior_solid_fraction = 0;  // in the box shrunk by 2 r_max on every side (centres counted)
  double radius_min = 0, radius_max = 0, radius_mean = 0, radius_std = 0;  // m, by number
  double volume_fraction_type1 = 0;  // solid volume share of atom type 1 (coarse, in bi presets)
  double contacts_per_particle = 0;  // pairs with overlap, x 2 / N
  double mean_overlap = 0;           // overlap / mean radius of the pair, over contacts
  double max_overlap = 0;
  std::int64_t outside_box = 0;      // centres outside the box
  double mean_contact_force_N = 0;   // Hertz normal force of the overlaps (with youngs_Pa > 0)
};
// youngs_Pa, poisson: a contact model for mean_contact_force_N (E* = E / (2 (1 - nu^2))).
PackingStats packing_stats(const ParticleSet& ps, double youngs_Pa = 0, double poisson = 0);

}  // namespace poredry
