#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <fmt/format.h>
#include <liggghts/atom.h>
#include <liggghts/domain.h>
#include <liggghts/fix.h>
#include <liggghts/fix_external.h>
#include <liggghts/input.h>
#include <liggghts/variable.h>
#include <liggghts/lammps.h>
#include <liggghts/library.h>
#include <liggghts/modify.h>
#include <liggghts/update.h>

#include "poredry/error.hpp"
#include "poredry/liggghts.hpp"
#include "session_support.hpp"

namespace poredry {

struct LiggghtsSession::Impl {
  MPI_Comm comm;
  std::string log_path;
  void* handle = nullptr;
  LAMMPS_NS::LAMMPS* lmp = nullptr;
  // force per atom tag, identical on every rank (tags index it directly)
  // per atom tag (3 * (max tag + 1)), identical on every rank: the forces acting at the last
  // set_forces (from) and the new ones (to), ramped between over ramp_steps from ramp_start
  std::vector<double> from_by_tag, to_by_tag;
  std::vector<double> ref_by_tag;  // empty: forces act anywhere
  double valid_r2 = 0;
  long ramp_start = 0, ramp_steps = 0;

  double fraction(long step) const {
    if (ramp_steps <= 0) return 1.0;
    return std::clamp(static_cast<double>(step - ramp_start) / static_cast<double>(ramp_steps), 0.0, 1.0);
  }
  double acting(std::size_t t, int d, double frac) const {
    const double a = 3 * t + d < from_by_tag.size() ? from_by_tag[3 * t + d] : 0.0;
    const double b = 3 * t + d < to_by_tag.size() ? to_by_tag[3 * t + d] : 0.0;
    return a + frac * (b - a);
  }

  static void callback(void* self, LAMMPS_NS::bigint step, int nlocal, int* tag, double** x, double** fext) {
    auto* m = static_cast<Impl*>(self);
    const double frac = m->fraction(static_cast<long>(step));
    const std::size_t n = m->ref_by_tag.size() / 3;
    for (int i = 0; i < nlocal; ++i) {
      const std::size_t t = static_cast<std::size_t>(tag[i]);
      bool on = true;
      if (!m->ref_by_tag.empty()) {
        on = t < n;
        double d2 = 0;
        for (int d = 0; on && d < 3; ++d) d2 += (x[i][d] - m->ref_by_tag[3 * t + d]) * (x[i][d] - m->ref_by_tag[3 * t + d]);
        on = on && d2 <= m->valid_r2;
      }
      for (int d = 0; d < 3; ++d) fext[i][d] = on ? m->acting(t, d, frac) : 0.0;
    }
  }
};

LiggghtsSession::LiggghtsSession(MPI_Comm comm, const std::string& script, const std::string& fix_id,
                                 const std::string& log_path, bool screen, const std::vector<std::string>& before)
    : impl_(std::make_unique<Impl>()) {
  if (!std::filesystem::exists(script)) throw Error(fmt::format("{}: the LIGGGHTS input script does not exist", script));
  impl_->comm = comm;
  impl_->log_path = log_path;
  impl_->handle = liggghts_detail::open(comm, log_path, screen);
  impl_->lmp = static_cast<LAMMPS_NS::LAMMPS*>(impl_->handle);
  std::string s = script;
  liggghts_detail::watch_log(log_path);  // stays on: every later run may stop in LIGGGHTS too
  for (auto c : before) lammps_command(impl_->handle, c.data());
  {
    const liggghts_detail::QuietStdout quiet(!screen);
    lammps_file(impl_->handle, s.data());
  }
  int ifix = impl_->lmp->modify->find_fix(fix_id.c_str());
  auto fail = [&](const std::string& msg) {  // the destructor does not run for a throwing constructor
    liggghts_detail::close(impl_->handle, comm, log_path);
    impl_->handle = nullptr;
    throw Error(msg);
  };
  if (ifix < 0)
    fail(fmt::format("{}: the script defines no fix '{}': add `fix {} all external pf/callback 1 1` (or set "
                            "[coupling] fix_id)",
                            script, fix_id, fix_id));
  LAMMPS_NS::Fix* fix = impl_->lmp->modify->fix[ifix];
  if (std::strcmp(fix->style, "external") != 0)
    fail(fmt::format("{}: fix '{}' has style '{}', expected 'external' (fix {} all external pf/callback 1 1)",
                            script, fix_id, fix->style, fix_id));
  if (!impl_->lmp->atom->radius_flag)
    fail(fmt::format("{}: the atom style has no radius: the pore network needs spheres (use atom_style granular "
                     "or sphere)",
                     script));
  static_cast<LAMMPS_NS::FixExternal*>(fix)->set_callback(&Impl::callback, impl_.get());
}

LiggghtsSession::~LiggghtsSession() {
  if (impl_ && impl_->handle) liggghts_detail::close(impl_->handle, impl_->comm, impl_->log_path);
}

namespace {
template <class T>
std::vector<T> gather_to_root(MPI_Comm comm, const std::vector<T>& local, MPI_Datatype type) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  int n = static_cast<int>(local.size());
  std::vector<int> counts(size), displs(size);
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm);
  std::vector<T> all;
  if (rank == 0) {
    std::partial_sum(counts.begin(), counts.end() - 1, displs.begin() + 1);
    all.resize(std::accumulate(counts.begin(), counts.end(), 0));
  }
  MPI_Gatherv(local.data(), n, type, all.data(), counts.data(), displs.data(), type, 0, comm);
  return all;
}
}  // namespace

bool LiggghtsSession::is_root() const {
  int rank = 0;
  MPI_Comm_rank(impl_->comm, &rank);
  return rank == 0;
}

void LiggghtsSession::on_root(const std::function<void()>& f) {
  std::string msg;
  if (is_root()) try {
      f();
    } catch (const std::exception& e) {
      msg = e.what();
      if (msg.empty()) msg = "unknown error";
    }
  int len = static_cast<int>(msg.size());
  MPI_Bcast(&len, 1, MPI_INT, 0, impl_->comm);
  if (len > 0) {
    msg.resize(len);
    MPI_Bcast(msg.data(), len, MPI_CHAR, 0, impl_->comm);
    throw Error(msg);
  }
}

std::int64_t LiggghtsSession::broadcast(std::int64_t value) {
  MPI_Bcast(&value, 1, MPI_INT64_T, 0, impl_->comm);
  return value;
}

double LiggghtsSession::kinetic_energy() {
  auto* atom = impl_->lmp->atom;
  double ke = 0;
  for (int i = 0; i < atom->nlocal; ++i) {
    const double* v = atom->v[i];
    ke += 0.5 * atom->rmass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  }
  double total = 0;
  MPI_Allreduce(&ke, &total, 1, MPI_DOUBLE, MPI_SUM, impl_->comm);
  return total;
}

double LiggghtsSession::quiet_kinetic_energy(const DemMaterial& material) {
  auto* atom = impl_->lmp->atom;
  double local[3] = {0, 0, 0};         // particles, their mass (summed over the ranks)
  double smallest[2] = {HUGE_VAL, 0};  // this rank's smallest radius and that particle's mass
  for (int i = 0; i < atom->nlocal; ++i) {
    local[0] += 1, local[1] += atom->rmass[i];
    if (atom->radius[i] < smallest[0]) smallest[0] = atom->radius[i], smallest[1] = atom->rmass[i];
  }
  double total[3];
  MPI_Allreduce(local, total, 3, MPI_DOUBLE, MPI_SUM, impl_->comm);
  // the smallest particle of all ranks, and its mass from the rank that holds it
  struct {
    double r;
    int rank;
  } mine{smallest[0], 0}, least{};
  MPI_Comm_rank(impl_->comm, &mine.rank);
  MPI_Allreduce(&mine, &least, 1, MPI_DOUBLE_INT, MPI_MINLOC, impl_->comm);
  double m_small = smallest[1];
  MPI_Bcast(&m_small, 1, MPI_DOUBLE, least.rank, impl_->comm);
  if (!(total[0] > 0) || !(least.r > 0) || !(m_small > 0)) return std::nan("");
  const double density = m_small / (4.0 / 3.0 * M_PI * least.r * least.r * least.r);
  const double t_r = rayleigh_time(least.r, density, material.youngs_Pa, material.poisson);
  const double v_quiet = 1e-5 * least.r / t_r;
  return 0.5 * total[0] * (total[1] / total[0]) * v_quiet * v_quiet;
}

double LiggghtsSession::variable(const std::string& name) {
  std::string n = name;
  auto* vars = impl_->lmp->input->variable;
  if (vars->find(n.data()) < 0) return std::nan("");
  const char* text = vars->retrieve(n.data());  // index, equal, ... as text
  char* end = nullptr;
  const double v = text ? std::strtod(text, &end) : std::nan("");
  return text && end != text ? v : std::nan("");
}

ParticleSet LiggghtsSession::gather() {
  std::vector<Vec3> dummy;
  return gather_forces(dummy);
}

ParticleSet LiggghtsSession::gather_forces(std::vector<Vec3>& force) const {
  // every rank knows the box: all refuse together, none waits in the gather
  for (int d = 0; d < 3; ++d)
    if (impl_->lmp->domain->periodicity[d])
      throw Error(fmt::format("the LIGGGHTS box is periodic along {}: poredry closes the sample with a wall on every "
                              "side and cannot couple a periodic packing; use fixed boundaries (boundary f f fm, as "
                              "liggghts_inputs/couple.in sets them)",
                              "xyz"[d]));
  auto* atom = impl_->lmp->atom;
  const int n = atom->nlocal;
  std::vector<long long> tag(n);
  std::vector<double> xr(5 * n), f(3 * n);
  for (int i = 0; i < n; ++i) {
    tag[i] = atom->tag[i];
    for (int d = 0; d < 3; ++d) xr[5 * i + d] = atom->x[i][d];
    xr[5 * i + 3] = atom->radius ? atom->radius[i] : 0.0;
    xr[5 * i + 4] = atom->type[i];
    for (int d = 0; d < 3; ++d) f[3 * i + d] = atom->f[i][d];
  }
  auto tags = gather_to_root(impl_->comm, tag, MPI_LONG_LONG);
  auto all = gather_to_root(impl_->comm, xr, MPI_DOUBLE);
  auto fall = gather_to_root(impl_->comm, f, MPI_DOUBLE);
  ParticleSet ps;
  int rank = 0;
  MPI_Comm_rank(impl_->comm, &rank);
  if (rank != 0) return ps;
  std::vector<std::size_t> order(tags.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return tags[a] < tags[b]; });
  force.clear();
  for (auto k : order) {
    ps.id.push_back(tags[k]);
    ps.centre.push_back({all[5 * k], all[5 * k + 1], all[5 * k + 2]});
    ps.radius.push_back(all[5 * k + 3]);
    ps.type.push_back(static_cast<int>(all[5 * k + 4]));
    force.push_back({fall[3 * k], fall[3 * k + 1], fall[3 * k + 2]});
  }
  const auto* dom = impl_->lmp->domain;
  for (int d = 0; d < 3; ++d) {
    ps.box_lo[d] = dom->boxlo[d];
    ps.box_hi[d] = dom->boxhi[d];
  }
  ps.timestep = impl_->lmp->update->ntimestep;
  return ps;
}

void LiggghtsSession::set_forces(const std::vector<std::int64_t>& ids, const std::vector<Vec3>& force) {
  ForceField f;
  f.ids = ids;
  f.force = force;
  set_forces(f);
}

void LiggghtsSession::set_forces(const ForceField& root) {
  ForceField f = root;
  const std::int64_t n = broadcast(static_cast<std::int64_t>(f.ids.size()));
  const std::int64_t limited = broadcast(f.reference.empty() ? 0 : 1);
  f.ids.resize(n);
  f.force.resize(n);
  MPI_Bcast(f.ids.data(), static_cast<int>(n), MPI_INT64_T, 0, impl_->comm);
  MPI_Bcast(f.force.data(), static_cast<int>(3 * n), MPI_DOUBLE, 0, impl_->comm);
  MPI_Bcast(&f.ramp_steps, 1, MPI_LONG, 0, impl_->comm);
  if (limited) {
    f.reference.resize(n);
    MPI_Bcast(f.reference.data(), static_cast<int>(3 * n), MPI_DOUBLE, 0, impl_->comm);
    MPI_Bcast(&f.valid_radius, 1, MPI_DOUBLE, 0, impl_->comm);
  }
  Impl& m = *impl_;
  std::int64_t maxtag = static_cast<std::int64_t>(std::max(m.from_by_tag.size(), m.to_by_tag.size()) / 3) - 1;
  for (auto id : f.ids) maxtag = std::max(maxtag, id);
  const std::size_t size = 3 * static_cast<std::size_t>(maxtag + 1);
  // what acts now (a ramp may be under way) is where the next ramp starts
  const long now = timestep();
  const double frac = m.fraction(now);
  std::vector<double> from(size);
  for (std::size_t t = 0; t < size / 3; ++t)
    for (int d = 0; d < 3; ++d) from[3 * t + d] = m.acting(t, d, frac);
  m.from_by_tag = std::move(from);
  m.to_by_tag.assign(size, 0.0);
  for (std::size_t i = 0; i < f.ids.size(); ++i)
    for (int d = 0; d < 3; ++d) m.to_by_tag[3 * f.ids[i] + d] = f.force[i][d];
  m.ramp_start = now;
  m.ramp_steps = f.ramp_steps;
  m.ref_by_tag.clear();
  m.valid_r2 = f.valid_radius * f.valid_radius;
  if (limited) {
    m.ref_by_tag.assign(size, 0.0);
    for (std::size_t i = 0; i < f.ids.size(); ++i)
      for (int d = 0; d < 3; ++d) m.ref_by_tag[3 * f.ids[i] + d] = f.reference[i][d];
  }
}

void LiggghtsSession::run(long steps) { command(fmt::format("run {} post no", steps)); }

void LiggghtsSession::command(const std::string& cmd) {
  std::string c = cmd;
  lammps_command(impl_->handle, c.data());
}

long LiggghtsSession::timestep() const { return static_cast<long>(impl_->lmp->update->ntimestep); }
double LiggghtsSession::dt() const { return impl_->lmp->update->dt; }

}  // namespace poredry
