"""`poredry network`: the HDF5 contract of docs/formats.md, VTK files, errors."""
import math
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from conftest import read_dump, run

PORE = {"pore.volume": (), "pore.centre": (3,), "pore.spheres": (4,), "pore.surface": (), "pore.surface_area": (),
        "pore.surface_distance": (), "pore.surface_entry_pressure": ()}
THROAT = {"throat.conns": (2,), "throat.area": (), "throat.radius": (), "throat.length": (),
          "throat.entry_pressure": ()}
ATTRS = ["hull_volume", "solid_volume", "void_volume", "hidden_spheres", "box_lo", "box_hi"]


@pytest.fixture(scope="module")
def network(poly_pack, tmp_path_factory):
    out = tmp_path_factory.mktemp("net")
    proc = run(["network", poly_pack / "packing.dump", "--out", out / "net.h5", "--vtk", out / "vtk"])
    return out, proc


def test_hdf5_contract(network, poly_pack):
    out, proc = network
    atoms, box = read_dump(poly_pack / "packing.dump")
    with h5py.File(out / "net.h5", "r") as f:
        n_pores = f["pore.volume"].shape[0]
        n_throats = f["throat.conns"].shape[0]
        for name, tail in PORE.items():
            assert f[name].shape == (n_pores, *tail), name
        for name, tail in THROAT.items():
            assert f[name].shape == (n_throats, *tail), name
        for a in ATTRS:
            assert a in f.attrs, a
        assert f["pore.surface"].dtype == bool
        vol = f["pore.volume"][:]
        conns = f["throat.conns"][:]
        spheres = f["pore.spheres"][:]
        assert (vol > 0).all()
        assert conns.min() >= 0 and conns.max() < n_pores
        assert (f["throat.length"][:] > 0).all()
        # pore.spheres holds dump ids, -1 for the wall vertices
        ids = set(int(i) for i in atoms["id"]) | {-1}
        assert set(np.unique(spheres).tolist()) <= ids
        # the network fills the box: pores + solid = box volume, to round-off
        box_volume = math.prod(hi - lo for lo, hi in box)
        assert f.attrs["hull_volume"] == pytest.approx(box_volume, rel=1e-5)  # box printed to 6 digits in the dump
        assert vol.sum() == pytest.approx(f.attrs["void_volume"], rel=1e-12)
        solid = sum(4 / 3 * math.pi * r**3 for r in atoms["radius"])
        # solid inside the box = spheres less overlaps (~1 % overlaps: lenses are ~1e-4 of the solid)
        assert f.attrs["solid_volume"] == pytest.approx(solid, rel=2e-3)
        surface = f["pore.surface"][:]
        assert surface.sum() > 20
        pe = f["pore.surface_entry_pressure"][:]
        assert np.isfinite(pe[surface]).any() and np.isinf(pe[~surface]).all()
        assert f["pore.surface_area"][:][surface].sum() > 0
        # entry pressure of a throat: 2 gamma / r (inscribed, the default)
        r, p = f["throat.radius"][:], f["throat.entry_pressure"][:]
        open_ = r > 0
        assert np.allclose(p[open_], 2 * 0.0727 / r[open_], rtol=1e-12)
        assert np.isinf(p[~open_]).all()
    assert "pores" in proc.stdout and "hidden spheres" in proc.stdout and "porosity" in proc.stdout


def vtk_arrays(path):
    """Parses a VTK XML PolyData file strictly and returns (piece attributes, {name: values})."""
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "PolyData"
    piece = root.find("PolyData/Piece")
    arrays = {}
    for da in piece.iter("DataArray"):
        arrays[da.get("Name")] = np.array(da.text.split(), dtype=float).reshape(-1, int(da.get("NumberOfComponents")))
    return piece.attrib, arrays


def test_vtk_files_open_back(network):
    out, _ = network
    with h5py.File(out / "net.h5", "r") as f:
        n_pores, n_throats = f["pore.volume"].shape[0], f["throat.conns"].shape[0]
        vol = f["pore.volume"][:]
        conns = f["throat.conns"][:]
    piece, a = vtk_arrays(out / "vtk" / "pores.vtp")
    assert int(piece["NumberOfPoints"]) == n_pores == len(a["Points"]) == len(a["volume"])
    assert np.array_equal(a["volume"][:, 0], vol)
    piece, a = vtk_arrays(out / "vtk" / "throats.vtp")
    assert int(piece["NumberOfLines"]) == n_throats == len(a["radius"])
    assert np.array_equal(a["connectivity"][:, 0].reshape(-1, 2), conns)
    piece, a = vtk_arrays(out / "vtk" / "particles.vtp")
    assert int(piece["NumberOfPoints"]) == len(a["radius"]) == 500


def test_msp_entry_radius(poly_pack, tmp_path):
    run(["network", poly_pack / "packing.dump", "--out", tmp_path / "a.h5"])
    run(["network", poly_pack / "packing.dump", "--out", tmp_path / "b.h5", "--entry-radius", "msp"])
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        ra, rb = a["throat.radius"][:], b["throat.radius"][:]
        assert b.attrs["option.entry_radius"] == "msp"
        open_ = ra > 0
        assert (rb[open_] <= ra[open_] * (1 + 1e-12)).all()
        assert np.allclose(b["throat.entry_pressure"][:][open_], 0.0727 / rb[open_], rtol=1e-12)


def test_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.dump"
    bad.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
                   "ITEM: ATOMS id x y z radius\n1 0.5 0.5 0.5 -2\n")
    p = run(["network", bad, "--out", tmp_path / "n.h5"], check=False)
    assert p.returncode == 2
    assert f"{bad}:10: atom 1 has radius -2" in p.stderr
    assert not (tmp_path / "n.h5").exists()
    p = run(["network", tmp_path / "missing.dump", "--out", tmp_path / "n.h5"], check=False)
    assert p.returncode == 2 and "cannot open the dump file" in p.stderr
