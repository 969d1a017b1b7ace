#pragma once
// File formats of docs/formats.md. Every writer writes to `path.tmp` and renames, so
// a file is either complete or absent.
#include <string>

#include <nlohmann/json.hpp>

#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry::io {

// Writes `content` to path atomically (temporary file in the same folder, then rename).
void write_text_atomic(const std::string& path, const std::string& content);
void write_json_atomic(const std::string& path, const nlohmann::json& j);

// HDF5 prints its error stack on every failed call; poredry checks every call and says what
// failed in one line, so the stacks are turned off for the whole program (call once, early,
// before any other HDF5 call: it also keeps HDF5 from closing files again at exit).
void silence_hdf5_error_stacks();

// Calls write(tmp_path), then renames tmp_path to path; removes tmp_path if write throws.
// Whatever is at tmp_path before is removed first: a symlink planted there is not written
// through.
template <class F>
void write_atomic(const std::string& path, F&& write);

// HDF5 network file: flat OpenPNM-style datasets at the root (pore.*, throat.*), scalars
// and options as root attributes.
void write_network_h5(const std::string& path, const Network& net);
Network read_network_h5(const std::string& path);

// VTK XML PolyData (ASCII) for ParaView: DIR/pores.vtp (points: volume, surface),
// DIR/throats.vtp (lines between pore centres: radius, area, entry pressure),
// DIR/particles.vtp (points: radius, id).
void write_network_vtk(const std::string& dir, const Network& net, const ParticleSet& particles);
// One saved state of a drying on the pores (points at their centres): saturation (liquid
// over volume), cluster label (-1: gas) and volume, for ParaView.
void write_pore_state_vtk(const std::string& path, const Network& net, const std::vector<double>& liquid_volume,
                          const std::vector<std::int64_t>& cluster);
// DIR/STEM.pvd: every DIR/STEM_NNNNNN.vtp there as one ParaView time series (the time is the
// number NNNNNN: the jump or the event), rebuilt from the folder so that a resumed run's
// series is whole.
void write_vtk_series(const std::string& dir, const std::string& stem);
// Particles as points with radius, id and (if given) force vector and magnitude.
void write_particles_vtk(const std::string& path, const ParticleSet& particles, const std::vector<Vec3>* force);

}  // namespace poredry::io

#include <cstdio>
#include <filesystem>

#include "poredry/error.hpp"

namespace poredry::io {
template <class F>
void write_atomic(const std::string& path, F&& write) {
  const std::string tmp = path + ".tmp";
  std::error_code gone;
  std::filesystem::remove(tmp, gone);  // a link itself, never its target
  try {
    write(tmp);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, gone);
    throw Error(path + ": cannot give the written file its name (" + tmp + "): " + ec.message());
  }
}
}  // namespace poredry::io

#include "poredry/drying.hpp"

namespace poredry::io {

// One saved state of a drying run, with the vapour problem as solved.
struct DryingSnapshot {
  std::int64_t step = 0;
  double time_s = 0, saturation = 0;
  std::vector<double> liquid_volume;
  std::vector<std::int64_t> cluster;
  VapourProblem vapour;
  // optional (--forces): capillary forces beside the state
  std::vector<std::int64_t> particle_id;
  std::vector<Vec3> particle_force;  // N x 3, newtons
  std::vector<Vec3> wall_force;      // 6 x 3, newtons (x- x+ y- y+ z- z+)
  // where the particles were when the forces were computed (for force-field plots)
  std::vector<Vec3> particle_position;  // N x 3, m
  std::vector<double> particle_radius;  // N, m
  // heat: the temperature of every pore, K (pore.temperature; absent with heat off)
  std::vector<double> temperature;
};
// DIR/snapshots.h5 (events.h5 of a coupled run): one group per saved step ("step_000042")
// holding pore.liquid_volume, pore.cluster, vapour.conns, vapour.conductance, vapour.pv,
// vapour.dirichlet (and, with forces, particle.id, particle.capillary_force,
// wall.capillary_force, particle.position, particle.radius); attributes step, time_s,
// saturation. Adds the groups to those already in `path` (a group of the same step is kept),
// creating the file if there is none; the file is replaced atomically.
void append_snapshots_h5(const std::string& path, const std::vector<DryingSnapshot>& snaps);

// A drying run's checkpoint (DIR/checkpoint.h5): the state, the jump count and what the
// run was (its options as JSON and a fingerprint of the network) so that a resume with
// another network or config is refused.
struct DryingCheckpoint {
  std::int64_t step = 0, peak_clusters = 0, n_pores = 0;
  double pore_volume_sum = 0;
  std::string options_json;
  DryingState state;
  // wall and CPU time of the drying up to this checkpoint, over every run that led to it
  // (a resumed run adds its own); 0: not recorded (a coupled run, or an older file)
  double wall_time_total_s = 0, cpu_time_total_s = 0;
  // a coupled run: the last event done, the packing at its start, and the particles its
  // current network was built from (two-way: the last rebuild)
  std::int64_t event = -1, dem_step = -1, rebuilds = 0;
  double expelled_kg = 0, initial_mass_kg = 0, initial_bulk_volume_m3 = 0;
  ParticleSet initial, network_particles;
  std::string dem_restart_fingerprint;  // of the LIGGGHTS restart written with it (file_fingerprint)
  // the vapour factor's order on that network (datasets network.pore_rank, network.layer_rank;
  // empty in an older file: found afresh)
  EliminationOrder network_order;
  // a coupled run stopped inside event + 1's relaxation (attributes in_event.*, particles
  // in_event.start.*): what CouplingState::in_event holds, field for field
  struct InEvent {
    bool active = false;
    std::int64_t relax_steps = 0, quiet_checks = 0, rebuilds = 0, n_jumps = 0, n_clusters = 0;
    double time_s = 0, saturation = 0, max_force_N = 0, net_force_N = 0, capillary_pressure_Pa = 0;
    ParticleSet start;
    std::string stop_reason;
  } in_event;
};
void write_checkpoint_h5(const std::string& path, const DryingCheckpoint& c);
DryingCheckpoint read_checkpoint_h5(const std::string& path);

}  // namespace poredry::io
