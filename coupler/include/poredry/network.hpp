#pragma once
// The pore network of a sphere packing: pores are the tetrahedral cells of the regular
// (weighted Delaunay) triangulation of the sphere centres with weights r^2, minus the solid
// sectors; throats are the facets two cells share (docs/theory.md §2). Arrays follow
// OpenPNM's naming: pore_* has one entry per pore, throat_* one per throat.
#include <array>
#include <cmath>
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

// Where the sample ends at the top. A LIGGGHTS dump usually has headspace above the bed, so
// by default the top is the aggregate's surface; a packing compacted under a lid that stays
// on may take the box top.
enum class SampleTop { surface, lid };
inline constexpr std::array<Choice<SampleTop>, 2> kSampleTops{{{SampleTop::surface, "surface"}, {SampleTop::lid, "lid"}}};
inline std::string to_string(SampleTop t) { return choice_name(kSampleTops, t); }

struct NetworkOptions {
  EntryRadius entry_radius = EntryRadius::inscribed;
  SampleTop top = SampleTop::surface;  // how network_sample cuts the packing; recorded in the file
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
  std::int64_t closed_throats = 0;     // the discs leave no open area: radius 0
  // the circle tangent to the three solids would leave the face (obtuse facets): the
  // largest circle in the face's open region is the constriction
  std::int64_t edge_bounded_throats = 0;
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
  // The one rule of which throats carry liquid and vapour (docs/theory.md §2.3): an open area and
  // a finite entry pressure. A closed throat carries neither.
  bool throat_open(std::size_t t) const { return throat_area[t] > 0 && std::isfinite(throat_entry_pressure[t]); }
  // Checks array lengths, index ranges and value ranges; throws poredry::Error naming `source`.
  void validate(const std::string& source) const;
  // 64-bit FNV-1a of every pore and throat array and the box, as 16 hex digits: a resume
  // compares it, so a network edited in any value is another network.
  std::string fingerprint() const;
};

// The sample a network is built on (docs/network.md, "The sample"): the packing's box at the
// sides and the bottom; at the top, with SampleTop::surface, the aggregate's surface, the 99th
// percentile of the particle tops z + r (one stray particle does not set it), and the
// particles whose centres are at or above it sit on the surface, in the air, and are left
// out (no pore, no force). With SampleTop::lid the box top, every particle.
struct SampleCut {
  double surface_m = 0;   // the aggregate's surface (99th percentile of the tops)
  double box_top_m = 0;   // the packing's box top
  double mean_radius_m = 0;
  std::int64_t left_out = 0;  // particles above the sample's top
  // headspace above the aggregate that a lid at the box top fills with liquid
  double headspace_m() const { return box_top_m - surface_m; }
};
ParticleSet network_sample(const ParticleSet& packing, SampleTop top, SampleCut* cut = nullptr);
// 99th percentile of the particle tops z + r, linear between order statistics (0 if empty).
double aggregate_surface(const ParticleSet& ps);

// Which pore of `net` (built by build_network from `particles` with net's box) contains a
// point: the triangulation is made again and its cells matched to the pores by key (or it is
// the one build_network made, handed over).
class PoreLocator {
 public:
  PoreLocator(const ParticleSet& particles, const Network& net);
  ~PoreLocator();
  PoreLocator(const PoreLocator&) = delete;
  PoreLocator& operator=(const PoreLocator&) = delete;
  // The pore whose cell contains x, or -1 (outside the sample, or in a cell of walls only).
  std::int64_t locate(const Vec3& x) const;

 private:
  PoreLocator();
  friend Network build_network(const ParticleSet&, const NetworkOptions&, NetworkReport*, std::unique_ptr<PoreLocator>*);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Builds the network of a sample (network_sample). Its box: each of its six faces enters the
// triangulation as a fictitious wall sphere whose surface is the face plane, so the cells
// between the outer particles and the faces close the sample. Cells with the top (z+) wall
// are the surface pores, open to the air through their shadow on the top plane; the other
// faces are zero-flux walls. locator (if given) receives the triangulation as the network's
// PoreLocator (a coupled run locates in each network once, at the rebuild after it).
Network build_network(const ParticleSet& particles, const NetworkOptions& opt, NetworkReport* report = nullptr,
                      std::unique_ptr<PoreLocator>* locator = nullptr);

// A pore's identity: its four vertices, particle ids and walls (-1 - face), sorted. A pore
// of another network with the same key is the same cell of the triangulation.
std::array<std::int64_t, 4> pore_key(const Network& net, std::size_t p);

// The pores on the sample's bottom (z-lo) wall: those whose cell has a vertex on that face
// (pore_walls), or, in a network without wall flags, the lowest pores (within 1e-9 of the
// box height of the lowest centre).
std::vector<std::uint8_t> bottom_pores(const Network& net);

// The sample's conductance between its bottom pores (bottom_pores, held at 1) and its
// surface pores with an open face (held at 0; a pore on both is open) for per-throat
// conductances g (0: no link): the Laplace problem over the pores that either end reaches
// (the others carry nothing). Flow per unit of the held difference, in g's units.
double sample_conductance(const Network& net, const std::vector<double>& g);

// The dry network's effective diffusivity through the sample, as a fraction of the free gas
// diffusivity delta: throat conductances A / L over the open throats (the links the vapour
// uses), sample_conductance G between the bottom and the surface pores, and
// D_eff / delta = G * length / area with area the box's footprint and length the distance
// between the mean heights of the two sets of pores. 0 when no path joins them.
struct SampleDiffusivity {
  double ratio = 0;     // D_eff / delta
  double length_m = 0;  // between the mean heights of the bottom and the surface pores
  double area_m2 = 0;   // the box's footprint
};
SampleDiffusivity dry_effective_diffusivity(const Network& net);


// Entry pressure of a throat of entry radius r: 2 gamma / r (inscribed, spherical meniscus)
// or gamma / r (msp, prismatic convention); infinite for a closed throat (r = 0).
double entry_pressure(EntryRadius m, double radius, double surface_tension);

}  // namespace poredry
