#pragma once
// Driving LIGGGHTS through its library interface. This header names no LIGGGHTS type:
// only coupler/src/liggghts/ includes LIGGGHTS headers.
#include <mpi.h>

#include <cstdint>
#include <map>
#include <memory>
#include <vector>
#include <string>

#include "poredry/coupling.hpp"
#include "poredry/particles.hpp"

namespace poredry {

// A packing run: the physics script (liggghts_inputs/pack.in) plus the generated size
// distribution, driven with variables that poredry computes from the options.
struct PackingRun {
  std::string script;        // the LIGGGHTS input script
  std::string out_dir;       // where the dump, restart and log go
  SizeDistribution distribution;
  std::int64_t particles = 2000;
  // the cubic box holds the particles at this solid fraction (before compaction): its edge
  // is (N <V> / phi)^(1/3)
  double target_solid_fraction = 0.62;
  double density = 2500;     // kg/m^3
  DemMaterial material;
  int seed = 1;
  bool screen = true;        // LIGGGHTS' own screen output (thermo, [pack] lines)
  // the compaction ends when the relaxed packing carries this pressure (pair virial), Pa
  double target_pressure_Pa = 200.0;
  double gravity_m_s2 = 9.81;  // along -z once the lid is removed
  std::map<std::string, std::string> variables;  // more index variables for the script
};

struct PackingOutcome {
  std::string dump_path;
  std::string restart_path;
  std::string log_path;
  double kinetic_energy = 0;    // J, at the end
  double ke_threshold = 0;      // J
  // how the lid-free settle ended: "light damping" (below the threshold by itself), or
  // "coupling damping after a creep plateau at check K" / "... after every check of light
  // damping" (the creep stopped with the coupled runs' damping, see pack.in)
  std::string settled_by;
  std::int64_t steps = 0;
  // at the end of the compaction (lid on) and at the end (lid off, settled under gravity)
  double compacted_pressure_Pa = 0, compacted_contacts_per_particle = 0;
  double jam_pressure_Pa = 0;  // when the jam was confirmed, before the unloading in the lid
  double pressure_Pa = 0, contacts_per_particle = 0;
  double growth_factor = 1;  // the radii at the end of the compaction over the target radii
  double box_edge = 0;       // m
  // the compaction ended on its pressure criterion: a relaxed packing that carries the
  // target load is solid-like (contacts per particle are reported beside it)
  bool jammed = false;
  // how the compaction loop ended (pack.in's jam_state): "increments ran out", "confirmed"
  // (the pressure held over a check), "confirmation checks used" (still above the target)
  std::string compaction_end;
};

// The cube edge that holds `particles` of `distribution` at solid fraction phi, m.
double packing_box_edge(const SizeDistribution& distribution, std::int64_t particles, double solid_fraction);
// Rayleigh time of a sphere of radius r [m] (density kg/m^3, Young's modulus Pa): the time
// step scale of Hertzian contacts.
double rayleigh_time(double r, double density, double youngs, double poisson);

// Runs on every rank of `comm` (LIGGGHTS' own domain decomposition). Throws poredry::Error
// for what can be checked before LIGGGHTS starts; a LIGGGHTS ERROR ends the program.
PackingOutcome run_packing(const PackingRun& run, MPI_Comm comm);

// A running LIGGGHTS simulation seen from poredry: positions and radii gathered by atom
// tag, forces applied through the user's `fix ID all external pf/callback 1 1`; the DEM
// backend of a coupled run.
class LiggghtsSession : public DemBackend {
 public:
  // Opens LIGGGHTS on `comm`, runs `before` (commands, e.g. index variables) and then
  // `script` (which defines the external fix `fix_id` and does not run after it), and
  // registers the force callback on that fix. Collective.
  LiggghtsSession(MPI_Comm comm, const std::string& script, const std::string& fix_id, const std::string& log_path,
                  bool screen, const std::vector<std::string>& before = {});
  ~LiggghtsSession() override;
  LiggghtsSession(const LiggghtsSession&) = delete;
  LiggghtsSession& operator=(const LiggghtsSession&) = delete;

  bool is_root() const override;
  void on_root(const std::function<void()>& f) override;
  std::int64_t broadcast(std::int64_t value) override;
  // All particles on rank 0 (sorted by id; box = the simulation box), empty elsewhere.
  ParticleSet gather() override;
  // Forces [N] per particle id (ids[i] -> force[i]), rank 0's arrays. They act, unchanged,
  // at every step of the following runs.
  void set_forces(const ForceField& field) override;
  // The same, acting at once and everywhere (ids[i] -> force[i]).
  void set_forces(const std::vector<std::int64_t>& ids, const std::vector<Vec3>& force);
  void run(long steps) override;
  double kinetic_energy() override;
  // The kinetic energy below which `poredry pack` calls a packing at rest, for these
  // particles: 0.5 N m_mean v^2 with v 1e-5 smallest radii per Rayleigh time of the smallest
  // (its density from its mass). For a script that defines no ke_threshold. Collective.
  double quiet_kinetic_energy(const DemMaterial& material);
  long timestep() const override;
  // Runs one LIGGGHTS command on all ranks (for tests and scripts). Collective.
  void command(const std::string& cmd);
  // The total force LIGGGHTS holds on each atom after the last step (pair + walls + the
  // external fix), by id, on rank 0. Collective.
  ParticleSet gather_forces(std::vector<Vec3>& force) const;
  // An equal-style or index variable of the script as a number (NaN if it has none).
  double variable(const std::string& name);
  double dt() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The smallest prime >= n (LIGGGHTS wants prime seeds above 10000).
int next_prime(int n);

}  // namespace poredry
