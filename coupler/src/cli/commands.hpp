#pragma once
// Subcommands of the `poredry` executable. Each registers its options on the CLI11 app
// and returns the function to run once the command line is parsed.
#include <mpi.h>

#include <cstdio>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "poredry/config.hpp"

namespace poredry::cli {

using Command = std::function<int(MPI_Comm)>;

Command add_pack(CLI::App& app);
Command add_network(CLI::App& app);
Command add_dry(CLI::App& app);
Command add_config(CLI::App& app);
Command add_couple(CLI::App& app);
Command add_scene(CLI::App& app);

// Prints on rank 0 only.
bool is_root(MPI_Comm comm);

// run_state.cpp: what dry and couple share about a run.
const char* solver_mode_name(SolverMode m);
// The drying options as run (`o` with model = "auto" resolved): summary.json records them,
// a resume must match them.
nlohmann::json drying_options_json(const RunConfig& cfg, const DryingOptions& o);
// Throws, naming the first key whose value differs between a checkpoint and this config.
void check_same_options(const std::string& checkpoint, const std::string& then_json, const nlohmann::json& now);
// Copies the rows of an earlier session's CSV (its .tmp if that session was killed) whose
// first column is <= last into `out`, without the header.
void keep_rows_until(const std::string& csv_path, long long last, std::FILE* out);

}  // namespace poredry::cli
