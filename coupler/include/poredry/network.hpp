#pragma once
// The pore network of a sphere packing: pores are the tetrahedral cells of the regular
// (weighted Delaunay) triangulation of the sphere centres with weights r^2, minus the solid
// sectors; throats are the facets two cells share (DESIGN.md section 3). Arrays follow
// OpenPNM's naming: pore_* has one entry per pore, throat_* one per throat.
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "poredry/choices.hpp"
#include "poredry/particles.hpp"

namespace poredry {

enum class EntryRadius { inscribed, msp };
inline constexpr std::array<Choice<EntryRadius>, 2> kEntryRadii{
    {{EntryRadius::inscribed, "inscribed"}, {EntryRadius::msp, "msp"}}};
inline EntryRadius parse_entry_radius(const std::string& name) {  // throws with the choices
  return parse_choice(kEntryRadii, name, "entry radius method");
}
inline std::string to_string(EntryRadius m) { return choice_name(kEntryRadii, m); }

// Water at 20 C, N/m: the default of [liquid] surface_tension_N_m (entry pressures, Kelvin).
inline constexpr double kWaterSurfaceTension_N_m = 0.0727;

struct NetworkOptions {
  EntryRadius entry_radius = EntryRadius::inscribed;
  double surface_tension_N_m = kWaterSurfaceTension_N_m;  // for the entry pressures
  // A cell's void is clamped to at least this fraction of its tetrahedron (sectors that
  // cross the opposite face, heavy overlaps, flat cells would otherwise give <= 0).
  double min_cell_porosity = 0.01;
  // Pore-to-pore and pore-to-surface distances are floored at this fraction of the mean
  // radius of the facet's spheres (cospherical cells share a power centre: distance 0).
  double length_floor_fraction = 0.01;
};

// Counts of what the geometry had to correct, so that a user can judge the network.
struct NetworkReport {
  std::int64_t particles = 0;
  std::int64_t hidden_spheres = 0;     // spheres with no vertex (inside others' power cells)
  std::int64_t cells_with_overlap = 0; // lens add-back applied
  std::int64_t cells_sector_crossing = 0;  // a sector reaches past the opposite face
  std::int64_t cells_clamped = 0;      // void clamped to min_cell_porosity * V_tet
  std::int64_t flat_cells = 0;         // no power centre: centroid used instead
  std::int64_t closed_throats = 0;     // discs overlap across the whole facet: radius 0
  std::int64_t msp_fallbacks = 0;      // MS-P had no balance below the inscribed radius
  std::int64_t floored_lengths = 0;
  std::int64_t surface_facets = 0;     // hull facets on the open top
  std::int64_t wall_facets = 0;        // hull facets on the zero-flux sides and bottom
  double seconds_triangulation = 0;
  double seconds_geometry = 0;
};

struct Network {
  // pore.*
  std::vector<double> pore_volume;                     // m^3
  std::vector<Vec3> pore_centre;                       // m, power centre of the cell
  std::vector<std::array<std::int64_t, 4>> pore_spheres;  // particle ids, -1 for a wall
  std::vector<std::uint8_t> pore_surface;              // 1: has an open face on the top
  std::vector<double> pore_surface_area;               // m^2, void area of its open faces
  std::vector<double> pore_surface_distance;           // m, centre to the open face plane
  std::vector<double> pore_surface_entry_pressure;     // Pa, of its open face (inf if none)
  std::vector<std::uint8_t> pore_walls;                // bit f set: a vertex is box face f
                                                       // (f = 2 axis + side: x- x+ y- y+ z- z+)
  // throat.*
  std::vector<std::array<std::int64_t, 2>> throat_conns;  // pore indices
  std::vector<double> throat_area;                     // m^2, void area (lens-corrected, >= 0)
  std::vector<double> throat_facet_void_area;          // m^2, A_tri - sum theta R^2 / 2, unclamped
  std::vector<double> throat_radius;                   // m, entry radius (inscribed or msp)
  std::vector<double> throat_length;                   // m, |c_i - c_j|, floored
  // m, the length on either side of the facet: from conns[0]'s and conns[1]'s centre to
  // where the centre line crosses the facet's plane (sum: throat_length). Optional: where a
  // meniscus sits in the throat ([vapour] meniscus = "throat").
  std::vector<std::array<double, 2>> throat_centre_to_facet;
  std::vector<double> throat_entry_pressure;           // Pa
  // scalars
  double hull_volume = 0;   // m^3, sum of the tetrahedra
  double solid_volume = 0;  // m^3, solid inside the hull (sectors minus lens add-back)
  double void_volume = 0;   // m^3, sum of pore volumes
  std::int64_t hidden_spheres = 0;
  Vec3 box_lo{0, 0, 0}, box_hi{0, 0, 0};
  std::map<std::string, std::string> attributes;  // options the network was built with

  std::size_t n_pores() const { return pore_volume.size(); }
  std::size_t n_throats() const { return throat_conns.size(); }
  // Checks array lengths, index ranges and value ranges; throws poredry::Error naming `source`.
  void validate(const std::string& source) const;
  // 64-bit FNV-1a of every pore and throat array and the box, as 16 hex digits: a resume
  // compares it, so a network edited in any value is another network.
  std::string fingerprint() const;
};

// Builds the network. The sample is the packing's box: each of its six faces enters the
// triangulation as a fictitious wall sphere whose surface is the face plane, so the cells
// between the outer particles and the faces close the sample. Cells with the top (z+) wall
// are the surface pores, open to the air through their shadow on the top plane; the other
// faces are zero-flux walls.
Network build_network(const ParticleSet& particles, const NetworkOptions& opt, NetworkReport* report = nullptr);

// A pore's identity: its four vertices, particle ids and walls (-1 - face), sorted. A pore
// of another network with the same key is the same cell of the triangulation.
std::array<std::int64_t, 4> pore_key(const Network& net, std::size_t p);

// The pores on the sample's bottom (z-lo) wall: those whose cell has a vertex on that face
// (pore_walls), or, in a network without wall flags, the lowest pores (within 1e-9 of the
// box height of the lowest centre).
std::vector<std::uint8_t> bottom_pores(const Network& net);

// Which pore of `net` (built by build_network from `particles` with net's box) contains a
// point: the triangulation is made again and its cells matched to the pores by key.
class PoreLocator {
 public:
  PoreLocator(const ParticleSet& particles, const Network& net);
  ~PoreLocator();
  PoreLocator(const PoreLocator&) = delete;
  PoreLocator& operator=(const PoreLocator&) = delete;
  // The pore whose cell contains x, or -1 (outside the sample, or in a cell of walls only).
  std::int64_t locate(const Vec3& x) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Entry pressure of a throat of entry radius r: 2 gamma / r (inscribed, spherical meniscus)
// or gamma / r (msp, prismatic convention); infinite for a closed throat (r = 0).
double entry_pressure(EntryRadius m, double radius, double surface_tension);

}  // namespace poredry
