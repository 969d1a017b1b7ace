#include "session_support.hpp"

#include <fcntl.h>
#include <unistd.h>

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
  std::fflush(nullptr);  // LIGGGHTS' screen and log (MPI_Abort does not flush them)
  std::string line, error;
  for (const auto& path : {g_log, g_log + ".screen"}) {
    std::ifstream in(path);
    while (std::getline(in, line))
      if (line.rfind("ERROR", 0) == 0) error = line;
  }
  std::fprintf(stderr, "poredry: error: LIGGGHTS stopped: %s\n  (full log: %s)\n",
               error.empty() ? "no ERROR line in its log" : error.c_str(), g_log.c_str());
  g_log.clear();  // once, whether MPI_Abort or exit comes first
}
}  // namespace

void* open(MPI_Comm comm, const std::string& log_path, bool screen) {
  std::vector<std::string> args = {"liggghts", "-log", log_path, "-echo", "none"};
  if (!screen) {
    args.push_back("-screen");
    args.push_back(log_path + ".screen");
  }
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  void* handle = nullptr;
  lammps_open(static_cast<int>(argv.size()), argv.data(), comm, &handle);
  if (!handle) throw Error("LIGGGHTS could not be started (lammps_open failed)");
  return handle;
}

void report_abort() { report(); }

QuietStdout::QuietStdout(bool quiet) {
  if (!quiet) return;
  std::fflush(stdout);
  saved_ = ::dup(STDOUT_FILENO);
  const int sink = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  if (saved_ >= 0 && sink >= 0) ::dup2(sink, STDOUT_FILENO);
  if (sink >= 0) ::close(sink);
}

QuietStdout::~QuietStdout() {
  if (saved_ < 0) return;
  std::fflush(stdout);
  ::dup2(saved_, STDOUT_FILENO);
  ::close(saved_);
}

void watch_log(const std::string& log_path) {
  static const bool installed = (std::atexit(report) == 0);
  (void)installed;
  g_log = log_path;
}
void unwatch_log() { g_log.clear(); }

void close(void* handle, MPI_Comm comm, const std::string& log_path) {
  unwatch_log();
  if (handle) lammps_close(handle);
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  if (rank == 0) std::remove((log_path + ".screen").c_str());
}

}  // namespace poredry::liggghts_detail

// LIGGGHTS' Error::one ends the process with MPI_Abort, past every exit handler: this
// definition in the executable takes the place of the MPI library's for LIGGGHTS, reports
// the error while LIGGGHTS is watched, and aborts through the profiling interface.
extern "C" int MPI_Abort(MPI_Comm comm, int errorcode) {
  poredry::liggghts_detail::report_abort();
  return PMPI_Abort(comm, errorcode);
}
