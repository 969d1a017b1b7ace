#pragma once
// Internal to coupler/src/liggghts/: starting LIGGGHTS, and reporting how it stopped. A
// LIGGGHTS ERROR ends the process with exit() or MPI_Abort; while LIGGGHTS runs, an exit
// handler prints its ERROR line and the log path.
#include <mpi.h>

#include <string>

namespace poredry::liggghts_detail {
// lammps_open on `comm` with its log in log_path and, unless `screen`, its screen output
// sent to /dev/null (not "-screen none": LIGGGHTS 3.8 then writes to a null FILE*).
// Throws poredry::Error if LIGGGHTS does not start.
void* open(MPI_Comm comm, const std::string& log_path, bool screen);

void watch_log(const std::string& log_path);  // LIGGGHTS is about to run with this log
void unwatch_log();                           // it returned normally
}  // namespace poredry::liggghts_detail
