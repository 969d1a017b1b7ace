// Throat constrictions: the circle tangent to a throat's three solids, and the largest
// circle in its open region (docs/network.md, "Throat constriction").
#include <algorithm>
#include <cmath>
#include <limits>

#include "poredry/geometry.hpp"

namespace poredry::geometry {

namespace {

// A boundary of the open region: a disc (the open side is outside it) or a line (the open
// side is where n . p > offset).
struct Boundary {
  bool disc;
  Point2 c{0, 0};
  double r = 0;
  Point2 n{0, 0};
  double offset = 0;
};

double distance_to(const Boundary& b, const Point2& p) {
  if (b.disc) return std::hypot(p[0] - b.c[0], p[1] - b.c[1]) - b.r;
  return b.n[0] * p[0] + b.n[1] * p[1] - b.offset;
}

// The polygon's edges as lines with their normals into the polygon; empty for a polygon
// without area.
std::vector<Boundary> polygon_edges(const std::vector<Point2>& poly) {
  std::vector<Boundary> out;
  const std::size_t n = poly.size();
  if (n < 3) return out;
  double area2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 &a = poly[i], &b = poly[(i + 1) % n];
    area2 += a[0] * b[1] - b[0] * a[1];
  }
  if (area2 == 0 || !std::isfinite(area2)) return out;
  const double orient = area2 > 0 ? 1.0 : -1.0;  // counter-clockwise: the inside is on the left
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 &a = poly[i], &b = poly[(i + 1) % n];
    const double dx = b[0] - a[0], dy = b[1] - a[1], len = std::hypot(dx, dy);
    if (!(len > 0)) continue;
    Boundary e{false};
    e.n = {-orient * dy / len, orient * dx / len};
    e.offset = e.n[0] * a[0] + e.n[1] * a[1];
    out.push_back(e);
  }
  return out;
}

double polygon_size(const std::vector<Point2>& poly) {
  double s = 0;
  for (const auto& a : poly)
    for (const auto& b : poly) s = std::max(s, std::hypot(a[0] - b[0], a[1] - b[1]));
  return s;
}

// Circles at equal distance rho >= 0 from three boundaries, each on its open side: up to
// two. Lines give linear equations n . p - rho = offset; discs |p - c|^2 = (r + rho)^2,
// whose differences to the first disc are linear too, so the centre is p = A + B rho and
// the first disc's equation is a quadratic in rho. A degenerate triple (parallel lines,
// collinear centres) has no isolated solution and gives none.
int equidistant_circles(const Boundary* b[3], Circle2 out[2]) {
  const Boundary* disc0 = nullptr;
  for (int i = 0; i < 3; ++i)
    if (b[i]->disc) {
      disc0 = b[i];
      break;
    }
  if (!disc0) {  // three lines: a 3x3 linear system
    double m[3][3], s[3];
    for (int i = 0; i < 3; ++i) {
      m[i][0] = b[i]->n[0];
      m[i][1] = b[i]->n[1];
      m[i][2] = -1.0;
      s[i] = b[i]->offset;
    }
    auto det3 = [](double a[3][3]) {
      return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
             a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    };
    const double d = det3(m);
    if (!(std::abs(d) > 1e-12)) return 0;
    double x[3];
    for (int k = 0; k < 3; ++k) {
      double mk[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) mk[i][j] = j == k ? s[i] : m[i][j];
      x[k] = det3(mk) / d;
    }
    if (!(x[2] >= 0)) return 0;
    out[0] = {{x[0], x[1]}, x[2]};
    return 1;
  }
  // relative to the first disc's centre q = p - c0 (less cancellation)
  double m[2][2], k[2], s[2];
  double row_scale[2];
  for (int i = 0, row = 0; i < 3; ++i) {
    if (b[i] == disc0) continue;
    if (b[i]->disc) {
      const double ex = b[i]->c[0] - disc0->c[0], ey = b[i]->c[1] - disc0->c[1];
      m[row][0] = 2 * ex;
      m[row][1] = 2 * ey;
      k[row] = 2 * (b[i]->r - disc0->r);
      s[row] = ex * ex + ey * ey - b[i]->r * b[i]->r + disc0->r * disc0->r;
    } else {
      m[row][0] = b[i]->n[0];
      m[row][1] = b[i]->n[1];
      k[row] = -1.0;
      s[row] = b[i]->offset - (b[i]->n[0] * disc0->c[0] + b[i]->n[1] * disc0->c[1]);
    }
    row_scale[row] = std::hypot(m[row][0], m[row][1]);
    ++row;
  }
  const double det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
  if (!(std::abs(det) > 1e-12 * row_scale[0] * row_scale[1])) return 0;
  // q = A + B rho solves m q = s - k rho
  const double A[2] = {(s[0] * m[1][1] - m[0][1] * s[1]) / det, (m[0][0] * s[1] - s[0] * m[1][0]) / det};
  const double B[2] = {(-k[0] * m[1][1] + m[0][1] * k[1]) / det, (-m[0][0] * k[1] + k[0] * m[1][0]) / det};
  // |A + B rho|^2 = (r0 + rho)^2
  const double r0 = disc0->r;
  const double qa = B[0] * B[0] + B[1] * B[1] - 1.0;
  const double qb = 2.0 * (A[0] * B[0] + A[1] * B[1] - r0);
  const double qc = A[0] * A[0] + A[1] * A[1] - r0 * r0;
  double roots[2];
  int n = 0;
  if (std::abs(qa) < 1e-12) {
    if (qb != 0) roots[n++] = -qc / qb;
  } else {
    const double disc = qb * qb - 4 * qa * qc;
    if (disc < 0) return 0;
    const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));  // stable quadratic roots
    roots[n++] = q / qa;
    if (q != 0) roots[n++] = qc / q;
  }
  int found = 0;
  for (int i = 0; i < n; ++i) {
    const double rho = roots[i];
    if (!(rho >= 0) || !std::isfinite(rho)) continue;
    out[found++] = {{disc0->c[0] + A[0] + B[0] * rho, disc0->c[1] + A[1] + B[1] * rho}, rho};
  }
  return found;
}

// Points where two boundaries with opposite normals are equidistant: the middle of the gap
// between two discs, or between a disc and a line on the perpendicular from its centre.
int opposite_pair(const Boundary& a, const Boundary& b, Circle2& out) {
  if (a.disc && b.disc) {
    const double dx = b.c[0] - a.c[0], dy = b.c[1] - a.c[1], d = std::hypot(dx, dy);
    const double rho = 0.5 * (d - a.r - b.r);
    if (!(rho > 0)) return 0;
    const double t = (a.r + rho) / d;
    out = {{a.c[0] + t * dx, a.c[1] + t * dy}, rho};
    return 1;
  }
  if (!a.disc && !b.disc) return 0;  // parallel lines: the ridge ends where a third boundary is equidistant
  const Boundary& disc = a.disc ? a : b;
  const Boundary& line = a.disc ? b : a;
  const double h = distance_to(line, disc.c);
  const double rho = 0.5 * (h - disc.r);
  if (!(rho > 0)) return 0;
  const double t = disc.r + rho;  // from the centre towards the line
  out = {{disc.c[0] - t * line.n[0], disc.c[1] - t * line.n[1]}, rho};
  return 1;
}

}  // namespace

double clearance(const Section& s, const Point2& p) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& e : polygon_edges(s.polygon)) d = std::min(d, distance_to(e, p));
  for (const auto& w : s.walls) d = std::min(d, w.n[0] * p[0] + w.n[1] * p[1] - w.offset);
  for (const auto& c : s.discs) d = std::min(d, std::hypot(p[0] - c.c[0], p[1] - c.c[1]) - c.r);
  return d;
}

Circle2 tangent_circle(const Section& s) {
  std::vector<Boundary> solids;
  for (const auto& c : s.discs) solids.push_back({true, c.c, c.r});
  for (const auto& w : s.walls) {
    Boundary l{false};
    l.n = w.n;
    l.offset = w.offset;
    solids.push_back(l);
  }
  const std::vector<Boundary> edges = polygon_edges(s.polygon);
  if (solids.size() != 3 || edges.empty()) return {};
  const double slack = 1e-9 * polygon_size(s.polygon);
  const Boundary* b[3] = {&solids[0], &solids[1], &solids[2]};
  Circle2 cand[2];
  const int n = equidistant_circles(b, cand);
  Circle2 best;
  for (int i = 0; i < n; ++i) {
    if (!(cand[i].r > 0)) continue;
    bool inside = true;
    for (const auto& e : edges) inside = inside && distance_to(e, cand[i].c) >= -slack;
    // the gap circle is the smaller of the two tangent circles (the other encloses the gap)
    if (inside && (best.r == 0 || cand[i].r < best.r)) best = cand[i];
  }
  return best;
}

Circle2 largest_open_circle(const Section& s) {
  std::vector<Boundary> bounds = polygon_edges(s.polygon);
  if (bounds.empty()) return {};
  for (const auto& w : s.walls) {
    Boundary l{false};
    l.n = w.n;
    l.offset = w.offset;
    bounds.push_back(l);
  }
  for (const auto& c : s.discs) bounds.push_back({true, c.c, c.r});
  const std::size_t n = bounds.size();
  Circle2 best;
  double best_clearance = 0;
  auto consider = [&](const Circle2& c) {
    double d = std::numeric_limits<double>::infinity();
    for (const auto& e : bounds) d = std::min(d, distance_to(e, c.c));
    if (d > best_clearance) {
      best_clearance = d;
      best = {c.c, d};
    }
  };
  Circle2 cand[2];
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      if (opposite_pair(bounds[i], bounds[j], cand[0])) consider(cand[0]);
      for (std::size_t k = j + 1; k < n; ++k) {
        const Boundary* b[3] = {&bounds[i], &bounds[j], &bounds[k]};
        const int m = equidistant_circles(b, cand);
        for (int q = 0; q < m; ++q) consider(cand[q]);
      }
    }
  return best;
}

Circle2 constriction(const Section& s) {
  const Circle2 t = tangent_circle(s);
  return t.r > 0 ? t : largest_open_circle(s);
}

Section facet_section(const std::array<Vec3, 3>& x, const std::array<double, 3>& r) {
  Vec3 u = sub(x[1], x[0]);
  const double lu = norm(u);
  Section s;
  if (!(lu > 0)) return s;
  u = scale(u, 1.0 / lu);
  const Vec3 w = sub(x[2], x[0]);
  Vec3 v = sub(w, scale(u, dot(w, u)));
  const double lv = norm(v);
  if (!(lv > 0)) return s;  // collinear centres: a facet without area
  v = scale(v, 1.0 / lv);
  s.polygon = {{0.0, 0.0}, {lu, 0.0}, {dot(w, u), dot(w, v)}};
  for (int k = 0; k < 3; ++k) s.discs.push_back({s.polygon[k], r[k]});
  return s;
}

}  // namespace poredry::geometry
