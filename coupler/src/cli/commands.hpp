#pragma once
// Subcommands of the `poredry` executable. Each registers its options on the CLI11 app
// and returns the function to run once the command line is parsed.
#include <mpi.h>

#include <functional>

#include <CLI/CLI.hpp>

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

}  // namespace poredry::cli
