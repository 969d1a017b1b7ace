#pragma once
// Driving LIGGGHTS through its library interface. This header names no LIGGGHTS type:
// only coupler/src/liggghts/ includes LIGGGHTS headers.
#include <mpi.h>

#include <cstdint>
#include <map>
#include <string>

#include "poredry/particles.hpp"

namespace poredry {

// A packing run: the physics script (liggghts_inputs/pack.in) plus the generated size
// distribution, driven with variables that poredry computes from the options.
struct PackingRun {
  std::string script;        // the LIGGGHTS input script
  std::string out_dir;       // where the dump, restart and log go
  SizeDistribution distribution;
  std::int64_t particles = 2000;
  double box_edge = 0;       // m, cube
  double density = 2500;     // kg/m^3
  int seed = 1;
  bool screen = true;        // LIGGGHTS' own screen output (thermo, [pack] lines)
  std::map<std::string, std::string> variables;  // more index variables for the script
};

struct PackingOutcome {
  std::string dump_path;
  std::string restart_path;
  std::string log_path;
  double kinetic_energy = 0;    // J, at the end
  double ke_threshold = 0;      // J
  std::int64_t steps = 0;
};

// Runs on every rank of `comm` (LIGGGHTS' own domain decomposition). Throws poredry::Error
// for what can be checked before LIGGGHTS starts; a LIGGGHTS ERROR ends the program.
PackingOutcome run_packing(const PackingRun& run, MPI_Comm comm);

// The smallest prime >= n (LIGGGHTS wants prime seeds above 10000).
int next_prime(int n);

}  // namespace poredry
