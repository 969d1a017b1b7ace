#pragma once
// The TOML run configuration (DESIGN.md section 7). Every key is documented in one table
// (config.cpp); unknown keys and impossible values are errors naming the key, with a
// suggestion.
#include <string>

#include "poredry/drying.hpp"
#include "poredry/network.hpp"

namespace poredry {

// How `poredry couple` interleaves drying and DEM (one-way coupling: the network is that of
// the initial packing).
struct CouplingOptions {
  std::string fix_id = "capillary";  // the script's `fix ID all external pf/callback 1 1`
  int jumps_per_event = 10;          // Haines jumps between force updates
  long dem_steps_per_event = 100;    // DEM steps run with each force field
  int output_every = 1;              // save every K-th event
  double end_saturation = 0.0;       // stop when the saturation falls to this
  double end_time_s = 0.0;           // stop after this drying time (0: no limit)
  long max_events = 0;               // stop after this many events (0: no limit)
  long checkpoint_every = 0;         // events between checkpoints for --resume (0: only on Ctrl-C)
};

struct RunConfig {
  DryingOptions drying;
  NetworkOptions network;  // used when the network is built from a dump
  CouplingOptions coupling;
};

RunConfig load_config(const std::string& path);
RunConfig parse_config(const std::string& text, const std::string& source);
// A complete config with every key at its default and its documentation as comments.
std::string default_config_toml();

}  // namespace poredry
