// HDF5 network file (docs/formats.md) through the HDF5 C library.
#include <filesystem>
#include <hdf5.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/files.hpp"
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
  // For a file being written: its last data go to disk at the close, so a full disk shows
  // there (HDF5's "addr overflow"), and a file renamed after an unchecked close is unreadable.
  void close_checked(const std::string& what) {
    const hid_t i = id;
    id = -1;
    if (close(i) < 0) throw Error(what);
  }
};

// The end of writing `path` through its temporary `tmp`: flushed and closed, each checked,
// before write_atomic renames it.
void finish_file(H5Handle& file, const std::string& path, const std::string& tmp) {
  if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0)
    throw Error(fmt::format("{}: write failed (disk full?); nothing was written under its name ({} removed)", path, tmp));
  file.close_checked(
      fmt::format("{}: closing failed (disk full?); nothing was written under its name ({} removed)", path, tmp));
}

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
  if (set < 0) throw Error(fmt::format("{}: cannot create dataset '{}' (disk full?)", path, name));
  std::size_t n = 1;
  for (auto d : dims) n *= d;
  if (n > 0) check(H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), fmt::format("{}: cannot write '{}' (disk full?)", path, name));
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

// A text attribute (variable- or fixed-length string, as h5py and other tools write them);
// absent: "" unless `required`, when `missing` says what the file then is not.
std::string read_text_attr(hid_t obj, const std::string& path, const char* name, bool required,
                           const char* missing = "not a poredry checkpoint") {
  if (H5Aexists(obj, name) <= 0) {
    if (required) throw Error(fmt::format("{}: attribute '{}' missing: {}", path, name, missing));
    return {};
  }
  H5Handle a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  H5Handle ftype(H5Aget_type(a), H5Tclose);
  H5Handle space(H5Aget_space(a), H5Sclose);
  if (H5Tget_class(ftype) != H5T_STRING || H5Sget_simple_extent_npoints(space) != 1)
    throw Error(fmt::format("{}: attribute '{}' must be one text string", path, name));
  H5Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_cset(type, H5Tget_cset(ftype));
  if (!H5Tis_variable_str(ftype)) {  // fixed length: up to the first NUL (+1: room for ours)
    const std::size_t n = H5Tget_size(ftype) + 1;
    std::string out(n, '\0');
    H5Tset_size(type, n);
    if (H5Aread(a, type, out.data()) < 0) throw Error(fmt::format("{}: cannot read attribute '{}'", path, name));
    return out.substr(0, out.find('\0'));
  }
  H5Tset_size(type, H5T_VARIABLE);
  char* text = nullptr;
  if (H5Aread(a, type, &text) < 0 || !text) throw Error(fmt::format("{}: cannot read attribute '{}'", path, name));
  std::string out = text;
  H5free_memory(text);
  return out;
}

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

  // Reads dataset `name` of shape (rows) or (rows, cols) through HDF5's conversion into T
  // (double or int64). What does not convert honestly is refused by its class: doubles take
  // floating-point or integer data; integers take integer data, or, with `flags`, an enum
  // with an integer base (h5py's booleans), decoded at the base's own width.
  template <class T>
  std::vector<T> read(const std::string& name, std::size_t cols, std::size_t* rows, bool flags = false) const {
    static_assert(std::is_same_v<T, double> || std::is_same_v<T, std::int64_t>);
    if (!has(name))
      throw Error(fmt::format("{}: dataset '{}' is missing (a network file needs the datasets of docs/formats.md)",
                              path, name));
    H5Handle set(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
    if (set < 0) throw Error(fmt::format("{}: '{}' is not a dataset", path, name));
    auto d = dims(set);
    std::size_t want_nd = cols == 1 ? 1 : 2;
    bool ok = d.size() == want_nd || (cols == 1 && d.size() == 2 && d[1] == 1);
    if (!ok || (cols > 1 && d[1] != cols))
      throw Error(fmt::format("{}: dataset '{}' has shape ({}), expected (n{})", path, name, fmt::join(d, ", "),
                              cols > 1 ? fmt::format(", {}", cols) : std::string()));
    *rows = d.empty() ? 0 : d[0];
    H5Handle ftype(H5Dget_type(set), H5Tclose);
    const H5T_class_t cls = H5Tget_class(ftype);
    constexpr bool real = std::is_same_v<T, double>;
    auto refuse = [&](const char* stored) {
      return Error(fmt::format("{}: dataset '{}' is stored as {}; expected {}", path, name, stored,
                               real    ? "floating-point numbers"
                               : flags ? "integers or booleans (0/1)"
                                       : "integers"));
    };
    const char* stored = cls == H5T_FLOAT     ? "floating-point numbers"
                         : cls == H5T_INTEGER ? "integers"
                         : cls == H5T_ENUM    ? "an enum"
                         : cls == H5T_STRING  ? "strings"
                                              : "a compound or other non-numeric type";
    const bool convertible = cls == H5T_INTEGER || (real && cls == H5T_FLOAT) || (!real && flags && cls == H5T_ENUM);
    if (!convertible) throw refuse(stored);
    if (*rows > (std::size_t{1} << 36) / cols)
      throw Error(fmt::format("{}: dataset '{}' claims {} rows: more than any network poredry reads", path, name, *rows));
    std::vector<T> out(*rows * cols);
    if (out.empty()) return out;
    if (cls != H5T_ENUM) {
      check(H5Dread(set, real ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            fmt::format("{}: cannot read dataset '{}' (damaged file?)", path, name));
      return out;
    }
    H5Handle base(H5Tget_super(ftype), H5Tclose);
    if (base < 0 || H5Tget_class(base) != H5T_INTEGER) throw refuse("an enum without an integer base");
    H5Handle mem(H5Tget_native_type(ftype, H5T_DIR_ASCEND), H5Tclose);
    const std::size_t width = H5Tget_size(mem);
    if (mem < 0 || (width != 1 && width != 2 && width != 4 && width != 8)) throw refuse("an enum of unusual width");
    const bool sign = H5Tget_sign(base) == H5T_SGN_2;
    std::vector<unsigned char> raw(out.size() * width);
    check(H5Dread(set, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()),
          fmt::format("{}: cannot read dataset '{}' (damaged file?)", path, name));
    for (std::size_t i = 0; i < out.size(); ++i) {
      const unsigned char* b = raw.data() + i * width;
      auto get = [&](auto s, auto u) -> std::int64_t {
        decltype(s) vs;
        decltype(u) vu;
        std::memcpy(&vs, b, sizeof vs);
        std::memcpy(&vu, b, sizeof vu);
        return sign ? static_cast<std::int64_t>(vs) : static_cast<std::int64_t>(vu);
      };
      out[i] = width == 1   ? get(std::int8_t{}, std::uint8_t{})
               : width == 2 ? get(std::int16_t{}, std::uint16_t{})
               : width == 4 ? get(std::int32_t{}, std::uint32_t{})
                            : get(std::int64_t{}, std::uint64_t{});
    }
    return out;
  }

  // 0/1 flags or small masks (< limit), refused with the row otherwise
  std::vector<std::uint8_t> small(const std::string& name, std::size_t rows_expected, std::int64_t limit,
                                  const char* meaning) const {
    std::size_t rows;
    auto v = read<std::int64_t>(name, 1, &rows, true);
    expect_rows(name, rows, rows_expected);
    std::vector<std::uint8_t> out(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v[i] < 0 || v[i] >= limit)
        throw Error(fmt::format("{}: dataset '{}' row {} = {}: must be {}", path, name, i, v[i], meaning));
      out[i] = static_cast<std::uint8_t>(v[i]);
    }
    return out;
  }

  std::vector<double> doubles(const std::string& name, std::size_t rows_expected) const {
    std::size_t rows;
    auto v = read<double>(name, 1, &rows);
    expect_rows(name, rows, rows_expected);
    return v;
  }
  void expect_rows(const std::string& name, std::size_t rows, std::size_t want) const {
    if (rows != want) throw Error(fmt::format("{}: dataset '{}' has {} rows, expected {}", path, name, rows, want));
  }

  // A numeric scalar attribute, or `fallback` when absent; present but not one number: refused.
  double attr_double(const std::string& name, double fallback, hid_t obj = -1) const {
    if (obj < 0) obj = file;
    if (H5Aexists(obj, name.c_str()) <= 0) return fallback;
    H5Handle a(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose);
    H5Handle space(H5Aget_space(a), H5Sclose);
    H5Handle type(H5Aget_type(a), H5Tclose);
    const H5T_class_t cls = H5Tget_class(type);
    double v = 0;
    if ((cls != H5T_FLOAT && cls != H5T_INTEGER) || H5Sget_simple_extent_npoints(space) != 1 ||
        H5Aread(a, H5T_NATIVE_DOUBLE, &v) < 0)
      throw Error(fmt::format("{}: attribute '{}' must be one number", path, name));
    return v;
  }
  Vec3 attr_vec3(const std::string& name) const {
    Vec3 out{0, 0, 0};
    if (H5Aexists(file, name.c_str()) <= 0)
      throw Error(fmt::format("{}: attribute '{}' is missing (the sample box, docs/formats.md)", path, name));
    H5Handle a(H5Aopen(file, name.c_str(), H5P_DEFAULT), H5Aclose);
    H5Handle space(H5Aget_space(a), H5Sclose);
    H5Handle type(H5Aget_type(a), H5Tclose);
    const H5T_class_t cls = H5Tget_class(type);
    if ((cls != H5T_FLOAT && cls != H5T_INTEGER) || H5Sget_simple_extent_npoints(space) != 3 ||
        H5Aread(a, H5T_NATIVE_DOUBLE, out.data()) < 0)
      throw Error(fmt::format("{}: attribute '{}' must hold 3 numbers", path, name));
    return out;
  }
};

}  // namespace

void silence_hdf5_error_stacks() {
  // A file whose close failed (a full disk) stays in HDF5's table, and the library's exit
  // handler closing it again crashes inside HDF5 (1.10, H5F__close_cb): the process is
  // ending with its own error message, so the operating system does the cleanup instead.
  // Must come before any other HDF5 call.
  H5dont_atexit();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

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
    if (!net.throat_centre_to_facet.empty())
      write_dataset(file, path, "throat.centre_to_facet", H5T_NATIVE_DOUBLE, flat(net.throat_centre_to_facet), {nt, 2});
    write_dataset(file, path, "throat.entry_pressure", H5T_NATIVE_DOUBLE, net.throat_entry_pressure.data(), {nt});
    write_attr(file, "hull_volume", net.hull_volume);
    write_attr(file, "solid_volume", net.solid_volume);
    write_attr(file, "void_volume", net.void_volume);
    write_attr(file, "hidden_spheres", net.hidden_spheres);
    write_attr(file, "box_lo", net.box_lo);
    write_attr(file, "box_hi", net.box_hi);
    write_attr(file, "units", std::string("SI (m, m^2, m^3, Pa)"));
    for (const auto& [k, v] : net.attributes) write_attr(file, "option." + k, v);
    finish_file(file, path, tmp);
  });
}

namespace {
// The entry-radius method and surface tension the entry pressures were computed with, where
// the file records them; recorded, they must be what the pressures say (an edited radius or
// pressure would otherwise dry as a network that does not exist).
void read_entry_physics(const Reader& rd, Network& net) {
  // where the sample's top was taken (files of older builds: the box top)
  const std::string top = read_text_attr(rd.file, rd.path, "option.top", false);
  if (!top.empty()) {
    try {
      parse_choice(kSampleTops, top, "sample top");
    } catch (const Error& e) {
      throw Error(fmt::format("{}: attribute option.top: {}", rd.path, e.what()));
    }
    net.attributes["top"] = top;
  }
  const std::string method = read_text_attr(rd.file, rd.path, "option.entry_radius", false);
  const std::string tension = read_text_attr(rd.file, rd.path, "option.surface_tension_N_m", false);
  if (method.empty() && tension.empty()) return;
  EntryRadius m = EntryRadius::inscribed;
  if (!method.empty()) {
    try {
      m = parse_entry_radius(method);
    } catch (const Error& e) {
      throw Error(fmt::format("{}: attribute option.entry_radius: {}", rd.path, e.what()));
    }
    net.attributes["entry_radius"] = method;
  }
  double gamma = 0;
  if (!tension.empty()) {
    char* end = nullptr;
    gamma = std::strtod(tension.c_str(), &end);
    if (end == tension.c_str() || *end != '\0' || !(gamma > 0) || !std::isfinite(gamma))
      throw Error(fmt::format("{}: attribute option.surface_tension_N_m = '{}': must be a positive number (N/m)",
                              rd.path, tension));
    net.attributes["surface_tension_N_m"] = tension;
  }
  if (method.empty() || tension.empty()) return;  // one alone: refused by adopt_network_physics
  auto check = [&](const char* name, const std::vector<double>& radius, const std::vector<double>& pressure) {
    for (std::size_t i = 0; i < pressure.size(); ++i) {
      const double want = entry_pressure(m, radius[i], gamma);
      // 1e-12: the file's pressure is the same formula on the same doubles, rounded once
      if (!(pressure[i] == want || std::abs(pressure[i] - want) <= 1e-12 * std::abs(want)))
        throw Error(fmt::format("{}: {} row {} = {} Pa, but entry_radius = \"{}\" with surface tension {} N/m and "
                                "radius {} m gives {} Pa: the file was edited; build it again",
                                rd.path, name, i, pressure[i], method, gamma, radius[i], want));
    }
  };
  check("throat.entry_pressure", net.throat_radius, net.throat_entry_pressure);
}
}  // namespace

Network read_network_h5(const std::string& path) {
  QuietHdf5 quiet;
  require_regular_file(path, "network file");
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw Error(fmt::format("{}: not an HDF5 file (or it does not exist); expected a network file from `poredry network`", path));
  H5Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file < 0) throw Error(fmt::format("{}: cannot open the HDF5 file (damaged or truncated?)", path));
  Reader rd{file, path};

  Network net;
  std::size_t np, nt, rows;
  net.pore_volume = rd.read<double>("pore.volume", 1, &np);
  auto centre = rd.read<double>("pore.centre", 3, &rows);
  rd.expect_rows("pore.centre", rows, np);
  net.pore_centre.resize(np);
  // memcpy from an empty vector's null data is undefined (an empty network)
  if (!centre.empty()) std::memcpy(net.pore_centre.data(), centre.data(), centre.size() * sizeof(double));
  net.pore_spheres.assign(np, {-1, -1, -1, -1});
  if (rd.has("pore.spheres")) {
    auto sp = rd.read<std::int64_t>("pore.spheres", 4, &rows);
    rd.expect_rows("pore.spheres", rows, np);
    if (!sp.empty()) std::memcpy(net.pore_spheres.data(), sp.data(), sp.size() * sizeof(std::int64_t));
  }
  net.pore_surface = rd.small("pore.surface", np, 2, "0 or 1 (false or true)");
  if (rd.has("pore.walls")) net.pore_walls = rd.small("pore.walls", np, 64, "a 6-bit mask of box faces (0 to 63)");
  net.pore_surface_area = rd.doubles("pore.surface_area", np);
  net.pore_surface_distance = rd.doubles("pore.surface_distance", np);
  net.pore_surface_entry_pressure = rd.doubles("pore.surface_entry_pressure", np);

  auto conns = rd.read<std::int64_t>("throat.conns", 2, &nt);
  net.throat_conns.resize(nt);
  if (!conns.empty()) std::memcpy(net.throat_conns.data(), conns.data(), conns.size() * sizeof(std::int64_t));
  net.throat_area = rd.doubles("throat.area", nt);
  if (rd.has("throat.facet_void_area")) net.throat_facet_void_area = rd.doubles("throat.facet_void_area", nt);
  net.throat_radius = rd.doubles("throat.radius", nt);
  net.throat_length = rd.doubles("throat.length", nt);
  if (rd.has("throat.centre_to_facet")) {
    auto d = rd.read<double>("throat.centre_to_facet", 2, &rows);
    rd.expect_rows("throat.centre_to_facet", rows, nt);
    net.throat_centre_to_facet.resize(nt);
    if (!d.empty()) std::memcpy(net.throat_centre_to_facet.data(), d.data(), d.size() * sizeof(double));
  }
  net.throat_entry_pressure = rd.doubles("throat.entry_pressure", nt);

  // the void volume is the sum of the pores; a stored attribute must agree (validate)
  double sum = 0;
  for (double v : net.pore_volume) sum += v;
  net.void_volume = rd.attr_double("void_volume", sum);
  net.hull_volume = rd.attr_double("hull_volume", std::numeric_limits<double>::quiet_NaN());
  net.solid_volume = rd.attr_double("solid_volume", std::numeric_limits<double>::quiet_NaN());
  const double hidden = rd.attr_double("hidden_spheres", 0);
  if (!(hidden >= 0 && hidden <= 1e15 && hidden == std::floor(hidden)))
    throw Error(fmt::format("{}: attribute hidden_spheres = {}: must be a count >= 0", path, hidden));
  net.hidden_spheres = static_cast<std::int64_t>(hidden);
  net.box_lo = rd.attr_vec3("box_lo");
  net.box_hi = rd.attr_vec3("box_hi");
  net.validate(path);  // finite, in range: then the pressures can be checked against the radii
  // A pore far outside the box has no place in the sample's geometry (the top distance, the
  // evaporation area and the height come from the box): a file from another tool with another
  // box. The slack, 1 % of the box, lets through what poredry builds from particles that a
  // coupled run has pushed past the LIGGGHTS box (3e-5 of it measured).
  for (std::size_t p = 0; p < net.n_pores(); ++p)
    for (int a = 0; a < 3; ++a) {
      const double slack = 0.01 * (net.box_hi[a] - net.box_lo[a]);
      if (!(net.pore_centre[p][a] >= net.box_lo[a] - slack && net.pore_centre[p][a] <= net.box_hi[a] + slack))
        throw Error(fmt::format("{}: dataset 'pore.centre' row {}: {} = {} m lies outside the box [{}, {}] "
                                "(attributes box_lo, box_hi) by more than 1 % of it",
                                path, p, "xyz"[a], net.pore_centre[p][a], net.box_lo[a], net.box_hi[a]));
    }
  read_entry_physics(rd, net);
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
  write_dataset(g, path, "vapour.bulk_conductance", H5T_NATIVE_DOUBLE, s.vapour.bulk_conductance.data(), {nn});
  if (!s.temperature.empty()) write_dataset(g, path, "pore.temperature", H5T_NATIVE_DOUBLE, s.temperature.data(), {np});
  write_attr(g, "vapour.bulk_pv", s.vapour.bulk_pv_Pa);
  write_attr(g, "vapour.pressure_Pa", s.vapour.pressure_Pa);
  write_attr(g, "vapour.u", std::string(s.vapour.stefan ? "ln((P - p_v) / (P - p_v,inf)) (Stefan)"
                                                         : "-(p_v - p_v,inf) / P (linear Fick)"));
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
    std::error_code ec;
    if (keep) std::filesystem::copy_file(path, tmp, std::filesystem::copy_options::overwrite_existing, ec);
    if (ec)
      throw Error(fmt::format("{}: write failed: cannot copy it to {} to append: {} (disk full?); the file as it was "
                              "is kept",
                              path, tmp, ec.message()));
    H5Handle file(keep ? H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT)
                       : H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                  H5Fclose);
    if (file < 0) throw Error(fmt::format("{}: cannot create the HDF5 file", tmp));
    H5Handle booltype(make_bool_type(), H5Tclose);
    for (const auto& s : snaps) write_snapshot_group(file, path, s, booltype);
    finish_file(file, path, tmp);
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
    if (st.clock_s >= 0) {  // the compensated mode's draining clock and far-field estimate
      write_attr(file, "clock_s", st.clock_s);
      write_attr(file, "held_flux_kg_s", st.held_flux_kg_s);
      write_attr(file, "far_field_share", st.far_field_share);
      write_attr(file, "far_field_measures", st.far_field_measures);
    }
    if (!st.T.empty()) {  // heat: the held temperatures and the rate they were solved at
      write_dataset(file, path, "heat.T", H5T_NATIVE_DOUBLE, st.T.data(), {st.T.size()});
      write_attr(file, "heat_rate_kg_s", st.heat_rate_kg_s);
    }
    if (st.clock_s >= 0 || !st.T.empty()) write_attr(file, "last_rate_kg_s", st.last_rate_kg_s);
    if (c.wall_time_total_s > 0) {
      write_attr(file, "wall_time_total_s", c.wall_time_total_s);
      write_attr(file, "cpu_time_total_s", c.cpu_time_total_s);
    }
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
      if (!c.dem_restart_fingerprint.empty()) write_attr(file, "dem_restart_fingerprint", c.dem_restart_fingerprint);
      if (const auto& o = c.network_order; !o.pore_rank.empty()) {
        write_dataset(file, path, "network.pore_rank", H5T_NATIVE_INT64, o.pore_rank.data(), {o.pore_rank.size()});
        write_dataset(file, path, "network.layer_rank", H5T_NATIVE_INT64, o.layer_rank.data(), {o.layer_rank.size()});
        write_attr(file, "network.order_method", static_cast<std::int64_t>(o.method));
        write_attr(file, "network.order_nd_entries_per_node", o.nd_entries_per_node);
        write_attr(file, "network.order_entries_per_node", o.entries_per_node);
      }
      if (c.in_event.active) {
        const auto& e = c.in_event;
        write_attr(file, "in_event.relax_steps", e.relax_steps);
        write_attr(file, "in_event.quiet_checks", e.quiet_checks);
        write_attr(file, "in_event.rebuilds", e.rebuilds);
        write_attr(file, "in_event.n_jumps", e.n_jumps);
        write_attr(file, "in_event.n_clusters", e.n_clusters);
        write_attr(file, "in_event.time_s", e.time_s);
        write_attr(file, "in_event.saturation", e.saturation);
        write_attr(file, "in_event.max_force_N", e.max_force_N);
        write_attr(file, "in_event.net_force_N", e.net_force_N);
        write_attr(file, "in_event.capillary_pressure_Pa", e.capillary_pressure_Pa);
        write_attr(file, "in_event.stop_reason", e.stop_reason);
        particles("in_event.start.", e.start);
      }
    }
    finish_file(file, path, tmp);
  });
}


DryingCheckpoint read_checkpoint_h5(const std::string& path) {
  QuietHdf5 quiet;
  require_regular_file(path, "checkpoint file");
  H5Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file < 0) throw Error(fmt::format("{}: not an HDF5 file (or it does not exist): no checkpoint to read", path));
  Reader rd{file, path};
  auto need = [&](const char* name) {
    if (H5Aexists(file, name) <= 0) throw Error(fmt::format("{}: attribute '{}' missing: not a poredry checkpoint", path, name));
    const double v = rd.attr_double(name, 0.0);
    if (!std::isfinite(v)) throw Error(fmt::format("{}: attribute '{}' = {}: must be finite", path, name, v));
    return v;
  };
  auto amount = [&](const char* name) {  // a time, mass or volume: >= 0
    const double v = need(name);
    if (v < 0) throw Error(fmt::format("{}: attribute '{}' = {}: must be >= 0", path, name, v));
    return v;
  };
  auto count = [&](const char* name) {
    const double v = need(name);
    if (!(v >= 0 && v <= 1e15 && v == std::floor(v)))
      throw Error(fmt::format("{}: attribute '{}' = {}: must be a whole number >= 0", path, name, v));
    return static_cast<std::int64_t>(v);
  };
  DryingCheckpoint c;
  c.step = count("step");
  c.peak_clusters = count("peak_clusters");
  c.n_pores = count("n_pores");
  c.pore_volume_sum = amount("pore_volume_sum");
  c.state.time_s = amount("time_s");
  c.state.evaporated_kg = amount("evaporated_kg");
  c.state.evaporated_compensation_kg = need("evaporated_compensation_kg");
  c.state.liquid_total_m3 = amount("liquid_total_m3");
  c.state.jumps_since_solve = count("jumps_since_solve");
  if (H5Aexists(file, "clock_s") > 0) {
    c.state.clock_s = amount("clock_s");
    c.state.held_flux_kg_s = need("held_flux_kg_s");
    c.state.far_field_share = need("far_field_share");
    if (!(c.state.far_field_share >= 0 && c.state.far_field_share <= 1))
      throw Error(fmt::format("{}: attribute 'far_field_share' = {}: must be in [0, 1]", path, c.state.far_field_share));
    // older checkpoints do not count the measures: a share there was measured often enough
    c.state.far_field_measures = H5Aexists(file, "far_field_measures") > 0 ? count("far_field_measures")
                                 : c.state.far_field_share > 0              ? 1 << 20
                                                                            : 0;
  }
  if (H5Aexists(file, "last_rate_kg_s") > 0) c.state.last_rate_kg_s = amount("last_rate_kg_s");
  if (H5Aexists(file, "heat_rate_kg_s") > 0) c.state.heat_rate_kg_s = need("heat_rate_kg_s");
  c.options_json = read_text_attr(file, path, "options", true);
  if (H5Aexists(file, "wall_time_total_s") > 0) {
    c.wall_time_total_s = amount("wall_time_total_s");
    c.cpu_time_total_s = amount("cpu_time_total_s");
  }
  // shapes and value ranges here; whether they fit the network is Drying::restore's check
  std::size_t rows = 0, nodes = 0;
  c.state.liquid_volume = rd.read<double>("pore.liquid_volume", 1, &rows);
  for (std::size_t p = 0; p < rows; ++p)
    if (!(c.state.liquid_volume[p] >= 0) || !std::isfinite(c.state.liquid_volume[p]))
      throw Error(fmt::format("{}: pore.liquid_volume[{}] = {}: must be finite and >= 0", path, p,
                              c.state.liquid_volume[p]));
  c.state.u = rd.read<double>("vapour.u", 1, &nodes);
  for (std::size_t i = 0; i < nodes; ++i)
    if (!std::isfinite(c.state.u[i]))
      throw Error(fmt::format("{}: vapour.u[{}] = {}: must be finite", path, i, c.state.u[i]));
  c.state.gas = rd.small("vapour.gas", nodes, 2, "0 or 1");
  c.state.changed = rd.read<std::int64_t>("local.changed", 1, &rows);
  for (std::size_t k = 0; k < rows; ++k)
    if (c.state.changed[k] < 0 || static_cast<std::size_t>(c.state.changed[k]) >= nodes)
      throw Error(fmt::format("{}: local.changed[{}] = {} names no node of vapour.u ({} nodes)", path, k,
                              c.state.changed[k], nodes));
  if (rd.has("heat.T")) {
    c.state.T = rd.read<double>("heat.T", 1, &rows);
    rd.expect_rows("heat.T", rows, nodes);
    for (std::size_t i = 0; i < rows; ++i)
      if (!(c.state.T[i] > 0 && std::isfinite(c.state.T[i])))
        throw Error(fmt::format("{}: heat.T[{}] = {}: must be a finite temperature > 0 K", path, i, c.state.T[i]));
  }
  if (H5Aexists(file, "event") > 0) {
    c.event = count("event");
    c.dem_step = count("dem_step");
    c.rebuilds = count("rebuilds");
    // the net liquid that crossed the open top: negative where bodies without gas access
    // took liquid back in (docs/couple.md), never more than the sample held
    c.expelled_kg = need("expelled_kg");
    c.initial_mass_kg = amount("initial_mass_kg");
    if (!(std::abs(c.expelled_kg) <= c.initial_mass_kg))
      throw Error(fmt::format("{}: attribute 'expelled_kg' = {}: must be within +-initial_mass_kg = {}", path,
                              c.expelled_kg, c.initial_mass_kg));
    c.initial_bulk_volume_m3 = amount("initial_bulk_volume_m3");
    auto particles = [&](const std::string& prefix, ParticleSet& ps) {
      if (H5Aexists(file, (prefix + "box_lo").c_str()) <= 0)
        throw Error(fmt::format("{}: attribute '{}box_lo' missing: not a coupled checkpoint of this version", path, prefix));
      ps.box_lo = rd.attr_vec3((prefix + "box_lo").c_str());
      ps.box_hi = rd.attr_vec3((prefix + "box_hi").c_str());
      std::size_t n = 0;
      ps.id = rd.read<std::int64_t>(prefix + "id", 1, &n);
      auto type = rd.read<std::int64_t>(prefix + "type", 1, &rows);
      rd.expect_rows(prefix + "type", rows, n);
      auto pos = rd.read<double>(prefix + "position", 3, &rows);
      rd.expect_rows(prefix + "position", rows, n);
      ps.radius = rd.doubles(prefix + "radius", n);
      for (std::size_t i = 0; i < n; ++i) {
        if (type[i] < 0 || type[i] > std::numeric_limits<int>::max())
          throw Error(fmt::format("{}: {}type[{}] = {}: not an atom type", path, prefix, i, type[i]));
        ps.type.push_back(static_cast<int>(type[i]));
        ps.centre.push_back({pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]});
      }
      validate(ps, path + " (" + prefix + "*)");
    };
    particles("initial.", c.initial);
    particles("network.", c.network_particles);
    c.dem_restart_fingerprint = read_text_attr(file, path, "dem_restart_fingerprint", false);
    if (rd.has("network.pore_rank")) {  // the vapour factor's order: a permutation of the vapour nodes
      auto& o = c.network_order;
      o.pore_rank = rd.read<std::int64_t>("network.pore_rank", 1, &rows);
      rd.expect_rows("network.pore_rank", rows, static_cast<std::size_t>(c.n_pores));
      o.layer_rank = rd.read<std::int64_t>("network.layer_rank", 1, &rows);
      rd.expect_rows("network.layer_rank", rows, nodes - static_cast<std::size_t>(c.n_pores));
      std::vector<std::uint8_t> taken(nodes, 0);
      const std::pair<const char*, const std::vector<std::int64_t>*> ranks[] = {
          {"network.pore_rank", &o.pore_rank}, {"network.layer_rank", &o.layer_rank}};
      for (const auto& [name, ranked] : ranks) {
        const auto& v = *ranked;
        for (std::size_t k = 0; k < v.size(); ++k) {
          if (v[k] < 0 || static_cast<std::size_t>(v[k]) >= nodes || taken[v[k]])
            throw Error(fmt::format("{}: {}[{}] = {}: the ranks of the vapour factor's order must be the numbers 0 to "
                                    "{} once each (delete the datasets to find the order afresh)",
                                    path, name, k, v[k], nodes - 1));
          taken[v[k]] = 1;
        }
      }
      o.method = static_cast<int>(count("network.order_method"));
      o.nd_entries_per_node = amount("network.order_nd_entries_per_node");
      o.entries_per_node = amount("network.order_entries_per_node");
    }
    if (H5Aexists(file, "in_event.relax_steps") > 0) {  // stopped inside an event's relaxation
      auto& e = c.in_event;
      e.active = true;
      e.relax_steps = count("in_event.relax_steps");
      e.quiet_checks = count("in_event.quiet_checks");
      if (e.quiet_checks > 1)
        throw Error(fmt::format("{}: attribute 'in_event.quiet_checks' = {}: must be 0 or 1 (two end the relaxation)",
                                path, e.quiet_checks));
      e.rebuilds = count("in_event.rebuilds");
      e.n_jumps = count("in_event.n_jumps");
      if (e.n_jumps != c.step)
        throw Error(fmt::format("{}: attribute 'in_event.n_jumps' = {} but 'step' = {}: an event's relaxation makes "
                                "no jumps",
                                path, e.n_jumps, c.step));
      e.n_clusters = count("in_event.n_clusters");
      e.time_s = amount("in_event.time_s");
      e.saturation = amount("in_event.saturation");
      if (e.saturation > 1)
        throw Error(fmt::format("{}: attribute 'in_event.saturation' = {}: must be in [0, 1]", path, e.saturation));
      e.max_force_N = amount("in_event.max_force_N");
      e.net_force_N = amount("in_event.net_force_N");
      e.capillary_pressure_Pa = need("in_event.capillary_pressure_Pa");  // (< 0 where the liquid is pressed)
      e.stop_reason = read_text_attr(file, path, "in_event.stop_reason", true);
      particles("in_event.start.", e.start);
      if (e.start.id != c.initial.id)
        throw Error(fmt::format("{}: the particles in_event.start.id are not those of initial.id", path));
    }
  }
  return c;
}

}  // namespace poredry::io
