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
    path = poredry.from_openpnm(pn, tmp_path / "cubic.h5", box_lo=lo, box_hi=hi)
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
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi)
    assert not list(tmp_path.iterdir())


def test_bad_values_and_a_missing_box_are_refused(tmp_path):
    pn, lo, hi = cubic(shape=(3, 3, 3))
    with pytest.raises(ValueError, match="the sample box is not known"):
        poredry.from_openpnm(pn, tmp_path / "x.h5")
    pn["pore.volume"][4] = np.nan
    with pytest.raises(ValueError, match="pore.volume holds NaN"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi)
    pn["pore.volume"][4] = -1e-12
    with pytest.raises(ValueError, match=r"pore.volume holds negative values \(first at row 4\)"):
        poredry.from_openpnm(pn, tmp_path / "x.h5", box_lo=lo, box_hi=hi)
    assert not list(tmp_path.iterdir())
