#pragma once
// Subcommands of the `poredry` executable. Each registers its options on the CLI11 app
// and returns the function to run once the command line is parsed.
#include <mpi.h>

#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "poredry/config.hpp"
#include "poredry/network.hpp"
#include "poredry/particles.hpp"

namespace poredry {
class LiggghtsSession;
struct DemParameters;
}  // namespace poredry

namespace poredry::cli {

using Command = std::function<int(MPI_Comm)>;

Command add_pack(CLI::App& app);
Command add_network(CLI::App& app);
Command add_dry(CLI::App& app);
Command add_config(CLI::App& app);
Command add_couple(CLI::App& app);
Command add_scene(CLI::App& app);
Command add_load(CLI::App& app);

// Prints on rank 0 only.
bool is_root(MPI_Comm comm);

// The sample of a dump that `network`, `dry` and `scene` build on (network_sample with the
// config's [network] top), saying where its top is; warns when a lid at the box top leaves
// more than a particle diameter of headspace that the network would fill with liquid.
ParticleSet read_sample(const std::string& dump, const NetworkOptions& opt, int frame = -1);

// run_state.cpp: what dry and couple share about a run.
// The drying options as run (`o` with model = "auto" resolved): summary.json records them,
// a resume must match them.
nlohmann::json drying_options_json(const RunConfig& cfg, const DryingOptions& o);
// Throws, naming the first key whose value differs between a checkpoint and this config.
void check_same_options(const std::string& checkpoint, const std::string& then_json, const nlohmann::json& now);
// Copies the rows of an earlier session's CSV (its .tmp if that session was killed) whose
// first column is <= last into `out`, without the header.
void keep_rows_until(const std::string& csv_path, long long last, std::FILE* out);

// The output folder of a run: created; refused when it holds one of the inputs (an output
// of the same name would replace it, e.g. a pack's own summary.json); locked for the run so
// that a second run into it stops at once instead of mixing its files with this one's.
class OutputFolder {
 public:
  OutputFolder(const std::string& out, const std::vector<std::string>& inputs);
  ~OutputFolder();
  OutputFolder(const OutputFolder&) = delete;
  OutputFolder& operator=(const OutputFolder&) = delete;

 private:
  int lock_fd_ = -1;
  std::string created_;  // the folder, if this run made it: removed if it holds only the lock
};

// A text file written line by line whose every write is checked: a full disk ends the run
// with an error, never with a file cut short under its final name.
class CheckedFile {
 public:
  explicit CheckedFile(std::string path);  // creates (truncates) path
  ~CheckedFile();
  void write(const std::string& text);
  void flush();
  void close();  // flushes, closes, checks; idempotent
  void rename(const std::string& to);  // the open file takes another name (messages follow it)
  std::FILE* get() { return f_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::FILE* f_ = nullptr;
};

// Renames, throwing with both names on failure.
void rename_file(const std::string& from, const std::string& to);

// Rank 0's error message (empty: none) thrown as poredry::Error on every rank, so that a
// check only rank 0 can make stops all ranks together.
void throw_on_any_rank(MPI_Comm comm, const std::string& root_error);

// SIGINT and SIGTERM (what `timeout`, batch schedulers and mpirun send) both ask the run to
// stop at the next step with its results saved; the signal number, or 0.
void catch_stop_signals();
void restore_stop_signals();
int stop_signal();
// A file named STOP in the output folder asks the same (removed when seen): the way to stop a
// run under mpirun, whose Ctrl-C ends the job before the ranks can save.
bool stop_file_seen(const std::string& out);

// dem_session.cpp: what `couple` and `load` share.
// The DEM's material and relaxation threshold, from the script's variables (collective).
DemParameters dem_parameters(LiggghtsSession& dem);
// Refuses a path or name that LIGGGHTS' command parser would read as its own syntax.
void check_liggghts_text(const std::string& what, const std::string& text);
// The same for --out and every --var NAME VALUE pair (and refuses an odd count).
void check_liggghts_arguments(const std::string& out, const std::vector<std::string>& vars);

}  // namespace poredry::cli
