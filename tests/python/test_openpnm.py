"""Network exchange with OpenPNM 3 (installed by the set-up without its optional PARDISO
solver): poredry's networks solved by OpenPNM's own algorithms, OpenPNM's networks dried by
poredry, and the round trip between the two."""
import json
import logging

import h5py
import numpy as np
import openpnm as op  # a test dependency (scripts/setup.sh): not skipped when missing
import pytest

import poredry
from poredry.exchange import REQUIRED

from conftest import ROOT, run

logging.getLogger("openpnm").setLevel(logging.ERROR)  # "PARDISO not installed": scipy's solver is used

COLUMN = '[boundary_layer]\nmodel = "column"\n'


@pytest.fixture(scope="module")
def dried(tmp_path_factory):
    out = tmp_path_factory.mktemp("openpnm")
    run(["network", ROOT / "tests" / "fixtures" / "poly500.dump", "--out", out / "net.h5"])
    (out / "column.toml").write_text(COLUMN)
    run(["dry", "--network", out / "net.h5", "--config", out / "column.toml", "--out", out / "column",
         "--snapshot-every", 300, "--quiet"])
    return out


def test_to_openpnm_uses_openpnms_names(dried):
    net = poredry.load_network(dried / "net.h5")
    pn = poredry.to_openpnm(net)
    assert isinstance(pn, op.network.Network) and pn.Np == net["pore.volume"].size and pn.Nt == len(net["throat.conns"])
    np.testing.assert_array_equal(pn["pore.coords"], net["pore.centre"])
    np.testing.assert_array_equal(pn["throat.cross_sectional_area"], net["throat.area"])
    np.testing.assert_array_equal(pn["throat.diameter"], 2 * net["throat.radius"])
    # poredry's open pores are a label in OpenPNM, under the z-max face's name
    assert pn["pore.top"].dtype == bool and pn.num_pores("top") == int(net["pore.surface"].sum()) > 0
    np.testing.assert_array_equal(pn["pore.top_open_area"], net["pore.surface_area"])
    np.testing.assert_array_equal(pn.params["poredry.box_hi"], net["attrs"]["box_hi"])
    assert pn.params["poredry.option.entry_radius"] == "inscribed"


def test_openpnm_fickian_diffusion_gives_the_saved_vapour_field(dried):
    """The vapour problem of a saved state set up in OpenPNM from the exported network alone
    (conductance D P M / (R T) A / L per open throat, a linear source g_bulk (u_bulk - u) per
    open top pore for the column boundary layer, the wet pores held at u*) and solved by
    FickianDiffusion equals poredry's field: both are direct solves of the same 2,600-pore
    system (measured 2e-14 of p_v*; 1e-12 leaves room for round-off only)."""
    net = poredry.load_network(dried / "net.h5")
    pn = poredry.to_openpnm(net)
    o = json.loads((dried / "column" / "summary.json").read_text())["options"]
    c = o["diffusivity_m2_s"] * o["pressure_Pa"] * o["molar_mass_kg_kmol"] / (o["gas_constant_J_kmol_K"] * o["temperature_K"])
    P, pstar = o["pressure_Pa"], o["vapour_pressure_Pa"]
    with h5py.File(dried / "column" / "snapshots.h5") as f:
        g = f["step_000600"]
        wet, pv_saved = g["pore.liquid_volume"][:] > 0, g["vapour.pv"][:]
    assert 0 < wet.sum() < pn.Np and pv_saved.shape == (pn.Np,)  # column model: no boundary-layer nodes

    air = op.phase.Phase(network=pn)
    open_throat = (pn["throat.cross_sectional_area"] > 0) & np.isfinite(pn["throat.entry_pressure"])
    air["throat.diffusive_conductance"] = np.where(
        open_throat, c * pn["throat.cross_sectional_area"] / pn["throat.length"], 0.0)
    open_top = pn["pore.top"] & (pn["pore.top_open_area"] > 0) & np.isfinite(pn["pore.top_entry_pressure"])
    g_bulk = np.where(open_top, c * pn["pore.top_open_area"] / (pn["pore.top_distance"] + o["boundary_layer_thickness_m"]), 0.0)
    air["pore.u"], air["pore.A1"], air["pore.A2"] = np.zeros(pn.Np), -g_bulk, np.zeros(pn.Np)
    air.add_model(propname="pore.bulk_link", model=op.models.physics.source_terms.linear, X="pore.u",
                  A1="pore.A1", A2="pore.A2", regen_mode="deferred")
    fd = op.algorithms.FickianDiffusion(network=pn, phase=air)
    fd.settings["quantity"] = "pore.u"
    fd.set_value_BC(pores=np.flatnonzero(wet), values=np.log((P - pstar) / P))  # the Stefan transform, p_v,inf = 0
    fd.set_source(propname="pore.bulk_link", pores=np.flatnonzero(~wet & open_top))
    fd.run(solver=op.solvers.ScipySpsolve())
    pv = P - P * np.exp(fd["pore.u"])
    assert np.abs(pv - pv_saved).max() <= 1e-12 * pstar


def test_round_trip_through_openpnm_dries_identically(dried, tmp_path):
    net = poredry.load_network(dried / "net.h5")
    back = poredry.from_openpnm(poredry.to_openpnm(net), tmp_path / "back.h5")
    again = poredry.load_network(back)
    for name in net:
        if name != "attrs":
            np.testing.assert_array_equal(again[name], net[name], err_msg=name)
    for name in ("box_lo", "box_hi", "hull_volume", "solid_volume", "option.entry_radius", "option.surface_tension_N_m"):
        np.testing.assert_array_equal(again["attrs"][name], net["attrs"][name], err_msg=name)
    run(["dry", "--network", back, "--config", dried / "column.toml", "--out", tmp_path / "run", "--quiet"])
    assert (tmp_path / "run" / "drying.csv").read_bytes() == (dried / "column" / "drying.csv").read_bytes()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["options"]["entry_pressures_from"] == "network file" and s["options"]["entry_radius"] == "inscribed"


def cubic(shape=(8, 8, 5), spacing=1e-4, gamma=0.0727):
    """A network OpenPNM made, with the properties poredry needs added as a user would."""
    pn = op.network.Cubic(shape=list(shape), spacing=spacing)
    pn.add_model_collection(op.models.collections.geometry.spheres_and_cylinders)
    pn.regenerate_models()
    pn["throat.entry_pressure"] = 2 * gamma / (0.5 * pn["throat.diameter"])  # Washburn, contact angle 0
    top = pn["pore.top"]
    # the top pores' open faces: a throat-sized circle each, at half a spacing below z = box top
    pn["pore.top_open_area"] = np.where(top, np.pi * (0.5 * pn["pore.diameter"]) ** 2 / 4, 0.0)
    pn["pore.top_distance"] = np.where(top, 0.5 * spacing, 0.0)
    pn["pore.top_entry_pressure"] = np.where(top, 2 * gamma / (0.25 * pn["pore.diameter"]), np.inf)
    return pn, np.zeros(3), np.array(shape, dtype=float) * spacing


def test_an_openpnm_network_dries_in_poredry(tmp_path):
    """A cubic OpenPNM network dries to the end; its first evaporation rate is the sum of the
    top pores' column links at u*, computed here from the OpenPNM arrays (1e-12: one sum)."""
    pn, lo, hi = cubic()
    path = poredry.from_openpnm(pn, tmp_path / "cubic.h5", box_lo=lo, box_hi=hi, length="conduit",
                                throat_volume="to_pores")
    (tmp_path / "column.toml").write_text(COLUMN)
    run(["dry", "--network", path, "--config", tmp_path / "column.toml", "--out", tmp_path / "run", "--quiet"])
    r = poredry.load_run(tmp_path / "run")
    s = r["summary"]
    assert s["stop_reason"] == "dry: every pore is empty" and s["n_pores"] == pn.Np
    assert s["options"]["entry_pressures_from"] == "network file (not recorded)"
    assert abs(s["mass_balance_error"]) < 1e-12
    o = s["options"]
    c = o["diffusivity_m2_s"] * o["pressure_Pa"] * o["molar_mass_kg_kmol"] / (o["gas_constant_J_kmol_K"] * o["temperature_K"])
    g = c * pn["pore.top_open_area"] / (pn["pore.top_distance"] + o["boundary_layer_thickness_m"])
    u_star = -np.log((o["pressure_Pa"] - o["vapour_pressure_Pa"]) / o["pressure_Pa"])
    assert r["curve"]["evaporation_rate_kg_s"][0] == pytest.approx(g.sum() * u_star, rel=1e-12)


@pytest.mark.parametrize("drop", sorted(set(REQUIRED) - {"pore.coords", "throat.conns"}))  # OpenPNM keeps these two
def test_a_missing_property_is_refused_by_name(tmp_path, drop):
    pn, lo, hi = cubic(shape=(3, 3, 3))
    del pn[drop]
    with pytest.raises(ValueError, match=rf"missing properties.*\n  {drop}: "):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi, length="conduit", throat_volume="to_pores")
    assert not list(tmp_path.iterdir())


def test_bad_values_and_a_missing_box_are_refused(tmp_path):
    pn, lo, hi = cubic(shape=(3, 3, 3))
    with pytest.raises(ValueError, match="the sample box is not known"):
        poredry.from_openpnm(pn, tmp_path / "x.h5")
    pn["pore.volume"][4] = np.nan
    with pytest.raises(ValueError, match="pore.volume holds NaN"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi, length="conduit", throat_volume="to_pores")
    pn["pore.volume"][4] = -1e-12
    with pytest.raises(ValueError, match=r"pore.volume holds negative values \(first at row 4\)"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi, length="conduit", throat_volume="to_pores")
    assert not list(tmp_path.iterdir())


def test_to_openpnm_labels_faces_sizes_and_closed_throats(dried):
    net = poredry.load_network(dried / "net.h5")
    net["throat.entry_pressure"][7] = np.inf  # as a closed throat would be
    pn = poredry.to_openpnm(net)
    walls = net["pore.walls"].astype(int)
    for bit, label in ((0, "left"), (1, "right"), (2, "front"), (3, "back"), (4, "bottom")):
        np.testing.assert_array_equal(pn["pore." + label], (walls >> bit) & 1 == 1, err_msg=label)
        assert pn.num_pores(label) > 0, label
    assert (pn["pore.surface"] == ((walls != 0) | pn["pore.top"])).all()
    np.testing.assert_allclose(np.pi / 6 * pn["pore.diameter"] ** 3, net["pore.volume"], rtol=1e-12)
    assert pn["throat.closed"].sum() == 1 and pn["throat.closed"][7]
    assert pn["throat.cross_sectional_area"][7] == 0 and net["throat.area"][7] > 0


def poredry_deff(tmp_path, network):
    """D_eff / delta as `poredry network` reports it for a dump, or `poredry scene` for a file."""
    import re
    out = run(["scene", "--network", network])
    m = re.search(r"D_eff / delta: ([0-9.e+-]+) on the network", out.stdout)
    assert m, out.stdout
    return float(m.group(1))


def test_dry_effective_diffusivity_matches_openpnm(dried, tmp_path):
    """The dry network's D_eff / delta through the sample: poredry's (scene, and the network
    command's log) against OpenPNM's FickianDiffusion on the exported network, conductance
    A / L per open throat, c = 1 at the bottom pores and 0 at the open top pores, D_eff =
    rate L / (A_box) with L between the mean heights of the two sets. Two direct solves of
    the same system, printed to eight digits: 1e-6 is the round-off of the printing."""
    net = poredry.load_network(dried / "net.h5")
    pn = poredry.to_openpnm(net)
    air = op.phase.Phase(network=pn)
    open_throat = (pn["throat.cross_sectional_area"] > 0) & np.isfinite(pn["throat.entry_pressure"])
    air["throat.diffusive_conductance"] = np.where(open_throat, pn["throat.cross_sectional_area"] / pn["throat.length"], 0)
    top = pn["pore.top"] & (pn["pore.top_open_area"] > 0)
    bottom = pn["pore.bottom"] & ~top
    fd = op.algorithms.FickianDiffusion(network=pn, phase=air)
    fd.set_value_BC(pores=np.flatnonzero(bottom), values=1.0)
    fd.set_value_BC(pores=np.flatnonzero(top), values=0.0)
    fd.run(solver=op.solvers.ScipySpsolve())
    rate = abs(fd.rate(pores=np.flatnonzero(top))[0])
    z = pn["pore.coords"][:, 2]
    lo, hi = net["attrs"]["box_lo"], net["attrs"]["box_hi"]
    deff = rate * (z[top].mean() - z[bottom].mean()) / ((hi[0] - lo[0]) * (hi[1] - lo[1]))
    ours = poredry_deff(tmp_path, dried / "net.h5")
    assert ours == pytest.approx(deff, rel=1e-6)
    log = run(["network", ROOT / "tests" / "fixtures" / "poly500.dump", "--out", tmp_path / "again.h5"])
    assert f"D_eff / delta = {ours:.8g}" in log.stdout + log.stderr
    # the Bruggeman estimate eps^1.5 is far above a packing's own value
    eps = net["attrs"]["void_volume"] / net["attrs"]["hull_volume"]
    assert eps ** 1.5 > 1.3 * deff
    print(f"D_eff / delta: poredry {ours:.6g}, OpenPNM {deff:.6g}, Bruggeman {eps ** 1.5:.4g}")


def test_from_openpnm_refuses_what_it_cannot_dry_right(tmp_path):
    pn, lo, hi = cubic(shape=(4, 4, 4))
    ok = dict(box_lo=lo, box_hi=hi, length="conduit", throat_volume="to_pores")
    with pytest.raises(ValueError, match=r"length=None: say what throat.length is"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi, throat_volume="to_pores")
    with pytest.raises(ValueError, match=r"throat.volume holds .* of the void\), which poredry's pores would not hold"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi, length="conduit")
    with pytest.raises(ValueError, match=r"16 pore\(s\) outside the box"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", **dict(ok, box_hi=hi - [0, 0, 0.6e-4]))
    d = pn["pore.top_distance"].copy()
    pn["pore.top_distance"][pn["pore.top"]] = 0.0
    with pytest.raises(ValueError, match=r"pore.top_distance must be positive"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", **ok)
    pn["pore.top_distance"] = d
    top = pn["pore.top"].copy()
    pn["pore.top"] = np.zeros(pn.Np, dtype=bool)
    with pytest.raises(ValueError, match="no pore is open to the air"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", **ok)
    pn["pore.top"] = top
    assert not list(tmp_path.iterdir())
    # what the two explicit choices do
    path = poredry.from_openpnm(pn, tmp_path / "x.h5", **ok)
    got = poredry.load_network(path)
    conns = pn["throat.conns"]
    spacing = np.linalg.norm(pn["pore.coords"][conns[:, 1]] - pn["pore.coords"][conns[:, 0]], axis=1)
    np.testing.assert_allclose(got["throat.length"], spacing, rtol=1e-15)
    assert (pn["throat.length"] < 0.9 * spacing).all()  # OpenPNM's conduit length is shorter
    np.testing.assert_allclose(got["pore.volume"].sum(), pn["pore.volume"].sum() + pn["throat.volume"].sum(), rtol=1e-12)
    # poredry scene sees the real porosity of the network from OpenPNM (void over box volume)
    out = run(["scene", "--network", path]).stdout
    box = np.prod(hi - lo)
    porosity = float(out.split("porosity ")[1].split()[0])
    assert porosity == pytest.approx(got["pore.volume"].sum() / box, abs=1e-4) and porosity > 0.05


def test_invasion_order_matches_openpnms_invasion_percolation(tmp_path):
    """A 15^3 OpenPNM cubic lattice with OpenPNM's geometry and Washburn entry pressures
    (contact angle 0 for the water, so 180 degrees through the invading air), one air pore
    above each top pore linked by that pore's open-face entry pressure, and OpenPNM's
    InvasionPercolation from the air pores, beside `poredry dry` of the same network: while
    the liquid is one cluster, drying is invasion percolation, so the same pores empty in
    the same order (up to ties); and at every jump, the emptied pore has the lowest entry
    pressure on its own cluster's front (the capillary pumping of the paper), to round-off."""
    n, spacing, gamma = 15, 1e-4, 0.0727
    np.random.seed(0)  # OpenPNM's pore seeds
    pn, lo, hi = cubic(shape=(n, n, n), spacing=spacing, gamma=gamma)
    pn["throat.entry_pressure"] = 0.0  # replaced by OpenPNM's own model
    air = op.phase.Air(network=pn)
    air["pore.contact_angle"] = 180.0
    air["pore.surface_tension"] = gamma
    air.add_model(propname="throat.entry_pressure", model=op.models.physics.capillary_pressure.washburn)
    air.regenerate_models()
    pn["throat.entry_pressure"] = air["throat.entry_pressure"]
    assert (pn["throat.entry_pressure"] > 0).all()
    path = poredry.from_openpnm(pn, tmp_path / "lattice.h5", box_lo=lo, box_hi=hi, length="conduit",
                                throat_volume="to_pores")
    run(["dry", "--network", path, "--out", tmp_path / "run", "--quiet"])
    curve = poredry.load_run(tmp_path / "run")["curve"]
    emptied = np.asarray(curve["emptied_pore"]).astype(int)
    clusters = np.asarray(curve["n_clusters"]).astype(int)

    # OpenPNM: the lattice plus an air pore above each top pore
    top = np.flatnonzero(pn["pore.top"])
    ip_net = op.network.Network(coords=np.vstack([pn["pore.coords"], pn["pore.coords"][top] + [0, 0, spacing]]),
                                conns=np.vstack([pn["throat.conns"], np.c_[top, pn.Np + np.arange(top.size)]]))
    ip_air = op.phase.Phase(network=ip_net)
    ip_air["throat.entry_pressure"] = np.concatenate([pn["throat.entry_pressure"], pn["pore.top_entry_pressure"][top]])
    ip = op.algorithms.InvasionPercolation(network=ip_net, phase=ip_air)
    ip.set_inlet_BC(pores=pn.Np + np.arange(top.size))
    ip.run()
    seq = ip["pore.invasion_sequence"][:pn.Np]
    order = np.argsort(seq, kind="stable")

    conns = pn["throat.conns"]
    pe = pn["throat.entry_pressure"]
    face = np.where(pn["pore.top"], pn["pore.top_entry_pressure"], np.inf)

    split = int(np.flatnonzero(clusters >= 2)[0])  # the first jump after which two clusters are left
    # OpenPNM's thresholds come from its pore sizes (a throat is as wide as the smaller of its
    # pores' seeds), so many tie, and the two codes break ties differently (poredry on the pore
    # index); after a tie each goes on from another front, both correct. So: the same pores in
    # the same order up to the first tie or the split, whichever comes first, and a tie there.
    first = np.flatnonzero(emptied[:split + 1] != order[:split + 1])
    same = int(first[0]) if first.size else split + 1
    assert same > 50
    if first.size:
        gas = np.zeros(pn.Np, dtype=bool)
        gas[emptied[:same]] = True
        threshold = face.copy()
        for t, (a, b) in enumerate(conns):
            if gas[a] != gas[b]:
                w = b if gas[a] else a
                threshold[w] = min(threshold[w], pe[t])
        assert threshold[emptied[same]] == pytest.approx(threshold[order[same]], rel=1e-12), "not a tie"
    print(f"the same {same} pores in the same order (the liquid first splits at jump {split + 1})")

    # after the split: the emptied pore is its cluster's lowest threshold to gas
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csg
    adj = sp.coo_matrix((np.ones(len(conns)), (conns[:, 0], conns[:, 1])), shape=(pn.Np, pn.Np)).tocsr()
    gas = np.zeros(pn.Np, dtype=bool)
    checked = 0
    for k, p in enumerate(emptied):
        if k <= split or k % 7 == 0:  # every jump of one cluster, then a sample (each check labels anew)
            wet = ~gas
            sub = adj[wet][:, wet]
            _, label = csg.connected_components(sub, directed=False)
            lab = np.full(pn.Np, -1)
            lab[wet] = label
            to_gas = np.where(gas[conns[:, 0]] ^ gas[conns[:, 1]], pe, np.inf)
            threshold = face.copy()
            wet_end = np.where(gas[conns[:, 0]], conns[:, 1], conns[:, 0])
            np.minimum.at(threshold, wet_end, to_gas)
            mine = (lab == lab[p]) & wet
            assert threshold[p] <= threshold[mine].min() * (1 + 1e-12), (k, p)
            checked += 1
        gas[p] = True
    assert checked > split + 100
