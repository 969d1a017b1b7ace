#pragma once
// The TOML run configuration (docs/formats.md). Every key is documented in one table
// (config.cpp); unknown keys and impossible values are errors naming the key, with a
// suggestion.
#include <map>
#include <vector>
#include <string>

#include "poredry/coupling.hpp"
#include "poredry/drying.hpp"
#include "poredry/network.hpp"

namespace poredry {

struct RunConfig {
  DryingOptions drying;
  NetworkOptions network;  // used when the network is built from a dump
  CouplingOptions coupling;
  // "table.key" -> "file:line" of every key the file set (the others are at their defaults)
  std::map<std::string, std::string> given;
  // where the entry pressures of the drying come from: "config" (the network is built with
  // cfg.network), "network file" (read, its recorded physics adopted) or "network file
  // (not recorded)" (a file from another tool: its pressures, the method unknown)
  std::string entry_pressures_from = "config";
  // keys the file sets that the chosen mode or physics never reads, each as "file:line: [table]
  // key = ...: why" (the commands print them as warnings)
  std::vector<std::string> unused_keys;
};

RunConfig load_config(const std::string& path);
// Levenshtein distance: the "did you mean" of config keys and command-line options.
std::size_t edit_distance(const std::string& a, const std::string& b);
RunConfig parse_config(const std::string& text, const std::string& source);
// A network file holds its entry pressures and records the entry-radius method and the
// surface tension they were computed with (attributes option.entry_radius and
// option.surface_tension_N_m). The file is the truth for a network read back: its recorded
// values replace the config's defaults (so the Kelvin effect and the forces use the same
// surface tension as the entry pressures), and a config key that sets another value is
// refused with both values named. A file that records nothing keeps the config's surface
// tension for everything but its own entry pressures (a warning says so).
void adopt_network_physics(RunConfig& cfg, const Network& net, const std::string& network_path);

// A complete config with every key at its default and its documentation as comments.
std::string default_config_toml();
// The same reference as Markdown, one table per config table (docs/config-keys.md is this text).
std::string default_config_markdown();

}  // namespace poredry
