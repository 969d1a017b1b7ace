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

}  // namespace poredry
