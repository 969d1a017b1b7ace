#pragma once
// Internal to coupler/src/liggghts/: a LIGGGHTS ERROR ends the process with exit() or
// MPI_Abort; while LIGGGHTS runs, an exit handler prints its ERROR line and the log path.
#include <string>

namespace poredry::liggghts_detail {
void watch_log(const std::string& log_path);  // LIGGGHTS is about to run with this log
void unwatch_log();                           // it returned normally
}  // namespace poredry::liggghts_detail
