// poredry: pore-scale drying of particle aggregates, coupled with LIGGGHTS.
#include <mpi.h>

#include <cstdio>
#include <map>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/error.hpp"
#include "poredry/io.hpp"

namespace poredry::cli {
bool is_root(MPI_Comm comm) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  return rank == 0;
}
}  // namespace poredry::cli

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  MPI_Comm comm = MPI_COMM_WORLD;
  const bool root = poredry::cli::is_root(comm);
  spdlog::set_pattern("[poredry] %v");
  poredry::io::silence_hdf5_error_stacks();
  if (!root) spdlog::set_level(spdlog::level::warn);

  CLI::App app{"poredry: pore-scale drying of dense particle aggregates and the capillary forces it puts on "
               "the particles (pack with LIGGGHTS, build the pore network, dry, couple)"};
  app.set_version_flag("--version", POREDRY_VERSION);
  app.require_subcommand(1);
  std::map<CLI::App*, poredry::cli::Command> commands;
  auto register_cmd = [&](poredry::cli::Command (*add)(CLI::App&)) {
    std::size_t before = app.get_subcommands({}).size();
    auto cmd = add(app);
    commands[app.get_subcommands({})[before]] = std::move(cmd);
  };
  register_cmd(poredry::cli::add_pack);
  register_cmd(poredry::cli::add_network);
  register_cmd(poredry::cli::add_dry);
  register_cmd(poredry::cli::add_config);
  register_cmd(poredry::cli::add_couple);
  register_cmd(poredry::cli::add_scene);

  int rc = 0;
  try {
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      rc = root ? app.exit(e) : (e.get_exit_code() == 0 ? 0 : 2);
      if (rc != 0) rc = 2;
      MPI_Finalize();
      return rc;
    }
    for (auto* sub : app.get_subcommands())
      if (auto it = commands.find(sub); it != commands.end()) rc = it->second(comm);
  } catch (const poredry::Error& e) {
    if (root) std::fprintf(stderr, "poredry: error: %s\n", e.what());
    rc = 2;
  } catch (const std::exception& e) {
    if (root) std::fprintf(stderr, "poredry: internal error: %s\n", e.what());
    rc = 3;
  }
  MPI_Finalize();
  return rc;
}
