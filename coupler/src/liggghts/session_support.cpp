#include "session_support.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <vector>

#include <liggghts/library.h>

#include "poredry/error.hpp"

namespace poredry::liggghts_detail {
namespace {
std::string g_log;
void report() {
  if (g_log.empty()) return;
  std::ifstream log(g_log);
  std::string line, error;
  while (std::getline(log, line))
    if (line.rfind("ERROR", 0) == 0) error = line;
  std::fprintf(stderr, "poredry: error: LIGGGHTS stopped: %s\n  (full log: %s)\n",
               error.empty() ? "no ERROR line in its log" : error.c_str(), g_log.c_str());
}
}  // namespace

void* open(MPI_Comm comm, const std::string& log_path, bool screen) {
  std::vector<std::string> args = {"liggghts", "-log", log_path, "-echo", "none"};
  if (!screen) {
    args.push_back("-screen");
    args.push_back("/dev/null");
  }
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  void* handle = nullptr;
  lammps_open(static_cast<int>(argv.size()), argv.data(), comm, &handle);
  if (!handle) throw Error("LIGGGHTS could not be started (lammps_open failed)");
  return handle;
}

void watch_log(const std::string& log_path) {
  static const bool installed = (std::atexit(report) == 0);
  (void)installed;
  g_log = log_path;
}
void unwatch_log() { g_log.clear(); }

}  // namespace poredry::liggghts_detail
