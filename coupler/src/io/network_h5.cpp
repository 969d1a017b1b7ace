// HDF5 network file (DESIGN.md section 7) through the HDF5 C library.
#include <filesystem>
#include <hdf5.h>

#include <cmath>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/io.hpp"

namespace poredry::io {
namespace {

// Closes an HDF5 handle at scope exit.
struct H5Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  H5Handle(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~H5Handle() {
    if (id >= 0) close(id);
  }
  H5Handle(const H5Handle&) = delete;
  H5Handle& operator=(const H5Handle&) = delete;
  operator hid_t() const { return id; }
};

void check(herr_t status, const std::string& what) {
  if (status < 0) throw Error(what);
}

// h5py's boolean: an 8-bit enum FALSE = 0, TRUE = 1, read back as numpy bool.
hid_t make_bool_type() {
  hid_t t = H5Tenum_create(H5T_NATIVE_INT8);
  std::int8_t v = 0;
  H5Tenum_insert(t, "FALSE", &v);
  v = 1;
  H5Tenum_insert(t, "TRUE", &v);
  return t;
}

void write_dataset(hid_t file, const std::string& path, const std::string& name, hid_t type, const void* data,
                   std::vector<hsize_t> dims) {
  H5Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  H5Handle set(H5Dcreate2(file, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (set < 0) throw Error(fmt::format("{}: cannot create dataset '{}'", path, name));
  std::size_t n = 1;
  for (auto d : dims) n *= d;
  if (n > 0) check(H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), fmt::format("{}: cannot write '{}'", path, name));
}

void write_attr(hid_t obj, const std::string& name, double v) {
  H5Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Handle a(H5Acreate2(obj, name.c_str(), H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Awrite(a, H5T_NATIVE_DOUBLE, &v);
}
void write_attr(hid_t obj, const std::string& name, std::int64_t v) {
  H5Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Handle a(H5Acreate2(obj, name.c_str(), H5T_NATIVE_INT64, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Awrite(a, H5T_NATIVE_INT64, &v);
}
void write_attr(hid_t obj, const std::string& name, const Vec3& v) {
  hsize_t three = 3;
  H5Handle space(H5Screate_simple(1, &three, nullptr), H5Sclose);
  H5Handle a(H5Acreate2(obj, name.c_str(), H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Awrite(a, H5T_NATIVE_DOUBLE, v.data());
}
void write_attr(hid_t obj, const std::string& name, const std::string& s) {
  H5Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type, H5T_VARIABLE);
  H5Tset_cset(type, H5T_CSET_UTF8);
  H5Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Handle a(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  const char* p = s.c_str();
  H5Awrite(a, type, &p);
}

template <class T, std::size_t N>
const T* flat(const std::vector<std::array<T, N>>& v) {
  return v.empty() ? nullptr : v.front().data();
}

// ---- reading ------------------------------------------------------------------------------

// While alive, HDF5 prints no error stacks: the readers give their own messages.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

struct Reader {
  hid_t file;
  std::string path;

  bool has(const std::string& name) const { return H5Lexists(file, name.c_str(), H5P_DEFAULT) > 0; }

  std::vector<hsize_t> dims(hid_t set) const {
    H5Handle space(H5Dget_space(set), H5Sclose);
    int nd = H5Sget_simple_extent_ndims(space);
    std::vector<hsize_t> d(std::max(nd, 0));
    H5Sget_simple_extent_dims(space, d.data(), nullptr);
    return d;
  }

  // Reads dataset `name` of shape (rows) or (rows, cols) converted to the memory type.
  template <class T>
  std::vector<T> read(const std::string& name, hid_t memtype, std::size_t cols, std::size_t* rows) const {
    if (!has(name))
      throw Error(fmt::format("{}: dataset '{}' is missing (a network file needs the datasets of DESIGN.md section 7)",
                              path, name));
    H5Handle set(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
    auto d = dims(set);
    std::size_t want_nd = cols == 1 ? 1 : 2;
    bool ok = d.size() == want_nd || (cols == 1 && d.size() == 2 && d[1] == 1);
    if (!ok || (cols > 1 && d[1] != cols))
      throw Error(fmt::format("{}: dataset '{}' has shape {}, expected (n{})", path, name,
                              fmt::join(d, "x"), cols > 1 ? fmt::format(", {}", cols) : std::string()));
    *rows = d.empty() ? 0 : d[0];
    std::vector<T> out(*rows * cols);
    if (!out.empty()) {
      H5Handle ftype(H5Dget_type(set), H5Tclose);
      hid_t mt = memtype;
      H5Handle native(H5Tget_class(ftype) == H5T_ENUM ? H5Tget_native_type(ftype, H5T_DIR_ASCEND) : -1, H5Tclose);
      if (native >= 0) mt = native;  // booleans stored as enums (h5py): read the raw 0/1 bytes
      check(H5Dread(set, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            fmt::format("{}: cannot read dataset '{}' as numbers", path, name));
    }
    return out;
  }

  std::vector<double> doubles(const std::string& name, std::size_t rows_expected) const {
    std::size_t rows;
    auto v = read<double>(name, H5T_NATIVE_DOUBLE, 1, &rows);
    expect_rows(name, rows, rows_expected);
    return v;
  }
  void expect_rows(const std::string& name, std::size_t rows, std::size_t want) const {
    if (rows != want) throw Error(fmt::format("{}: dataset '{}' has {} rows, expected {}", path, name, rows, want));
  }

  double attr_double(const std::string& name, double fallback) const {
    if (H5Aexists(file, name.c_str()) <= 0) return fallback;
    H5Handle a(H5Aopen(file, name.c_str(), H5P_DEFAULT), H5Aclose);
    H5Handle space(H5Aget_space(a), H5Sclose);
    std::vector<double> v(std::max<hssize_t>(1, H5Sget_simple_extent_npoints(space)));
    if (H5Aread(a, H5T_NATIVE_DOUBLE, v.data()) < 0) return fallback;
    return v[0];
  }
  Vec3 attr_vec3(const std::string& name) const {
    Vec3 out{0, 0, 0};
    if (H5Aexists(file, name.c_str()) <= 0) return out;
    H5Handle a(H5Aopen(file, name.c_str(), H5P_DEFAULT), H5Aclose);
    H5Handle space(H5Aget_space(a), H5Sclose);
    if (H5Sget_simple_extent_npoints(space) != 3)
      throw Error(fmt::format("{}: attribute '{}' must hold 3 numbers", path, name));
    H5Aread(a, H5T_NATIVE_DOUBLE, out.data());
    return out;
  }
};

}  // namespace

void write_network_h5(const std::string& path, const Network& net) {
  net.validate(path);
  write_atomic(path, [&](const std::string& tmp) {
    H5Handle file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    if (file < 0) throw Error(fmt::format("{}: cannot create the HDF5 file (does the folder exist?)", tmp));
    const hsize_t np = net.n_pores(), nt = net.n_throats();
    H5Handle booltype(make_bool_type(), H5Tclose);
    write_dataset(file, path, "pore.volume", H5T_NATIVE_DOUBLE, net.pore_volume.data(), {np});
    write_dataset(file, path, "pore.centre", H5T_NATIVE_DOUBLE, flat(net.pore_centre), {np, 3});
    write_dataset(file, path, "pore.spheres", H5T_NATIVE_INT64, flat(net.pore_spheres), {np, 4});
    write_dataset(file, path, "pore.surface", booltype, net.pore_surface.data(), {np});
    write_dataset(file, path, "pore.surface_area", H5T_NATIVE_DOUBLE, net.pore_surface_area.data(), {np});
    write_dataset(file, path, "pore.surface_distance", H5T_NATIVE_DOUBLE, net.pore_surface_distance.data(), {np});
    write_dataset(file, path, "pore.surface_entry_pressure", H5T_NATIVE_DOUBLE, net.pore_surface_entry_pressure.data(), {np});
    if (!net.pore_walls.empty())
      write_dataset(file, path, "pore.walls", H5T_NATIVE_UINT8, net.pore_walls.data(), {np});
    write_dataset(file, path, "throat.conns", H5T_NATIVE_INT64, flat(net.throat_conns), {nt, 2});
    write_dataset(file, path, "throat.area", H5T_NATIVE_DOUBLE, net.throat_area.data(), {nt});
    if (!net.throat_facet_void_area.empty())
      write_dataset(file, path, "throat.facet_void_area", H5T_NATIVE_DOUBLE, net.throat_facet_void_area.data(), {nt});
    write_dataset(file, path, "throat.radius", H5T_NATIVE_DOUBLE, net.throat_radius.data(), {nt});
    write_dataset(file, path, "throat.length", H5T_NATIVE_DOUBLE, net.throat_length.data(), {nt});
    write_dataset(file, path, "throat.entry_pressure", H5T_NATIVE_DOUBLE, net.throat_entry_pressure.data(), {nt});
    write_attr(file, "hull_volume", net.hull_volume);
    write_attr(file, "solid_volume", net.solid_volume);
    write_attr(file, "void_volume", net.void_volume);
    write_attr(file, "hidden_spheres", net.hidden_spheres);
    write_attr(file, "box_lo", net.box_lo);
    write_attr(file, "box_hi", net.box_hi);
    write_attr(file, "units", std::string("SI (m, m^2, m^3, Pa)"));
    for (const auto& [k, v] : net.attributes) write_attr(file, "option." + k, v);
    if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0) throw Error(fmt::format("{}: flush failed (disk full?)", tmp));
  });
}

Network read_network_h5(const std::string& path) {
  QuietHdf5 quiet;

  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw Error(fmt::format("{}: not an HDF5 file (or it does not exist); expected a network file from `poredry network`", path));
  H5Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file < 0) throw Error(fmt::format("{}: cannot open the HDF5 file", path));
  Reader rd{file, path};

  Network net;
  std::size_t np, nt, rows;
  net.pore_volume = rd.read<double>("pore.volume", H5T_NATIVE_DOUBLE, 1, &np);
  auto centre = rd.read<double>("pore.centre", H5T_NATIVE_DOUBLE, 3, &rows);
  rd.expect_rows("pore.centre", rows, np);
  net.pore_centre.resize(np);
  std::memcpy(net.pore_centre.data(), centre.data(), centre.size() * sizeof(double));
  net.pore_spheres.assign(np, {-1, -1, -1, -1});
  if (rd.has("pore.spheres")) {
    auto sp = rd.read<std::int64_t>("pore.spheres", H5T_NATIVE_INT64, 4, &rows);
    rd.expect_rows("pore.spheres", rows, np);
    std::memcpy(net.pore_spheres.data(), sp.data(), sp.size() * sizeof(std::int64_t));
  }
  auto surface = rd.read<std::uint8_t>("pore.surface", H5T_NATIVE_UINT8, 1, &rows);
  rd.expect_rows("pore.surface", rows, np);
  net.pore_surface.assign(surface.begin(), surface.end());
  for (auto& s : net.pore_surface) s = s ? 1 : 0;
  if (rd.has("pore.walls")) {
    auto w = rd.read<std::uint8_t>("pore.walls", H5T_NATIVE_UINT8, 1, &rows);
    rd.expect_rows("pore.walls", rows, np);
    net.pore_walls.assign(w.begin(), w.end());
  }
  net.pore_surface_area = rd.doubles("pore.surface_area", np);
  net.pore_surface_distance = rd.doubles("pore.surface_distance", np);
  net.pore_surface_entry_pressure = rd.doubles("pore.surface_entry_pressure", np);

  auto conns = rd.read<std::int64_t>("throat.conns", H5T_NATIVE_INT64, 2, &nt);
  net.throat_conns.resize(nt);
  std::memcpy(net.throat_conns.data(), conns.data(), conns.size() * sizeof(std::int64_t));
  net.throat_area = rd.doubles("throat.area", nt);
  if (rd.has("throat.facet_void_area")) net.throat_facet_void_area = rd.doubles("throat.facet_void_area", nt);
  net.throat_radius = rd.has("throat.radius") ? rd.doubles("throat.radius", nt)
                                              : std::vector<double>(nt, std::numeric_limits<double>::quiet_NaN());
  net.throat_length = rd.doubles("throat.length", nt);
  net.throat_entry_pressure = rd.doubles("throat.entry_pressure", nt);

  double sum = 0;
  for (double v : net.pore_volume) sum += v;
  net.void_volume = rd.attr_double("void_volume", sum);
  net.hull_volume = rd.attr_double("hull_volume", std::numeric_limits<double>::quiet_NaN());
  net.solid_volume = rd.attr_double("solid_volume", std::numeric_limits<double>::quiet_NaN());
  net.hidden_spheres = static_cast<std::int64_t>(rd.attr_double("hidden_spheres", 0));
  net.box_lo = rd.attr_vec3("box_lo");
  net.box_hi = rd.attr_vec3("box_hi");
  net.validate(path);
  return net;
}

}  // namespace poredry::io

namespace poredry::io {

namespace {
void write_snapshot_group(hid_t file, const std::string& path, const DryingSnapshot& s, hid_t booltype) {
  std::string name = fmt::format("step_{:06d}", s.step);
  if (H5Lexists(file, name.c_str(), H5P_DEFAULT) > 0) return;  // saved before a resume
  H5Handle g(H5Gcreate2(file, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  const hsize_t np = s.liquid_volume.size(), ne = s.vapour.conns.size(), nn = s.vapour.pv.size();
  write_dataset(g, path, "pore.liquid_volume", H5T_NATIVE_DOUBLE, s.liquid_volume.data(), {np});
  write_dataset(g, path, "pore.cluster", H5T_NATIVE_INT64, s.cluster.data(), {np});
  write_dataset(g, path, "vapour.conns", H5T_NATIVE_INT64, flat(s.vapour.conns), {ne, 2});
  write_dataset(g, path, "vapour.conductance", H5T_NATIVE_DOUBLE, s.vapour.conductance.data(), {ne});
  write_dataset(g, path, "vapour.pv", H5T_NATIVE_DOUBLE, s.vapour.pv.data(), {nn});
  write_dataset(g, path, "vapour.dirichlet", booltype, s.vapour.dirichlet.data(), {nn});
  if (!s.particle_id.empty()) {
    const hsize_t n = s.particle_id.size(), nw = s.wall_force.size();
    write_dataset(g, path, "particle.id", H5T_NATIVE_INT64, s.particle_id.data(), {n});
    write_dataset(g, path, "particle.capillary_force", H5T_NATIVE_DOUBLE, flat(s.particle_force), {n, 3});
    write_dataset(g, path, "wall.capillary_force", H5T_NATIVE_DOUBLE, flat(s.wall_force), {nw, 3});
    if (s.particle_position.size() == n) {
      write_dataset(g, path, "particle.position", H5T_NATIVE_DOUBLE, flat(s.particle_position), {n, 3});
      write_dataset(g, path, "particle.radius", H5T_NATIVE_DOUBLE, s.particle_radius.data(), {n});
    }
  }
  write_attr(g, "step", s.step);
  write_attr(g, "time_s", s.time_s);
  write_attr(g, "saturation", s.saturation);
}

}  // namespace

void append_snapshots_h5(const std::string& path, const std::vector<DryingSnapshot>& snaps) {
  write_atomic(path, [&](const std::string& tmp) {
    const bool keep = std::filesystem::exists(path);
    if (keep) std::filesystem::copy_file(path, tmp, std::filesystem::copy_options::overwrite_existing);
    H5Handle file(keep ? H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT)
                       : H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                  H5Fclose);
    if (file < 0) throw Error(fmt::format("{}: cannot create the HDF5 file", tmp));
    H5Handle booltype(make_bool_type(), H5Tclose);
    for (const auto& s : snaps) write_snapshot_group(file, path, s, booltype);
  });
}

void write_checkpoint_h5(const std::string& path, const DryingCheckpoint& c) {
  write_atomic(path, [&](const std::string& tmp) {
    H5Handle file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    if (file < 0) throw Error(fmt::format("{}: cannot create the checkpoint", tmp));
    const auto& st = c.state;
    write_dataset(file, path, "pore.liquid_volume", H5T_NATIVE_DOUBLE, st.liquid_volume.data(), {st.liquid_volume.size()});
    write_dataset(file, path, "vapour.u", H5T_NATIVE_DOUBLE, st.u.data(), {st.u.size()});
    write_dataset(file, path, "vapour.gas", H5T_NATIVE_UINT8, st.gas.data(), {st.gas.size()});
    write_dataset(file, path, "local.changed", H5T_NATIVE_INT64, st.changed.data(), {st.changed.size()});
    write_attr(file, "step", c.step);
    write_attr(file, "peak_clusters", c.peak_clusters);
    write_attr(file, "n_pores", c.n_pores);
    write_attr(file, "pore_volume_sum", c.pore_volume_sum);
    write_attr(file, "options", c.options_json);
    write_attr(file, "time_s", st.time_s);
    write_attr(file, "evaporated_kg", st.evaporated_kg);
    write_attr(file, "evaporated_compensation_kg", st.evaporated_compensation_kg);
    write_attr(file, "liquid_total_m3", st.liquid_total_m3);
    write_attr(file, "jumps_since_solve", st.jumps_since_solve);
    if (c.event >= 0) {
      write_attr(file, "event", c.event);
      write_attr(file, "dem_step", c.dem_step);
      write_attr(file, "rebuilds", c.rebuilds);
      write_attr(file, "expelled_kg", c.expelled_kg);
      write_attr(file, "initial_mass_kg", c.initial_mass_kg);
      write_attr(file, "initial_bulk_volume_m3", c.initial_bulk_volume_m3);
      auto particles = [&](const std::string& prefix, const ParticleSet& ps) {
        const hsize_t n = ps.size();
        write_attr(file, (prefix + "box_lo").c_str(), ps.box_lo);
        write_attr(file, (prefix + "box_hi").c_str(), ps.box_hi);
        write_dataset(file, path, prefix + "id", H5T_NATIVE_INT64, ps.id.data(), {n});
        write_dataset(file, path, prefix + "type", H5T_NATIVE_INT, ps.type.data(), {n});
        write_dataset(file, path, prefix + "position", H5T_NATIVE_DOUBLE, flat(ps.centre), {n, 3});
        write_dataset(file, path, prefix + "radius", H5T_NATIVE_DOUBLE, ps.radius.data(), {n});
      };
      particles("initial.", c.initial);
      particles("network.", c.network_particles);
    }
    if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0) throw Error(fmt::format("{}: flush failed (disk full?)", tmp));
  });
}

DryingCheckpoint read_checkpoint_h5(const std::string& path) {
  QuietHdf5 quiet;
  H5Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file < 0) throw Error(fmt::format("{}: no checkpoint to resume from (run with --checkpoint-every K first)", path));
  Reader rd{file, path};
  auto need = [&](const char* name) {
    if (H5Aexists(file, name) <= 0) throw Error(fmt::format("{}: attribute '{}' missing: not a poredry checkpoint", path, name));
    return rd.attr_double(name, 0.0);
  };
  DryingCheckpoint c;
  c.step = static_cast<std::int64_t>(need("step"));
  c.peak_clusters = static_cast<std::int64_t>(need("peak_clusters"));
  c.n_pores = static_cast<std::int64_t>(need("n_pores"));
  c.pore_volume_sum = need("pore_volume_sum");
  c.state.time_s = need("time_s");
  c.state.evaporated_kg = need("evaporated_kg");
  c.state.evaporated_compensation_kg = need("evaporated_compensation_kg");
  c.state.liquid_total_m3 = need("liquid_total_m3");
  c.state.jumps_since_solve = static_cast<std::int64_t>(need("jumps_since_solve"));
  {
    H5Handle a(H5Aopen(file, "options", H5P_DEFAULT), H5Aclose);
    if (a < 0) throw Error(fmt::format("{}: attribute 'options' missing: not a poredry checkpoint", path));
    H5Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type, H5T_VARIABLE);
    H5Tset_cset(type, H5T_CSET_UTF8);
    char* text = nullptr;
    if (H5Aread(a, type, &text) < 0 || !text) throw Error(fmt::format("{}: cannot read attribute 'options'", path));
    c.options_json = text;
    H5free_memory(text);
  }
  std::size_t rows = 0;
  c.state.liquid_volume = rd.read<double>("pore.liquid_volume", H5T_NATIVE_DOUBLE, 1, &rows);
  c.state.u = rd.read<double>("vapour.u", H5T_NATIVE_DOUBLE, 1, &rows);
  c.state.gas = rd.read<std::uint8_t>("vapour.gas", H5T_NATIVE_UINT8, 1, &rows);
  c.state.changed = rd.read<std::int64_t>("local.changed", H5T_NATIVE_INT64, 1, &rows);
  if (H5Aexists(file, "event") > 0) {
    c.event = static_cast<std::int64_t>(need("event"));
    c.dem_step = static_cast<std::int64_t>(need("dem_step"));
    c.rebuilds = static_cast<std::int64_t>(need("rebuilds"));
    c.expelled_kg = need("expelled_kg");
    c.initial_mass_kg = need("initial_mass_kg");
    c.initial_bulk_volume_m3 = need("initial_bulk_volume_m3");
    auto particles = [&](const std::string& prefix, ParticleSet& ps) {
      if (H5Aexists(file, (prefix + "box_lo").c_str()) <= 0)
        throw Error(fmt::format("{}: attribute '{}box_lo' missing: not a coupled checkpoint of this version", path, prefix));
      ps.box_lo = rd.attr_vec3((prefix + "box_lo").c_str());
      ps.box_hi = rd.attr_vec3((prefix + "box_hi").c_str());
      std::size_t n = 0;
      ps.id = rd.read<std::int64_t>(prefix + "id", H5T_NATIVE_INT64, 1, &n);
      ps.type = rd.read<int>(prefix + "type", H5T_NATIVE_INT, 1, &rows);
      auto pos = rd.read<double>(prefix + "position", H5T_NATIVE_DOUBLE, 3, &rows);
      ps.radius = rd.read<double>(prefix + "radius", H5T_NATIVE_DOUBLE, 1, &rows);
      if (ps.type.size() != n || pos.size() != 3 * n || ps.radius.size() != n)
        throw Error(fmt::format("{}: the {}* datasets have different lengths", path, prefix));
      for (std::size_t i = 0; i < n; ++i) ps.centre.push_back({pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]});
    };
    particles("initial.", c.initial);
    particles("network.", c.network_particles);
  }
  return c;
}

}  // namespace poredry::io
