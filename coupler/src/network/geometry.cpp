#include "poredry/geometry.hpp"

#include <algorithm>
#include <cmath>

namespace poredry::geometry {

double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

double tetrahedron_volume(const Vec3& x1, const Vec3& x2, const Vec3& x3, const Vec3& x4) {
  return std::abs(dot(sub(x2, x1), cross(sub(x3, x1), sub(x4, x1)))) / 6.0;
}

double solid_angle(const Vec3& o, const Vec3& pa, const Vec3& pb, const Vec3& pc) {
  Vec3 a = sub(pa, o), b = sub(pb, o), c = sub(pc, o);
  double la = norm(a), lb = norm(b), lc = norm(c);
  double num = std::abs(dot(a, cross(b, c)));
  double den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
  // atan2 keeps the right branch when the denominator is negative (Omega > pi)
  return 2.0 * std::atan2(num, den);
}

double interior_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
  Vec3 u = sub(b, a), v = sub(c, a);
  return std::atan2(norm(cross(u, v)), dot(u, v));
}

double dihedral_angle(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  Vec3 e = sub(b, a);
  Vec3 n1 = cross(e, sub(c, a));
  Vec3 n2 = cross(e, sub(d, a));
  return std::atan2(norm(cross(n1, n2)), dot(n1, n2));
}

double lens_volume(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0.0;
  double rmin = std::min(r1, r2);
  if (d <= std::abs(r1 - r2)) return 4.0 / 3.0 * M_PI * rmin * rmin * rmin;
  double h = r1 + r2 - d;
  return M_PI * h * h * (d * d + 2.0 * d * (r1 + r2) - 3.0 * (r1 - r2) * (r1 - r2)) / (12.0 * d);
}

double lens_area(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0.0;
  double rmin = std::min(r1, r2);
  if (d <= std::abs(r1 - r2)) return M_PI * rmin * rmin;
  double c1 = std::clamp((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1), -1.0, 1.0);
  double c2 = std::clamp((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2), -1.0, 1.0);
  double k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2);
  return r1 * r1 * std::acos(c1) + r2 * r2 * std::acos(c2) - 0.5 * std::sqrt(std::max(0.0, k));
}

bool power_centre(const std::array<Vec3, 4>& x, const std::array<double, 4>& r, Vec3& out) {
  // Relative to x1: 2 e_i . q = |e_i|^2 - r_i^2 + r_1^2, i = 2..4 (less cancellation).
  Vec3 e[3];
  double rhs[3];
  for (int i = 0; i < 3; ++i) {
    e[i] = sub(x[i + 1], x[0]);
    rhs[i] = 0.5 * (dot(e[i], e[i]) - r[i + 1] * r[i + 1] + r[0] * r[0]);
  }
  double det = dot(e[0], cross(e[1], e[2]));
  double edge_scale = norm(e[0]) * norm(e[1]) * norm(e[2]);
  if (!(std::abs(det) > 1e-12 * edge_scale)) return false;
  // Cramer: q = (rhs0 (e1 x e2) + rhs1 (e2 x e0) + rhs2 (e0 x e1)) / det
  Vec3 q = scale(cross(e[1], e[2]), rhs[0]);
  q = add(q, scale(cross(e[2], e[0]), rhs[1]));
  q = add(q, scale(cross(e[0], e[1]), rhs[2]));
  out = add(x[0], scale(q, 1.0 / det));
  return true;
}

CellVoid cell_void(const std::array<Vec3, 4>& x, const std::array<double, 4>& r) {
  CellVoid cv{};
  cv.tet_volume = tetrahedron_volume(x[0], x[1], x[2], x[3]);
  cv.sector_crosses_face = false;
  static const int opp[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
  for (int i = 0; i < 4; ++i) {
    const auto& o = opp[i];
    cv.solid_angle[i] = solid_angle(x[i], x[o[0]], x[o[1]], x[o[2]]);
    cv.sector_sum += cv.solid_angle[i] * r[i] * r[i] * r[i] / 3.0;
    // height of vertex i above its opposite face = 3 V / area(face)
    double face_area = 0.5 * norm(cross(sub(x[o[1]], x[o[0]]), sub(x[o[2]], x[o[0]])));
    if (face_area > 0 && 3.0 * cv.tet_volume / face_area < r[i]) cv.sector_crosses_face = true;
  }
  static const int edge[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}, {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  for (const auto& e : edge) {
    double d = norm(sub(x[e[1]], x[e[0]]));
    double lv = lens_volume(r[e[0]], r[e[1]], d);
    if (lv > 0) cv.lens_addback += lv * dihedral_angle(x[e[0]], x[e[1]], x[e[2]], x[e[3]]) / (2.0 * M_PI);
  }
  cv.void_volume = cv.tet_volume - cv.sector_sum + cv.lens_addback;
  return cv;
}

FacetGeometry facet_geometry(const std::array<Vec3, 3>& x, const std::array<double, 3>& r) {
  FacetGeometry f{};
  Vec3 n = cross(sub(x[1], x[0]), sub(x[2], x[0]));
  double ln = norm(n);
  f.triangle_area = 0.5 * ln;
  f.normal = ln > 0 ? scale(n, 1.0 / ln) : Vec3{0, 0, 0};
  f.angle = {interior_angle(x[0], x[1], x[2]), interior_angle(x[1], x[2], x[0]), interior_angle(x[2], x[0], x[1])};
  double lens = 0;
  for (int k = 0; k < 3; ++k) {
    f.solid_area += 0.5 * f.angle[k] * r[k] * r[k];
    int l = (k + 1) % 3;
    lens += 0.5 * lens_area(r[k], r[l], norm(sub(x[l], x[k])));
  }
  f.raw_void_area = f.triangle_area - f.solid_area;
  f.void_area = std::max(0.0, f.raw_void_area + lens);
  return f;
}

double inscribed_radius(const std::array<Vec3, 3>& x, const std::array<double, 3>& r) {
  return constriction(facet_section(x, r)).r;
}

double msp_radius(const std::array<Vec3, 3>& x, const std::array<double, 3>& r) {
  const double r_ins = inscribed_radius(x, r);
  if (!(r_ins > 0)) return 0.0;
  FacetGeometry fg = facet_geometry(x, r);
  double d[3];  // d[k]: distance between disc k and disc k+1
  for (int k = 0; k < 3; ++k) d[k] = norm(sub(x[(k + 1) % 3], x[k]));

  // f(rho) = gas area - rho * (gas-solid length + gas-liquid length)
  auto balance = [&](double rho) {
    double corner_area = 0, liquid_len = 0;
    double used_angle[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      int l = (k + 1) % 3;
      double a = r[k] + rho, b = r[l] + rho, dk = d[k];
      if (dk >= a + b || dk <= std::abs(a - b)) continue;  // no meniscus bridges this pair
      double ak = std::acos(std::clamp((dk * dk + a * a - b * b) / (2 * dk * a), -1.0, 1.0));
      double al = std::acos(std::clamp((dk * dk + b * b - a * a) / (2 * dk * b), -1.0, 1.0));
      double beta = M_PI - ak - al;
      double tri = 0.5 * dk * a * std::sin(ak);
      corner_area += tri - 0.5 * ak * r[k] * r[k] - 0.5 * al * r[l] * r[l] - 0.5 * beta * rho * rho +
                     0.5 * lens_area(r[k], r[l], dk);
      liquid_len += beta * rho;
      used_angle[k] += ak;
      used_angle[l] += al;
    }
    double solid_len = 0;
    for (int k = 0; k < 3; ++k) solid_len += r[k] * std::max(0.0, fg.angle[k] - used_angle[k]);
    double gas_area = fg.void_area - corner_area;
    return gas_area - rho * (solid_len + liquid_len);
  };

  double lo = 0.0, hi = r_ins;
  double flo = fg.void_area, fhi = balance(hi);
  if (!(flo > 0) || fhi >= 0) return r_ins;  // no balance below the inscribed radius
  // Illinois regula falsi: superlinear, keeps the bracket
  int side = 0;
  for (int it = 0; it < 100 && (hi - lo) > 1e-14 * r_ins; ++it) {
    double m = (lo * fhi - hi * flo) / (fhi - flo);
    if (!(m > lo && m < hi)) m = 0.5 * (lo + hi);
    double fm = balance(m);
    if (fm > 0) {
      lo = m;
      flo = fm;
      if (side == -1) fhi *= 0.5;
      side = -1;
    } else {
      hi = m;
      fhi = fm;
      if (side == 1) flo *= 0.5;
      side = 1;
    }
    if (fm == 0) return m;
  }
  return 0.5 * (lo + hi);
}

}  // namespace poredry::geometry

namespace poredry::geometry {

double cap_volume(double r, double h) {
  if (h >= r) return 0.0;
  double a = r - h;  // cap height
  return M_PI * a * a * (3.0 * r - a) / 3.0;
}

double segment_area(double r, double h) {
  if (h >= r) return 0.0;
  return r * r * std::acos(std::clamp(h / r, -1.0, 1.0)) - h * std::sqrt(std::max(0.0, r * r - h * h));
}

}  // namespace poredry::geometry

namespace poredry::geometry {

std::vector<std::size_t> convex_hull_2d(const std::vector<std::array<double, 2>>& pts) {
  std::vector<std::size_t> idx(pts.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return pts[a] < pts[b]; });
  auto turn = [&](std::size_t o, std::size_t a, std::size_t b) {
    return (pts[a][0] - pts[o][0]) * (pts[b][1] - pts[o][1]) - (pts[a][1] - pts[o][1]) * (pts[b][0] - pts[o][0]);
  };
  std::vector<std::size_t> h(2 * idx.size() + 1);
  std::size_t m = 0;
  for (std::size_t i = 0; i < idx.size(); ++i) {
    while (m >= 2 && turn(h[m - 2], h[m - 1], idx[i]) <= 0) --m;
    h[m++] = idx[i];
  }
  for (std::size_t i = idx.size() - 1, t = m + 1; i-- > 0;) {
    while (m >= t && turn(h[m - 2], h[m - 1], idx[i]) <= 0) --m;
    h[m++] = idx[i];
  }
  h.resize(m > 1 ? m - 1 : m);
  return h;
}

double polygon_area(const std::vector<std::array<double, 2>>& pts, const std::vector<std::size_t>& hull) {
  double a = 0;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const auto& p = pts[hull[i]];
    const auto& q = pts[hull[(i + 1) % hull.size()]];
    a += p[0] * q[1] - q[0] * p[1];
  }
  return 0.5 * std::abs(a);
}

std::vector<Vec3> clipped_corners(const std::vector<Vec3>& centres, const std::vector<int>& faces, const SampleBox& box) {
  std::vector<Vec3> pts;
  const int nf = static_cast<int>(faces.size());
  for (const auto& c : centres)
    for (int mask = 0; mask < (1 << nf); ++mask) {
      Vec3 p = c;
      int axes = 0;
      bool ok = true;
      for (int k = 0; k < nf; ++k)
        if (mask & (1 << k)) {
          int ax = SampleBox::axis(faces[k]);
          if (axes & (1 << ax)) ok = false;
          axes |= 1 << ax;
          p = box.project(faces[k], p);
        }
      if (ok) pts.push_back(p);
    }
  return pts;
}

PlaneFace plane_face(const std::vector<Vec3>& centres, const std::vector<double>& radii, const std::vector<int>& walls,
                     int w, const SampleBox& box) {
  const int ax = SampleBox::axis(w), u = (ax + 1) % 3, v = (ax + 2) % 3;
  std::vector<std::array<double, 2>> pts;
  std::vector<std::size_t> owner;  // the centre whose foot the corner is, or npos
  constexpr std::size_t npos = static_cast<std::size_t>(-1);
  for (const auto& c : clipped_corners(centres, walls, box)) {
    if (c[ax] != box.plane(w)) continue;
    pts.push_back({c[u], c[v]});
    std::size_t who = npos;
    for (std::size_t k = 0; k < centres.size(); ++k)
      if (c == box.project(w, centres[k])) who = k;
    owner.push_back(who);
  }
  const std::vector<std::size_t> h = convex_hull_2d(pts);
  PlaneFace f;
  f.area = polygon_area(pts, h);
  if (h.size() < 3) return f;  // a degenerate polygon has no corners to own
  for (std::size_t i = 0; i < h.size(); ++i) {
    const std::size_t k = owner[h[i]];
    if (k == npos) continue;
    const double hgt = box.distance(w, centres[k]), R = radii[k];
    if (hgt >= R) continue;
    const auto& a = pts[h[i]];
    const auto& pr = pts[h[(i + h.size() - 1) % h.size()]];
    const auto& nx = pts[h[(i + 1) % h.size()]];
    f.sphere.push_back(k);
    f.angle.push_back(interior_angle(Vec3{a[0], a[1], 0}, Vec3{pr[0], pr[1], 0}, Vec3{nx[0], nx[1], 0}));
    f.rho.push_back(std::sqrt(R * R - hgt * hgt));
  }
  return f;
}

double PlaneFace::solid_area() const {
  double s = 0;
  for (std::size_t k = 0; k < sphere.size(); ++k) s += 0.5 * angle[k] * rho[k] * rho[k];
  return s;
}

WallFace strip_face(const Vec3& a, const Vec3& b, int f, const SampleBox& box) {
  const Vec3 n = SampleBox::normal(f);
  WallFace w;
  w.area = 0.5 * (box.distance(f, a) + box.distance(f, b)) * norm(sub(box.project(f, a), box.project(f, b)));
  w.angle = {interior_angle(a, b, add(a, n)), interior_angle(b, a, add(b, n))};
  const Vec3 c = cross(sub(b, a), n);
  const double l = norm(c);
  w.normal = l > 0 ? scale(c, 1.0 / l) : Vec3{0, 0, 0};
  return w;
}

WallFace corner_face(const Vec3& a, int f0, int f1, const SampleBox& box) {
  const Vec3 n0 = SampleBox::normal(f0), n1 = SampleBox::normal(f1);
  WallFace w;
  w.area = SampleBox::axis(f0) == SampleBox::axis(f1) ? 0.0 : box.distance(f0, a) * box.distance(f1, a);
  w.angle = {std::acos(std::clamp(dot(n0, n1), -1.0, 1.0)), 0.0};
  const Vec3 c = cross(n0, n1);
  const double l = norm(c);
  w.normal = l > 0 ? scale(c, 1.0 / l) : Vec3{0, 0, 0};
  return w;
}

}  // namespace poredry::geometry
