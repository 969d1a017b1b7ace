#include "exit_report.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>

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

void watch_log(const std::string& log_path) {
  static const bool installed = (std::atexit(report) == 0);
  (void)installed;
  g_log = log_path;
}
void unwatch_log() { g_log.clear(); }

}  // namespace poredry::liggghts_detail
