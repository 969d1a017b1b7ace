// VTK XML PolyData in ASCII: readable by ParaView and by any strict XML parser.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/io.hpp"

namespace poredry::io {
namespace {

struct Array {
  std::string name;
  int components;
  std::vector<double> values;  // components * n
  bool integer = false;
};

// VTK's ASCII readers parse numbers with operator>>, which rejects "inf": closed throats
// (infinite entry pressure) are written as 0 and flagged in a separate array.
double finite_or_zero(double v) { return std::isfinite(v) ? v : 0.0; }

void data_array(std::ostringstream& o, const Array& a) {
  o << fmt::format("        <DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">\n",
                   a.integer ? "Int64" : "Float64", a.name, a.components);
  o << "          ";
  for (std::size_t i = 0; i < a.values.size(); ++i) {
    if (a.integer)
      o << static_cast<long long>(a.values[i]);
    else
      o << fmt::format("{:.17g}", finite_or_zero(a.values[i]));
    o << ((i + 1) % 12 == 0 ? "\n          " : " ");
  }
  o << "\n        </DataArray>\n";
}

// points: n x 3; lines: pairs of point indices (empty: one vertex cell per point)
void write_polydata(const std::string& path, const std::vector<Vec3>& points,
                    const std::vector<std::array<std::int64_t, 2>>* lines, const std::vector<Array>& point_data,
                    const std::vector<Array>& cell_data) {
  const std::size_t n = points.size();
  const std::size_t ncells = lines ? lines->size() : n;
  std::ostringstream o;
  o << "<?xml version=\"1.0\"?>\n"
       "<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
       "  <PolyData>\n";
  o << fmt::format(
      "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" "
      "NumberOfPolys=\"0\">\n",
      n, lines ? 0 : n, lines ? lines->size() : 0);
  o << "      <PointData>\n";
  for (const auto& a : point_data) data_array(o, a);
  o << "      </PointData>\n      <CellData>\n";
  for (const auto& a : cell_data) data_array(o, a);
  o << "      </CellData>\n      <Points>\n";
  Array pts{"Points", 3, {}};
  pts.values.reserve(3 * n);
  for (const auto& p : points) pts.values.insert(pts.values.end(), p.begin(), p.end());
  data_array(o, pts);
  o << "      </Points>\n";
  Array conn{"connectivity", 1, {}, true}, offs{"offsets", 1, {}, true};
  for (std::size_t c = 0; c < ncells; ++c) {
    if (lines) {
      conn.values.push_back(static_cast<double>((*lines)[c][0]));
      conn.values.push_back(static_cast<double>((*lines)[c][1]));
      offs.values.push_back(static_cast<double>(2 * (c + 1)));
    } else {
      conn.values.push_back(static_cast<double>(c));
      offs.values.push_back(static_cast<double>(c + 1));
    }
  }
  o << (lines ? "      <Lines>\n" : "      <Verts>\n");
  data_array(o, conn);
  data_array(o, offs);
  o << (lines ? "      </Lines>\n" : "      </Verts>\n");
  o << "    </Piece>\n  </PolyData>\n</VTKFile>\n";
  write_text_atomic(path, o.str());
}

}  // namespace

void write_network_vtk(const std::string& dir, const Network& net, const ParticleSet& particles) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(fmt::format("{}: cannot create the VTK folder: {}", dir, ec.message()));

  Array volume{"volume", 1, net.pore_volume};
  Array surface{"surface", 1, {}, true};
  for (auto s : net.pore_surface) surface.values.push_back(s);
  write_polydata(dir + "/pores.vtp", net.pore_centre, nullptr, {volume, surface}, {});

  Array radius{"radius", 1, net.throat_radius};
  Array area{"area", 1, net.throat_area};
  Array pe{"entry_pressure", 1, net.throat_entry_pressure};
  Array closed{"closed", 1, {}, true};
  for (double p : net.throat_entry_pressure) closed.values.push_back(std::isfinite(p) ? 0 : 1);
  write_polydata(dir + "/throats.vtp", net.pore_centre, &net.throat_conns, {}, {radius, area, pe, closed});

  write_particles_vtk(dir + "/particles.vtp", particles, nullptr);
}

void write_pore_state_vtk(const std::string& path, const Network& net, const std::vector<double>& liquid_volume,
                          const std::vector<std::int64_t>& cluster) {
  if (liquid_volume.size() != net.n_pores() || cluster.size() != net.n_pores())
    throw Error(fmt::format("{}: {} liquid volumes and {} cluster labels for {} pores", path, liquid_volume.size(),
                            cluster.size(), net.n_pores()));
  Array saturation{"saturation", 1, {}}, label{"cluster", 1, {}, true};
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    saturation.values.push_back(net.pore_volume[p] > 0 ? liquid_volume[p] / net.pore_volume[p] : 0.0);
    label.values.push_back(static_cast<double>(cluster[p]));
  }
  write_polydata(path, net.pore_centre, nullptr, {saturation, label, {"volume", 1, net.pore_volume}}, {});
}

void write_vtk_series(const std::string& dir, const std::string& stem) {
  std::vector<std::pair<long long, std::string>> files;
  std::error_code ec;
  const std::string prefix = stem + "_";
  for (auto it = std::filesystem::directory_iterator(dir, ec); !ec && it != std::filesystem::directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() != prefix.size() + 10 || name.rfind(prefix, 0) != 0 || name.substr(prefix.size() + 6) != ".vtp")
      continue;
    const std::string digits = name.substr(prefix.size(), 6);
    if (digits.find_first_not_of("0123456789") != std::string::npos) continue;
    files.emplace_back(std::stoll(digits), name);
  }
  std::sort(files.begin(), files.end());
  std::string xml = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
  for (const auto& [number, name] : files)
    xml += fmt::format("    <DataSet timestep=\"{}\" part=\"0\" file=\"{}\"/>\n", number, name);
  xml += "  </Collection>\n</VTKFile>\n";
  write_text_atomic(dir + "/" + stem + ".pvd", xml);
}

void write_particles_vtk(const std::string& path, const ParticleSet& particles, const std::vector<Vec3>* force) {
  std::vector<Array> arrays{{"radius", 1, particles.radius}, {"id", 1, {}, true}};
  for (auto i : particles.id) arrays[1].values.push_back(static_cast<double>(i));
  if (force) {
    Array f{"capillary_force", 3, {}}, mag{"capillary_force_magnitude", 1, {}};
    for (const auto& v : *force) {
      f.values.insert(f.values.end(), v.begin(), v.end());
      mag.values.push_back(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
    }
    arrays.push_back(f);
    arrays.push_back(mag);
  }
  write_polydata(path, particles.centre, nullptr, arrays, {});
}

}  // namespace poredry::io
