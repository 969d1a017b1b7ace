#pragma once
// Capillary forces on the particles from a filling state (docs/theory.md §7): the fluid
// pressure of every pore on the sphere sectors inside it, plus the pressure jump carried
// by every interface face (liquid | gas, liquid | air at the open top), shared among the
// face's spheres by contact-line arc length (Yuan & Chareyre's form). Knows the network
// and the particles, nothing of how the pressures came about.
#include <array>
#include <cstdint>
#include <vector>

#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry {

struct CapillaryForces {
  std::vector<Vec3> particle;  // N, newtons, in the order of the ParticleSet
  std::array<Vec3, 6> wall{};  // box faces x- x+ y- y+ z- z+, newtons
};

// The geometry of every pore face (normals, sectors, contact-line shares, the pore across),
// computed once for a network; each state is then one pass over the faces.
class CapillaryForceModel {
 public:
  CapillaryForceModel(const Network& net, const ParticleSet& particles);
  ~CapillaryForceModel();
  CapillaryForces evaluate(const std::vector<double>& pore_pressure) const;

 private:
  struct Record;
  std::size_t n_pores_, n_particles_;
  std::vector<Record> records_;
  std::vector<std::uint32_t> sphere_;
  std::vector<double> solid_, share_;
};

// pore_pressure: gauge pressure of every pore, Pa (gas 0, liquid -P_c, partial -S P_c);
// the air above the open top is at 0. The network must have been built from `particles`
// (pore.spheres holds their ids, pore.walls the box faces).
CapillaryForces capillary_forces(const Network& net, const ParticleSet& particles, const std::vector<double>& pore_pressure);

// A uniform pressure on the upper surface of a packing, as a frictionless flexible membrane
// laid over it passes it on (the load of an oedometer's top, the dry comparison of a coupled
// run: docs/couple.md): the box section is cut into cells of side about cell_m, and each
// cell's area presses, vertically, on the particle that a probe sphere of radius probe_m,
// lowered on the cell's centre, touches first. The probe is the membrane's stiffness: it
// bridges the hollows of the surface narrower than itself (probe 0: every vertical line
// loads the first particle it meets, and in a random packing some reach many layers deep
// through the gaps). Vertical only: over the surface the membrane's horizontal pushes cancel,
// and the box's side walls carry what they would not. The forces sum to -pressure x the
// loaded area; a cell above no particle (the probe would reach the bottom) carries none.
struct TopPressureLoad {
  std::vector<Vec3> force;            // N, in the order of the ParticleSet
  double loaded_area_fraction = 0;    // of the box section: 1 unless the packing has holes
};
TopPressureLoad top_pressure_forces(const ParticleSet& ps, double pressure_Pa, double cell_m, double probe_m);

}  // namespace poredry
