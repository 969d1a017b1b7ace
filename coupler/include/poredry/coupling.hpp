#pragma once
// A running LIGGGHTS simulation seen from poredry: positions and radii gathered by atom
// tag, forces applied through the user's `fix ID all external pf/callback 1 1`. This header
// names no LIGGGHTS type; only coupler/src/liggghts/ includes LIGGGHTS headers.
#include <mpi.h>

#include <memory>
#include <string>
#include <vector>

#include "poredry/particles.hpp"

namespace poredry {

class LiggghtsSession {
 public:
  // Opens LIGGGHTS on `comm`, runs `before` (commands, e.g. index variables) and then
  // `script` (which defines the external fix `fix_id` and does not run after it), and
  // registers the force callback on that fix. Collective.
  LiggghtsSession(MPI_Comm comm, const std::string& script, const std::string& fix_id, const std::string& log_path,
                  bool screen, const std::vector<std::string>& before = {});
  ~LiggghtsSession();
  LiggghtsSession(const LiggghtsSession&) = delete;
  LiggghtsSession& operator=(const LiggghtsSession&) = delete;

  // All particles on rank 0 (sorted by id; box = the simulation box), empty elsewhere. Collective.
  ParticleSet gather() const;
  // Forces [N] per particle id (ids[i] -> force[i]); every rank passes the same arrays.
  // They act, unchanged, at every step of the following runs. Collective.
  void set_forces(const std::vector<std::int64_t>& ids, const std::vector<Vec3>& force);
  // Runs `steps` DEM steps. Collective.
  void run(long steps);
  // Runs one LIGGGHTS command on all ranks (for tests and scripts). Collective.
  void command(const std::string& cmd);
  // The total force LIGGGHTS holds on each atom after the last step (pair + walls + the
  // external fix), by id, on rank 0. Collective.
  ParticleSet gather_forces(std::vector<Vec3>& force) const;
  long timestep() const;
  double dt() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace poredry
