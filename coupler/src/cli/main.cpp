// poredry: pore-scale drying of particle aggregates, coupled with LIGGGHTS.
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <map>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "poredry/config.hpp"
#include "poredry/error.hpp"
#include "poredry/io.hpp"

namespace poredry::cli {
bool is_root(MPI_Comm comm) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  return rank == 0;
}
}  // namespace poredry::cli

// "did you mean" for an unknown option, as the config keys have: the closest option of the
// subcommand given (edit distance at most 3, ties to the first)
void suggest_options(CLI::App& app, int argc, char** argv) {
  CLI::App* sub = nullptr;
  for (int i = 1; i < argc && !sub; ++i)
    for (auto* s : app.get_subcommands({}))
      if (s->get_name() == argv[i]) sub = s;
  if (!sub) return;
  std::vector<std::string> names;
  for (const auto* o : sub->get_options())
    for (const auto& n : o->get_lnames()) names.push_back("--" + n);
  for (int i = 1; i < argc; ++i) {
    const std::string arg = std::string(argv[i]).substr(0, std::string(argv[i]).find('='));
    if (arg.rfind("--", 0) != 0 || std::find(names.begin(), names.end(), arg) != names.end()) continue;
    std::string best;
    std::size_t best_d = 4;
    for (const auto& n : names) {
      const std::size_t d = poredry::edit_distance(arg, n);
      if (d < best_d) best_d = d, best = n;
    }
    if (!best.empty()) std::fprintf(stderr, "poredry %s: unknown option %s; did you mean %s?\n", sub->get_name().c_str(), arg.c_str(), best.c_str());
  }
}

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
  register_cmd(poredry::cli::add_load);
  register_cmd(poredry::cli::add_scene);

  int rc = 0;
  try {
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      rc = root ? app.exit(e) : (e.get_exit_code() == 0 ? 0 : 2);
      if (root && dynamic_cast<const CLI::ExtrasError*>(&e)) suggest_options(app, argc, argv);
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
