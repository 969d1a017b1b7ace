// What `poredry dry` and `poredry couple` share about their runs: the options a summary
// records and a resume must match, and the rows of a curve kept when a run resumes.
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/file.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "commands.hpp"
#include "poredry/error.hpp"

namespace poredry::cli {

// Options a mode or physics does not read are left out (they were recorded as 0, a value
// that reads as a setting); check_same_options accepts that 0 of older checkpoints.
nlohmann::json drying_options_json(const RunConfig& cfg, const DryingOptions& o) {
  nlohmann::json j = {{"temperature_K", o.temperature_K},
                      {"pressure_Pa", o.pressure_Pa},
                      {"relative_humidity", o.relative_humidity},
                      {"vapour_pressure_Pa", o.saturation_pressure()},
                      {"surface_tension_N_m", o.surface_tension_N_m},
                      {"density_kg_m3", o.liquid_density_kg_m3},
                      {"diffusivity_m2_s", o.diffusivity_m2_s},
                      {"molar_mass_kg_kmol", o.molar_mass_kg_kmol},
                      {"gas_constant_J_kmol_K", o.gas_constant_J_kmol_K},
                      {"stefan", o.stefan},
                      {"meniscus", to_string(o.meniscus)},
                      {"boundary_layer", to_string(o.boundary_layer)},
                      {"boundary_layer_thickness_m", o.boundary_layer_thickness_m},
                      {"boundary_layer_cell_size_m", o.boundary_layer_cell_size_m},
                      {"solver_mode", to_string(o.mode)},
                      {"jumps_per_solve", o.jumps_per_solve},
                      {"full_solver", to_string(o.full_solver)},
                      {"amg_ranks", o.amg_ranks},
                      {"entry_radius", cfg.entry_pressures_from == "network file (not recorded)"
                                           ? std::string("not recorded")
                                           : to_string(cfg.network.entry_radius)},
                      {"entry_pressures_from", cfg.entry_pressures_from},
                      {"physics_model", o.auto_physics ? "auto" : "paper"},
                      {"kelvin", o.kelvin},
                      {"gravity", o.gravity},
                      {"viscosity", o.viscosity},
                      {"heat", o.heat}};
  if (o.mode == SolverMode::local || o.mode == SolverMode::compensated) j["local_hops"] = o.local_hops;
  if (o.mode == SolverMode::local) j["full_solve_every"] = o.full_solve_every;
  if (o.mode == SolverMode::compensated) j["held_flux_tolerance"] = o.held_flux_tolerance;
  if (o.full_solver == FullSolver::amg) j["amg_flux_tolerance"] = o.amg_flux_tolerance;
  if (o.gravity) j["gravity_m_s2"] = o.gravity_m_s2;
  if (o.viscosity) j["viscosity_Pa_s"] = o.liquid_viscosity_Pa_s;
  if (o.heat) {
    j["heat_W_m_K_air_solid_liquid"] = {o.air_conductivity_W_m_K, o.solid_conductivity_W_m_K,
                                        o.liquid_conductivity_W_m_K};
    j["latent_heat_J_kg"] = o.latent_heat_J_kg;
    j["heat_bottom"] = to_string(o.heat_bottom);
    // only when set: a checkpoint of the exact heat model from before the key still resumes
    if (o.held_temperature_tolerance > 0) j["held_temperature_tolerance"] = o.held_temperature_tolerance;
    if (o.heat_bottom == HeatBottom::temperature) j["heat_bottom_value"] = o.bottom_temperature_K;
    if (o.heat_bottom == HeatBottom::flux) j["heat_bottom_value"] = o.bottom_heat_flux_W_m2;
  }
  return j;
}

void check_same_options(const std::string& checkpoint, const std::string& then_json, const nlohmann::json& now) {
  const auto then = nlohmann::json::parse(then_json, nullptr, false);
  if (then.is_discarded() || !then.is_object())
    throw Error(fmt::format("{}: attribute 'options' is not the JSON object poredry writes (damaged checkpoint)", checkpoint));
  // what older versions recorded for an option the mode does not read (now left out)
  auto unused_placeholder = [](const nlohmann::json& v) {
    return (v.is_number() && v.get<double>() == 0.0) || (v.is_array() && v.empty()) || v == "adiabatic";
  };
  for (auto it = then.begin(); it != then.end(); ++it) {
    if (!now.contains(it.key()) && unused_placeholder(it.value())) continue;
    if (!now.contains(it.key()) || now[it.key()] != it.value()) {
      const bool network = it.key() == "network_fingerprint";
      throw Error(fmt::format("{}: the run used {} = {}, this {} has {}: resume with the same {}", checkpoint, it.key(),
                              it.value().dump(), network ? "network" : "config",
                              now.contains(it.key()) ? now[it.key()].dump() : "nothing",
                              network ? "DUMP or --network" : "--config"));
    }
  }
  // keys added since, with the value every run before them had (amg_flux_tolerance: the amg
  // solves stopped at 1e-6 of the drive, as the factor's runs record it; amg_ranks: one process)
  static const std::map<std::string, nlohmann::json> implied = {{"amg_flux_tolerance", 0.0},   {"amg_ranks", 1},
                                                                 {"force_ramp_steps", 400},     {"max_rebuilds_per_event", 100},
                                                                 {"rebuild_ramp_steps", 400}};
  for (auto it = now.begin(); it != now.end(); ++it)
    if (!then.contains(it.key())) {
      const auto old = implied.find(it.key());
      if (old != implied.end() && old->second == it.value()) continue;
      throw Error(fmt::format("{}: the checkpoint does not record {} (written by another version of poredry): start "
                              "the run again without --resume",
                              checkpoint, it.key()));
    }
}

void keep_rows_until(const std::string& csv_path, long long last, std::FILE* out) {
  const std::string src = std::filesystem::exists(csv_path + ".tmp") ? csv_path + ".tmp" : csv_path;
  std::ifstream in(src);
  if (!in) throw Error(fmt::format("{}: the curve of the run to resume is missing", csv_path));
  std::string line;
  std::getline(in, line);  // header: written anew
  long long kept = 0, row = 1;
  while (std::getline(in, line)) {
    ++row;
    const auto comma = line.find(',');
    if (comma == std::string::npos) break;  // a row cut short by a kill
    long long step = 0;
    const auto [end, ec] = std::from_chars(line.data(), line.data() + comma, step);
    if (ec != std::errc() || end != line.data() + comma)
      throw Error(fmt::format("{}:{}: '{}' is not a step number: the curve of the run to resume is damaged", src, row,
                              line.substr(0, comma)));
    if (step > last) break;
    kept = step;
    if (std::fprintf(out, "%s\n", line.c_str()) < 0) throw Error(fmt::format("{}: write failed (disk full?)", csv_path));
  }
  if (kept < last)
    throw Error(fmt::format("{}: the curve ends at step {}, the checkpoint is at step {}: they are not of one run "
                            "(start again without --resume)",
                            src, kept, last));
}

namespace fs = std::filesystem;

OutputFolder::OutputFolder(const std::string& out, const std::vector<std::string>& inputs) {
  std::error_code ec;
  for (const auto& in : inputs) {
    if (in.empty() || !fs::exists(in, ec)) continue;
    // the input as named and, through any links, the file itself: either in --out could be
    // replaced by an output
    const fs::path target = fs::canonical(in, ec);
    for (const fs::path& named : {fs::path(in), target}) {
      if (named.empty()) continue;
      const fs::path folder = fs::is_directory(named, ec) ? named : fs::absolute(named).parent_path();
      if (fs::equivalent(folder, out, ec))
        throw Error(fmt::format("--out {}: holds the input {}{}; the run's outputs (summary.json, drying.csv, ...) "
                                "would sit among its inputs and could replace them: choose another --out",
                                out, in, named == target && target != fs::absolute(in) ? fmt::format(" (a link to {})", target.string()) : ""));
    }
  }
  // an output's name taken by a folder would fail its rename at the very end, after the run
  for (const char* name : {"summary.json", "drying.csv", "snapshots.h5", "checkpoint.h5", "coupling.csv", "events.h5",
                           "checkpoint.restart", "network.h5"})
    if (fs::is_directory(fs::path(out) / name, ec))
      throw Error(fmt::format("--out {}: {} there is a folder, and the run writes a file of that name: move it away or "
                              "choose another --out",
                              out, name));
  // refused above, a new --out is not made at all
  if (!fs::exists(out, ec)) created_ = out;
  fs::create_directories(out, ec);
  if (ec) throw Error(fmt::format("{}: cannot create the output folder: {}", out, ec.message()));
  const std::string lock = out + "/.poredry.lock";
  lock_fd_ = ::open(lock.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) throw Error(fmt::format("{}: cannot create the lock file: {}", lock, std::strerror(errno)));
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw Error(fmt::format("--out {}: another poredry run is writing into this folder; wait for it to end or "
                            "choose another --out",
                            out));
  }
}

OutputFolder::~OutputFolder() {
  // a folder this run made and wrote nothing into (refused after the lock) is removed again,
  // while the lock is held: no other run can be writing into it
  std::error_code ec;
  if (!created_.empty() && lock_fd_ >= 0) {
    std::size_t entries = 0;
    for (auto it = fs::directory_iterator(created_, ec); !ec && it != fs::directory_iterator(); it.increment(ec))
      ++entries;
    if (!ec && entries == 1) {
      fs::remove(created_ + "/.poredry.lock", ec);
      if (!ec) fs::remove(created_, ec);
    }
  }
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the lock; the empty file stays (removing it would race)
}

CheckedFile::CheckedFile(std::string path) : path_(std::move(path)) {
  // a new file, never through whatever is there (a link planted under this temporary name
  // would have the run write into its target)
  std::error_code ec;
  fs::remove(path_, ec);
  const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) throw Error(fmt::format("{}: cannot create the file: {}", path_, std::strerror(errno)));
  f_ = ::fdopen(fd, "w");
  if (!f_) {
    ::close(fd);
    throw Error(fmt::format("{}: cannot create the file: {}", path_, std::strerror(errno)));
  }
}

CheckedFile::~CheckedFile() {
  if (f_) std::fclose(f_);
}

void CheckedFile::write(const std::string& text) {
  if (!f_) throw Error(fmt::format("{}: written after it was closed", path_));
  if (std::fwrite(text.data(), 1, text.size(), f_) != text.size() || std::ferror(f_))
    throw Error(fmt::format("{}: write failed: {} (disk full?)", path_, std::strerror(errno)));
}

void CheckedFile::flush() {
  if (f_ && std::fflush(f_) != 0)
    throw Error(fmt::format("{}: write failed: {} (disk full?)", path_, std::strerror(errno)));
}

void CheckedFile::close() {
  if (!f_) return;
  std::FILE* f = f_;
  f_ = nullptr;
  const bool bad = std::fflush(f) != 0 || std::ferror(f);
  if (std::fclose(f) != 0 || bad)
    throw Error(fmt::format("{}: write failed: {} (disk full?)", path_, std::strerror(errno)));
}

void CheckedFile::rename(const std::string& to) {
  rename_file(path_, to);
  path_ = to;
}

void rename_file(const std::string& from, const std::string& to) {
  std::error_code ec;
  fs::rename(from, to, ec);
  if (ec) throw Error(fmt::format("cannot rename {} to {}: {}", from, to, ec.message()));
}

void throw_on_any_rank(MPI_Comm comm, const std::string& root_error) {
  long long n = static_cast<long long>(root_error.size());
  MPI_Bcast(&n, 1, MPI_LONG_LONG, 0, comm);
  if (n == 0) return;
  std::string msg = root_error;
  msg.resize(static_cast<std::size_t>(n));
  MPI_Bcast(msg.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
  throw Error(msg);
}

namespace {
volatile std::sig_atomic_t g_stop_signal = 0;
void on_stop_signal(int sig) { g_stop_signal = sig; }
// SIGUSR1 too: mpirun forwards it to every rank at once (it turns Ctrl-C into SIGTERM only
// after odls_base_sigkill_timeout, and SIGKILL as long again after that), and batch
// schedulers send it before a time limit
constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGUSR1};
struct sigaction g_old[3] {};
sigset_t stop_set() {
  sigset_t set;
  sigemptyset(&set);
  for (int sig : kStopSignals) sigaddset(&set, sig);
  return set;
}
// a stop signal that waits, blocked, for this thread to look (zero timeout)
void take_pending() {
  const sigset_t set = stop_set();
  const timespec now{0, 0};
  siginfo_t info;
  const int sig = sigtimedwait(&set, &info, &now);
  if (sig > 0) g_stop_signal = sig;
}
}  // namespace

// The signals are blocked in this (the main) thread: a handler that runs here interrupts
// whatever system call MPI is in, and under mpirun that left two ranks in different
// collectives (rank 0 sending a halo, rank 1 in an allreduce, both forever). Blocked, they
// wait to be taken at the next check, or run the handler in one of MPI's own helper threads.
void catch_stop_signals() {
  g_stop_signal = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sa.sa_flags = SA_RESTART;
  sigemptyset(&sa.sa_mask);
  for (int k = 0; k < 3; ++k) sigaction(kStopSignals[k], &sa, &g_old[k]);
  const sigset_t set = stop_set();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

void restore_stop_signals() {
  take_pending();  // one that came after the last check is not lost to the default action
  for (int k = 0; k < 3; ++k) sigaction(kStopSignals[k], &g_old[k], nullptr);
  const sigset_t set = stop_set();
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
}

int stop_signal() {
  if (!g_stop_signal) take_pending();
  return g_stop_signal;
}

bool stop_file_seen(const std::string& out) {
  std::error_code ec;
  if (!fs::exists(out + "/STOP", ec)) return false;
  fs::remove(out + "/STOP", ec);
  return true;
}

}  // namespace poredry::cli
