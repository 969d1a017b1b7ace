#pragma once
// The TOML run configuration (DESIGN.md section 7). Every key is documented in one table
// (config.cpp); unknown keys and impossible values are errors naming the key, with a
// suggestion.
#include <string>

#include "poredry/coupling.hpp"
#include "poredry/drying.hpp"
#include "poredry/network.hpp"

namespace poredry {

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
