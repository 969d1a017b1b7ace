// Every pore is a closed polyhedron: the cell clipped by the box. Its faces are the facets
// it shares with other pores (through 3 centres, through 2 centres and a wall direction,
// through 1 centre and 2 wall directions) and its faces on the box walls. On each face the
// solid part is the set of sphere sectors (1/2 theta R^2 through a centre, the
// cross-section's sector on a wall plane) and the rest is the void area. The pressure p_a
// pushes on the solid parts (exact for a ball cut by planes through its centre) and on the
// walls; a face whose two sides differ carries the jump on its void area. Because the
// faces of a closed polyhedron have zero vector area, the total over particles and walls
// vanishes for any state, and a particle inside uniform pressure feels nothing.
#include "poredry/forces.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/geometry.hpp"

namespace poredry {
namespace {
namespace g = geometry;

constexpr int kTop = 5;

using Box = g::SampleBox;

// One face of a pore: unit normal into the pore, full area, and the spheres it cuts with
// their sector area and contact-line length.
struct Face {
  Vec3 normal{0, 0, 0};
  double area = 0;
  std::vector<std::size_t> sphere;
  std::vector<double> solid, arc;
  int wall = -1;  // a face on box wall `wall`
  // the pore's vertex that is not on this face: the neighbour across lacks it
  std::int64_t omit_id = -1;
  int omit_wall = -1;
};

double triangle_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * g::norm(g::cross(g::sub(b, a), g::sub(c, a)));
}
Vec3 unit(const Vec3& v) {
  double l = g::norm(v);
  return l > 0 ? g::scale(v, 1.0 / l) : Vec3{0, 0, 0};
}

// The face of a pore shared with the neighbour across the vertex `omit`.
Face facet(const std::vector<std::size_t>& real_idx, const std::vector<int>& walls, const ParticleSet& ps,
           const Box& box, const Vec3& toward) {
  Face f;
  auto x = [&](std::size_t k) { return ps.centre[real_idx[k]]; };
  auto r = [&](std::size_t k) { return ps.radius[real_idx[k]]; };
  if (walls.empty()) {
    std::array<Vec3, 3> p{x(0), x(1), x(2)};
    f.normal = unit(g::cross(g::sub(p[1], p[0]), g::sub(p[2], p[0])));
    f.area = triangle_area(p[0], p[1], p[2]);
    for (int k = 0; k < 3; ++k) {
      double th = g::interior_angle(p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
      f.sphere.push_back(real_idx[k]);
      f.solid.push_back(0.5 * th * r(k) * r(k));
      f.arc.push_back(th * r(k));
    }
  } else if (walls.size() == 1) {
    const g::WallFace w = g::strip_face(x(0), x(1), walls[0], box);  // the network's throat face too
    f.normal = w.normal;
    f.area = w.area;
    f.sphere = {real_idx[0], real_idx[1]};
    f.solid = {0.5 * w.angle[0] * r(0) * r(0), 0.5 * w.angle[1] * r(1) * r(1)};
    f.arc = {w.angle[0] * r(0), w.angle[1] * r(1)};
  } else if (walls.size() == 2) {
    const g::WallFace w = g::corner_face(x(0), walls[0], walls[1], box);
    f.normal = w.normal;
    f.area = w.area;
    f.sphere = {real_idx[0]};
    f.solid = {0.5 * w.angle[0] * r(0) * r(0)};
    f.arc = {w.angle[0] * r(0)};
  }
  if (g::dot(f.normal, toward) < 0) f.normal = g::scale(f.normal, -1.0);
  return f;
}

// The face of a wall cell on box wall w: the network's open-top cross-section too.
Face wall_face(const std::vector<std::size_t>& real_idx, const std::vector<int>& walls, int w, const ParticleSet& ps,
               const Box& box) {
  Face f;
  f.wall = w;
  f.normal = g::scale(box.normal(w), -1.0);  // into the pore
  std::vector<Vec3> centres;
  std::vector<double> radii;
  for (auto i : real_idx) {
    centres.push_back(ps.centre[i]);
    radii.push_back(ps.radius[i]);
  }
  const g::PlaneFace pf = g::plane_face(centres, radii, walls, w, box);
  f.area = pf.area;
  for (std::size_t k = 0; k < pf.sphere.size(); ++k) {
    f.sphere.push_back(real_idx[pf.sphere[k]]);
    f.solid.push_back(0.5 * pf.angle[k] * pf.rho[k] * pf.rho[k]);
    f.arc.push_back(pf.angle[k] * pf.rho[k]);
  }
  return f;
}

// Faces of pore p, each with the pore on its other side (-1: a wall; -2: the open air).
void pore_faces(const Network& net, std::size_t p, const std::unordered_map<std::int64_t, std::size_t>& index,
                const ParticleSet& ps, const Box& box, std::vector<Face>& faces) {
  faces.clear();
  std::vector<std::size_t> real;
  std::vector<int> walls;
  for (auto id : net.pore_spheres[p])
    if (id >= 0) {
      auto it = index.find(id);
      if (it == index.end())
        throw Error(fmt::format("pore {} names particle id {}, which the particle set does not have", p, id));
      real.push_back(it->second);
    }
  std::uint8_t mask = net.pore_walls.empty() ? 0 : net.pore_walls[p];
  for (int f = 0; f < 6; ++f)
    if (mask & (1u << f)) walls.push_back(f);
  if (real.size() + walls.size() != 4)
    throw Error(fmt::format("pore {}: {} particles and {} walls (a pore has 4 vertices; is pore.walls missing?)", p,
                            real.size(), walls.size()));
  // the facet opposite each vertex; "toward" points from the facet into the pore
  for (std::size_t o = 0; o < real.size(); ++o) {
    std::vector<std::size_t> r2;
    for (std::size_t k = 0; k < real.size(); ++k)
      if (k != o) r2.push_back(real[k]);
    if (r2.empty()) continue;
    Vec3 toward = g::sub(ps.centre[real[o]], ps.centre[r2[0]]);
    faces.push_back(facet(r2, walls, ps, box, toward));
    faces.back().omit_id = ps.id[real[o]];
  }
  for (std::size_t o = 0; o < walls.size(); ++o) {
    std::vector<int> w2;
    for (std::size_t k = 0; k < walls.size(); ++k)
      if (k != o) w2.push_back(walls[k]);
    if (real.size() + w2.size() < 3 || real.empty()) continue;
    faces.push_back(facet(real, w2, ps, box, box.normal(walls[o])));
    faces.back().omit_wall = walls[o];
  }
  for (int w : walls) faces.push_back(wall_face(real, walls, w, ps, box));
}

}  // namespace

// What a face does, fixed by the geometry: computed once, then every state is one pass.
struct CapillaryForceModel::Record {
  std::int64_t pore;
  std::int64_t across;  // pore on the other side; kWall - w for box wall w; kOpenTop
  Vec3 normal;          // into `pore`
  double void_area;
  std::uint32_t first, count;  // its spheres in sphere_/solid_/share_
};

namespace {
constexpr std::int64_t kWallBase = -10, kOpenTop = -1;
}

CapillaryForceModel::CapillaryForceModel(const Network& net, const ParticleSet& ps)
    : n_pores_(net.n_pores()), n_particles_(ps.size()) {
  std::unordered_map<std::int64_t, std::size_t> index;
  index.reserve(ps.size() * 2);
  for (std::size_t i = 0; i < ps.size(); ++i) index[ps.id[i]] = i;
  const Box box{net.box_lo, net.box_hi};
  const std::size_t np = net.n_pores();
  std::vector<std::vector<std::int64_t>> nbrs(np);
  for (const auto& c : net.throat_conns) {
    nbrs[c[0]].push_back(c[1]);
    nbrs[c[1]].push_back(c[0]);
  }
  std::vector<Face> faces;
  for (std::size_t p = 0; p < np; ++p) {
    pore_faces(net, p, index, ps, box, faces);
    for (const auto& f : faces) {
      Record r{static_cast<std::int64_t>(p), kOpenTop, f.normal, 0.0, static_cast<std::uint32_t>(sphere_.size()), 0};
      double solid = 0, arcs = 0;
      for (std::size_t k = 0; k < f.sphere.size(); ++k) solid += f.solid[k], arcs += f.arc[k];
      r.void_area = f.area - solid;
      // the jump on a face is shared by contact-line arc length; an open top face that no
      // sphere cuts shares it among the pore's spheres by radius
      std::vector<std::size_t> who = f.sphere;
      std::vector<double> share;
      for (double l : f.arc) share.push_back(arcs > 0 ? l / arcs : 0.0);
      std::vector<double> solids = f.solid;
      if (f.wall == kTop && arcs <= 0) {
        double rsum = 0;
        who.clear();
        for (auto id : net.pore_spheres[p])
          if (id >= 0) who.push_back(index.at(id)), rsum += ps.radius[index.at(id)];
        share.clear();
        solids.assign(who.size(), 0.0);
        for (auto i : who) share.push_back(ps.radius[i] / rsum);
      }
      if (f.wall >= 0 && f.wall != kTop) r.across = kWallBase - f.wall;
      if (f.wall < 0) {  // the pore across has every vertex of the face but the omitted one
        r.across = static_cast<std::int64_t>(p);  // none found: no jump (same pressure)
        const std::uint8_t wp = net.pore_walls.empty() ? 0 : net.pore_walls[p];
        for (auto q : nbrs[p]) {
          const auto& sq = net.pore_spheres[q];
          const std::uint8_t wq = net.pore_walls.empty() ? 0 : net.pore_walls[q];
          if (f.omit_id >= 0 && std::find(sq.begin(), sq.end(), f.omit_id) != sq.end()) continue;
          if (f.omit_wall >= 0 && (wq & (1u << f.omit_wall))) continue;
          bool all = true;
          for (auto s2 : f.sphere) all = all && std::find(sq.begin(), sq.end(), ps.id[s2]) != sq.end();
          std::uint8_t face_walls = f.omit_wall >= 0 ? static_cast<std::uint8_t>(wp & ~(1u << f.omit_wall)) : wp;
          if (all && (wq & face_walls) == face_walls) {
            r.across = q;
            break;
          }
        }
      }
      for (std::size_t k = 0; k < who.size(); ++k) {
        sphere_.push_back(static_cast<std::uint32_t>(who[k]));
        solid_.push_back(solids[k]);
        share_.push_back(share[k]);
      }
      r.count = static_cast<std::uint32_t>(who.size());
      records_.push_back(r);
    }
  }
}

CapillaryForceModel::~CapillaryForceModel() = default;

CapillaryForces CapillaryForceModel::evaluate(const std::vector<double>& pressure) const {
  if (pressure.size() != n_pores_) throw Error(fmt::format("{} pore pressures for {} pores", pressure.size(), n_pores_));
  CapillaryForces out;
  out.particle.assign(n_particles_, Vec3{0, 0, 0});
  for (const auto& r : records_) {
    const double pa = pressure[r.pore];
    if (pa == 0 && r.across < 0) continue;  // nothing pushes, nothing jumps
    // the fluid of the pore on the solid sectors of the face
    for (std::uint32_t k = r.first; k < r.first + r.count; ++k)
      for (int d = 0; d < 3; ++d) out.particle[sphere_[k]][d] -= pa * solid_[k] * r.normal[d];
    double jump = 0;
    if (r.across <= kWallBase) {  // the fluid pushes on the wall
      for (int d = 0; d < 3; ++d) out.wall[kWallBase - r.across][d] -= pa * r.void_area * r.normal[d];
      continue;
    }
    if (r.across == kOpenTop)
      jump = -pa * r.void_area;  // the air above is at 0
    else if (pressure[r.across] != pa)
      jump = 0.5 * (pressure[r.across] - pa) * r.void_area;  // met from both sides: half each
    if (jump == 0) continue;
    for (std::uint32_t k = r.first; k < r.first + r.count; ++k)
      for (int d = 0; d < 3; ++d) out.particle[sphere_[k]][d] += jump * share_[k] * r.normal[d];
  }
  return out;
}

CapillaryForces capillary_forces(const Network& net, const ParticleSet& ps, const std::vector<double>& pressure) {
  return CapillaryForceModel(net, ps).evaluate(pressure);
}

}  // namespace poredry
