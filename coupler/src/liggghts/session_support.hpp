#pragma once
// Internal to coupler/src/liggghts/: starting LIGGGHTS, and reporting how it stopped. A
// LIGGGHTS ERROR ends the process with exit() (Error::all, also written to the log) or
// MPI_Abort (Error::one, written to the screen only); while LIGGGHTS runs, an exit handler
// and this library's MPI_Abort (which then calls PMPI_Abort) print its ERROR line and the log path.
#include <mpi.h>

#include <string>

namespace poredry::liggghts_detail {
// lammps_open on `comm` with its log in log_path and, unless `screen`, its screen output
// sent to log_path + ".screen" (not "-screen none": LIGGGHTS 3.8 then writes to a null
// FILE*; not /dev/null: an Error::one message is written to the screen alone).
// Throws poredry::Error if LIGGGHTS does not start.
void* open(MPI_Comm comm, const std::string& log_path, bool screen);
// lammps_close, and the screen file of a run that ended normally removed (it repeats the log)
void close(void* handle, MPI_Comm comm, const std::string& log_path);

// While it lives (and `quiet`), stdout goes to /dev/null: LIGGGHTS' read_restart prints its
// format version ("version 3 8") with printf, past -screen, among poredry's own lines.
class QuietStdout {
 public:
  explicit QuietStdout(bool quiet);
  ~QuietStdout();
  QuietStdout(const QuietStdout&) = delete;
  QuietStdout& operator=(const QuietStdout&) = delete;

 private:
  int saved_ = -1;
};

void watch_log(const std::string& log_path);  // LIGGGHTS is about to run with this log
void unwatch_log();                           // it returned normally
void report_abort();                          // MPI_Abort while watched: print the ERROR line
}  // namespace poredry::liggghts_detail
