"""Throat constrictions against an independent computation: for a sample of the facets of a
random packing (tests/fixtures/poly500.dump) the network's throat.radius is compared with a
brute-force search for the constriction (a grid over the facet, then a constrained
optimiser from the best grid points), and no throat with open area is closed.

The rule (docs/network.md, "Throat constriction"): the circle tangent to the facet's three
discs when its centre lies in the facet triangle, which is the largest circle centred in
the triangle that no disc overlaps; otherwise the largest circle inside the triangle that no
disc overlaps (bounded by the triangle's edges too). The search finds both maxima
numerically, so it shares no code or formula with poredry's candidate enumeration."""
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.optimize import minimize

from conftest import read_dump, run

DUMP = Path(__file__).resolve().parents[1] / "fixtures" / "poly500.dump"


@pytest.fixture(scope="module")
def facets(tmp_path_factory):
    """(network arrays, {id: (centre, radius)}) of poly500 in both entry-radius modes."""
    d = tmp_path_factory.mktemp("constriction")
    nets = {}
    for mode in ("inscribed", "msp"):
        run(["network", DUMP, "--entry-radius", mode, "--out", d / f"{mode}.h5"])
        with h5py.File(d / f"{mode}.h5") as f:
            nets[mode] = {k: f[k][()] for k in ("throat.conns", "throat.radius", "throat.area", "pore.spheres",
                                                 "pore.surface", "pore.surface_area", "pore.surface_entry_pressure")}
    cols, _ = read_dump(DUMP)
    particles = {int(i): (np.array([x, y, z]), r)
                 for i, x, y, z, r in zip(cols["id"], cols["x"], cols["y"], cols["z"], cols["radius"])}
    return nets, particles


def interior_facets(net):
    """Throat index and the three particle ids of every throat between two cells of particles."""
    out = []
    for t, (a, b) in enumerate(net["throat.conns"]):
        sa, sb = set(net["pore.spheres"][a]), set(net["pore.spheres"][b])
        if -1 in sa or -1 in sb:
            continue
        shared = sorted(sa & sb)
        assert len(shared) == 3, (t, sa, sb)
        out.append((t, shared))
    return out


def in_plane(x):
    """The three centres in the facet's plane: x0 at the origin, x1 on the first axis."""
    u = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
    w = x[2] - x[0]
    v = w - (w @ u) * u
    v /= np.linalg.norm(v)
    return np.array([[0.0, 0.0], [np.linalg.norm(x[1] - x[0]), 0.0], [w @ u, w @ v]])


def edge_distances(tri, p):
    """Signed distances of points p (n x 2) to the triangle's edge lines, positive inside."""
    out = []
    for i in range(3):
        a, b, o = tri[i], tri[(i + 1) % 3], tri[(i + 2) % 3]
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([-t[1], t[0]])
        if n @ (o - a) < 0:
            n = -n
        out.append((p - a) @ n)
    return np.array(out)


def brute_force(tri, r, with_edges):
    """max over the triangle of the distance to the nearest disc (and, with_edges, to the
    nearest edge): grid, then SLSQP on max t s.t. every distance >= t from the 4 best points."""
    scale = np.ptp(tri, axis=0).max()
    g = np.linspace(0, 1, 121)
    u, v = np.meshgrid(g, g)
    keep = u + v <= 1
    p = tri[0] + u[keep][:, None] * (tri[1] - tri[0]) + v[keep][:, None] * (tri[2] - tri[0])

    def dist(q):
        q = np.atleast_2d(q)
        d = [np.linalg.norm(q - tri[k], axis=1) - r[k] for k in range(3)]
        return np.array(d)

    f = dist(p).min(axis=0)
    if with_edges:
        f = np.minimum(f, edge_distances(tri, p).min(axis=0))
    best, where = f.max(), p[np.argmax(f)]
    for i in np.argsort(f)[-4:]:
        z0 = np.array([*(p[i] / scale), f[i] / scale])
        cons = [{"type": "ineq", "fun": lambda z: dist(z[:2] * scale)[:, 0] / scale - z[2]},
                {"type": "ineq", "fun": lambda z: edge_distances(tri, np.atleast_2d(z[:2] * scale))[:, 0] / scale
                 - (z[2] if with_edges else 0.0)}]
        res = minimize(lambda z: -z[2], z0, constraints=cons, method="SLSQP", options={"ftol": 1e-15, "maxiter": 500})
        q = res.x[:2] * scale
        d = dist(q)[:, 0].min()
        e = edge_distances(tri, np.atleast_2d(q))[:, 0]
        value = min(d, e.min()) if with_edges else d
        if e.min() >= -1e-12 * scale and value > best:  # a feasible point: its true value
            best, where = value, q
    return best, where


def expected_radius(tri, r):
    """The rule of the docstring, found numerically: the disc-only maximum over the closed
    triangle is the tangent circle when it is reached inside the triangle; when it is
    reached on an edge, the tangent circle's centre is outside, and the largest circle
    inside the triangle is the constriction."""
    scale = np.ptp(tri, axis=0).max()
    disc_only, at = brute_force(tri, r, with_edges=False)
    if edge_distances(tri, at[None, :])[:, 0].min() > 1e-7 * scale:
        return disc_only, "tangent"
    return brute_force(tri, r, with_edges=True)[0], "edge"


def test_no_throat_with_open_area_is_closed(facets):
    nets, _ = facets
    for mode, net in nets.items():
        # the random packing overlaps by 0.5 % at most: every facet keeps open area
        assert (net["throat.area"] > 0).all()
        closed = np.flatnonzero(~(net["throat.radius"] > 0))
        assert closed.size == 0, f"{mode}: {closed.size} throats with open area closed, e.g. {closed[:5]}"
        surface = net["pore.surface"].astype(bool)
        open_face = surface & (net["pore.surface_area"] > 0)
        assert np.isfinite(net["pore.surface_entry_pressure"][open_face]).all(), mode


def test_radius_matches_a_brute_force_search(facets):
    """300 facets, every kind among them; 1e-6 relative is the optimiser's precision on a
    kink of the clearance (it converges to 1e-9 and better on these)."""
    nets, particles = facets
    net = nets["inscribed"]
    rng = np.random.default_rng(7)
    all_facets = interior_facets(net)
    sample = [all_facets[i] for i in rng.choice(len(all_facets), 300, replace=False)]
    kinds = {"tangent": 0, "edge": 0}
    worst = 0.0
    for t, ids in sample:
        x = np.array([particles[i][0] for i in ids])
        r = np.array([particles[i][1] for i in ids])
        want, kind = expected_radius(in_plane(x), r)
        kinds[kind] += 1
        got = net["throat.radius"][t]
        worst = max(worst, abs(got / want - 1))
        assert got == pytest.approx(want, rel=1e-6), (t, ids, kind, got, want)
    # the sample holds obtuse facets (the case that used to close) and acute ones
    assert kinds["edge"] >= 10 and kinds["tangent"] >= 100, kinds
    print(f"worst relative difference {worst:.2e} over {kinds}")


def test_msp_lies_below_the_constriction(facets):
    nets, _ = facets
    ins, msp = nets["inscribed"]["throat.radius"], nets["msp"]["throat.radius"]
    assert (msp > 0).all()
    assert (msp <= ins * (1 + 1e-12)).all()
