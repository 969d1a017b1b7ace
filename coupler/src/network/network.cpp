// What a network must satisfy before anything dries on it: every array its length, every
// index in range, every number finite and in its physical range. A network file is checked
// like a dump; a network the builder made is checked before it is written. And what the
// network says of the sample as a whole: its conductance and dry effective diffusivity.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Sparse>
#include <Eigen/IterativeLinearSolvers>
#include <fmt/format.h>

#include "poredry/error.hpp"
#include "poredry/network.hpp"

namespace poredry {

void Network::validate(const std::string& source) const {
  const std::size_t np = n_pores(), nt = n_throats();
  auto rows = [&](std::size_t n, std::size_t want, const char* name) {
    if (n != want) throw Error(fmt::format("{}: {} has {} rows, expected {}", source, name, n, want));
  };
  rows(pore_centre.size(), np, "pore.centre");
  rows(pore_spheres.size(), np, "pore.spheres");
  rows(pore_surface.size(), np, "pore.surface");
  rows(pore_surface_area.size(), np, "pore.surface_area");
  rows(pore_surface_distance.size(), np, "pore.surface_distance");
  rows(pore_surface_entry_pressure.size(), np, "pore.surface_entry_pressure");
  rows(throat_area.size(), nt, "throat.area");
  rows(throat_radius.size(), nt, "throat.radius");
  rows(throat_length.size(), nt, "throat.length");
  rows(throat_entry_pressure.size(), nt, "throat.entry_pressure");
  if (!pore_walls.empty()) rows(pore_walls.size(), np, "pore.walls");
  if (!throat_facet_void_area.empty()) rows(throat_facet_void_area.size(), nt, "throat.facet_void_area");
  if (!throat_centre_to_facet.empty()) rows(throat_centre_to_facet.size(), nt, "throat.centre_to_facet");

  auto bad = [&](const char* name, std::size_t i, double v, const char* need) {
    return Error(fmt::format("{}: {}[{}] = {}: must be {}", source, name, i, v, need));
  };
  // a pressure threshold: positive, +inf for a closed face; NaN and negatives are errors
  auto threshold = [](double v) { return v > 0; };
  for (int a = 0; a < 3; ++a)
    if (!(std::isfinite(box_lo[a]) && std::isfinite(box_hi[a]) && box_hi[a] > box_lo[a]))
      throw Error(fmt::format("{}: the box (attributes box_lo, box_hi) is empty or not finite along {}: lo {}, hi {}",
                              source, "xyz"[a], box_lo[a], box_hi[a]));

  double volume = 0;
  for (std::size_t p = 0; p < np; ++p) {
    if (!(pore_volume[p] >= 0) || !std::isfinite(pore_volume[p]))
      throw bad("pore.volume", p, pore_volume[p], "finite and >= 0 (m^3)");
    volume += pore_volume[p];
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(pore_centre[p][a])) throw bad("pore.centre", p, pore_centre[p][a], "finite (m)");
    if (pore_surface[p] > 1) throw bad("pore.surface", p, pore_surface[p], "0 or 1");
    if (!(pore_surface_area[p] >= 0) || !std::isfinite(pore_surface_area[p]))
      throw bad("pore.surface_area", p, pore_surface_area[p], "finite and >= 0 (m^2)");
    if (!(pore_surface_distance[p] >= 0) || !std::isfinite(pore_surface_distance[p]) ||
        (pore_surface[p] && !(pore_surface_distance[p] > 0)))
      throw bad("pore.surface_distance", p, pore_surface_distance[p], "finite, and > 0 for a surface pore (m)");
    if (!threshold(pore_surface_entry_pressure[p]))
      throw bad("pore.surface_entry_pressure", p, pore_surface_entry_pressure[p], "> 0 (Pa; inf for no open face)");
    if (!pore_walls.empty() && pore_walls[p] >= 64) throw bad("pore.walls", p, pore_walls[p], "a 6-bit mask of box faces");
  }
  if (np > 0 && !(volume > 0))
    throw Error(fmt::format("{}: every pore.volume is 0: the network holds no liquid", source));
  if (!(std::abs(void_volume - volume) <= 1e-9 * volume))
    throw Error(fmt::format("{}: attribute void_volume = {} disagrees with the sum of pore.volume = {} (relative {:.2g}): "
                            "the file was edited or is damaged",
                            source, void_volume, volume, volume > 0 ? std::abs(void_volume / volume - 1) : 0.0));
  if (hidden_spheres < 0) throw Error(fmt::format("{}: attribute hidden_spheres = {}: must be >= 0", source, hidden_spheres));

  std::vector<std::pair<std::array<std::int64_t, 2>, std::size_t>> pairs(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    const auto [a, b] = throat_conns[t];
    for (auto p : {a, b})
      if (p < 0 || static_cast<std::size_t>(p) >= np)
        throw Error(fmt::format("{}: throat.conns row {} names pore {}, but there are {} pores", source, t, p, np));
    if (a == b) throw Error(fmt::format("{}: throat.conns row {} joins pore {} to itself", source, t, a));
    pairs[t] = {{std::min(a, b), std::max(a, b)}, t};
    if (!(throat_length[t] > 0) || !std::isfinite(throat_length[t]))
      throw bad("throat.length", t, throat_length[t], "finite and > 0 (m)");
    if (!(throat_area[t] >= 0) || !std::isfinite(throat_area[t]))
      throw bad("throat.area", t, throat_area[t], "finite and >= 0 (m^2)");
    if (!(throat_radius[t] >= 0) || !std::isfinite(throat_radius[t]))
      throw bad("throat.radius", t, throat_radius[t], "finite and >= 0 (m)");
    if (!threshold(throat_entry_pressure[t]))
      throw bad("throat.entry_pressure", t, throat_entry_pressure[t], "> 0 (Pa; inf for a closed throat)");
    if (!throat_facet_void_area.empty() && !std::isfinite(throat_facet_void_area[t]))
      throw bad("throat.facet_void_area", t, throat_facet_void_area[t], "finite (m^2)");
    if (!throat_centre_to_facet.empty()) {
      const auto& d = throat_centre_to_facet[t];
      if (!(d[0] > 0 && d[1] > 0 && std::abs(d[0] + d[1] - throat_length[t]) <= 1e-9 * throat_length[t]))
        throw Error(fmt::format("{}: throat.centre_to_facet row {} = ({}, {}) m: both must be > 0 and sum to "
                                "throat.length {} m",
                                source, t, d[0], d[1], throat_length[t]));
    }
  }
  std::sort(pairs.begin(), pairs.end());
  for (std::size_t k = 1; k < pairs.size(); ++k)
    if (pairs[k].first == pairs[k - 1].first)
      throw Error(fmt::format("{}: throat.conns rows {} and {} both join pores {} and {}: a pair of pores shares one "
                              "throat",
                              source, pairs[k - 1].second, pairs[k].second, pairs[k].first[0], pairs[k].first[1]));
}

namespace {
struct Fnv1a {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  template <class V>
  void array(const V& v) {
    const std::uint64_t n = v.size();
    bytes(&n, sizeof n);  // the length too: [a][b] and [ab] differ
    if (n) bytes(v.data(), n * sizeof(v[0]));
  }
};
}  // namespace

std::string Network::fingerprint() const {
  Fnv1a f;
  f.array(pore_volume);
  f.array(pore_centre);
  f.array(pore_spheres);
  f.array(pore_surface);
  f.array(pore_surface_area);
  f.array(pore_surface_distance);
  f.array(pore_surface_entry_pressure);
  f.array(pore_walls);
  f.array(throat_conns);
  f.array(throat_area);
  f.array(throat_facet_void_area);
  f.array(throat_radius);
  f.array(throat_length);
  f.array(throat_centre_to_facet);
  f.array(throat_entry_pressure);
  f.bytes(box_lo.data(), sizeof box_lo);
  f.bytes(box_hi.data(), sizeof box_hi);
  return fmt::format("{:016x}", f.h);
}

std::vector<std::uint8_t> bottom_pores(const Network& net) {
  constexpr int kBottomFace = 4;  // z-lo: f = 2 axis + side, as the builder numbers the faces
  const std::size_t np = net.n_pores();
  double zmin = std::numeric_limits<double>::infinity();
  for (const auto& c : net.pore_centre) zmin = std::min(zmin, c[2]);
  const double tol = 1e-9 * (net.box_hi[2] - net.box_lo[2]);
  std::vector<std::uint8_t> bottom(np, 0);
  for (std::size_t p = 0; p < np; ++p)
    bottom[p] = net.pore_walls.empty() ? net.pore_centre[p][2] <= zmin + tol : (net.pore_walls[p] >> kBottomFace) & 1u;
  return bottom;
}

double sample_conductance(const Network& net, const std::vector<double>& g) {
  const std::size_t np = net.n_pores();
  if (g.size() != net.n_throats()) throw Error("internal: sample_conductance needs one conductance per throat");
  std::vector<std::int8_t> fixed(np, -1);  // -1 free, 0 top (0), 1 bottom (1)
  const std::vector<std::uint8_t> bottom = bottom_pores(net);
  for (std::size_t p = 0; p < np; ++p) {
    if (bottom[p]) fixed[p] = 1;
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) fixed[p] = 0;
  }
  std::vector<std::vector<std::pair<std::size_t, double>>> nb(np);
  for (std::size_t t = 0; t < net.n_throats(); ++t) {
    if (!(g[t] > 0)) continue;
    auto [a, b] = net.throat_conns[t];
    nb[a].push_back({static_cast<std::size_t>(b), g[t]});
    nb[b].push_back({static_cast<std::size_t>(a), g[t]});
  }
  // the free pores a fixed one reaches (others would make the system singular)
  std::vector<std::int64_t> index(np, -1);
  std::vector<std::size_t> free_pores, stack;
  std::vector<std::uint8_t> seen(np, 0);
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] >= 0) seen[p] = 1, stack.push_back(p);
  while (!stack.empty()) {
    const std::size_t p = stack.back();
    stack.pop_back();
    for (auto [q, gq] : nb[p])
      if (!seen[q]) {
        seen[q] = 1;
        index[q] = static_cast<std::int64_t>(free_pores.size());
        free_pores.push_back(q);
        stack.push_back(q);
      }
  }
  const std::int64_t n = static_cast<std::int64_t>(free_pores.size());
  std::vector<double> value(np, 0.0);
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] == 1) value[p] = 1.0;
  if (n > 0) {
    std::vector<Eigen::Triplet<double>> t;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
    for (std::int64_t r = 0; r < n; ++r) {
      double diag = 0;
      for (auto [q, gq] : nb[free_pores[r]]) {
        diag += gq;
        if (index[q] >= 0)
          t.emplace_back(r, index[q], -gq);
        else
          b[r] += gq * value[q];
      }
      t.emplace_back(r, r, diag);
    }
    Eigen::SparseMatrix<double> a(n, n);
    a.setFromTriplets(t.begin(), t.end());
    // Conjugate gradients preconditioned by an incomplete Cholesky factor, to a residual of
    // 1e-13 of the drive (a direct solve's digits): Eigen's simplicial LDL^T with AMD filled in
    // far more on 3-D networks (minutes and gigabytes at 100,000 particles), and CHOLMOD's
    // factors were no faster here (docs/benchmarks.md, network build)
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                             Eigen::IncompleteCholesky<double>>
        cg;
    cg.setTolerance(1e-13);
    cg.setMaxIterations(static_cast<Eigen::Index>(std::max<std::int64_t>(1000, 10 * n)));
    cg.compute(a);
    if (cg.info() != Eigen::Success) throw Error("the sample's Laplace problem could not be preconditioned");
    const Eigen::VectorXd x = cg.solve(b);
    if (cg.info() != Eigen::Success || !x.allFinite())
      throw Error(fmt::format("the sample's Laplace problem did not converge ({} iterations, residual {:.3g})",
                              cg.iterations(), cg.error()));
    for (std::int64_t r = 0; r < n; ++r) value[free_pores[r]] = x[r];
  }
  double into_top = 0;
  for (std::size_t p = 0; p < np; ++p)
    if (fixed[p] == 0)
      for (auto [q, gq] : nb[p]) into_top += gq * (value[q] - value[p]);
  return into_top;
}

SampleDiffusivity dry_effective_diffusivity(const Network& net) {
  SampleDiffusivity d;
  std::vector<double> g(net.n_throats(), 0.0);
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_open(t) && net.throat_length[t] > 0)
      g[t] = net.throat_area[t] / net.throat_length[t];
  const std::vector<std::uint8_t> bottom = bottom_pores(net);
  double z_top = 0, z_bottom = 0;
  std::size_t n_top = 0, n_bottom = 0;
  for (std::size_t p = 0; p < net.n_pores(); ++p) {
    if (net.pore_surface[p] && net.pore_surface_area[p] > 0) {
      z_top += net.pore_centre[p][2];
      ++n_top;
    } else if (bottom[p]) {
      z_bottom += net.pore_centre[p][2];
      ++n_bottom;
    }
  }
  if (n_top == 0 || n_bottom == 0) return d;
  d.length_m = z_top / n_top - z_bottom / n_bottom;
  d.area_m2 = (net.box_hi[0] - net.box_lo[0]) * (net.box_hi[1] - net.box_lo[1]);
  if (!(d.length_m > 0) || !(d.area_m2 > 0)) return d;
  d.ratio = sample_conductance(net, g) * d.length_m / d.area_m2;
  return d;
}

}  // namespace poredry
