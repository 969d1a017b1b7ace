"""Where the sample ends: every command builds on the same sample, the packing's box at the
sides and bottom and the aggregate's surface at the top (the 99th percentile of the
particle tops), not the box top of the dump, which usually has headspace above the bed.
A lid at the box top is an option ([network] top = "lid"), warned about when it leaves
headspace; periodic sides are refused."""
import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import read_dump, run

DUMP = Path(__file__).resolve().parents[1] / "fixtures" / "poly500.dump"
LID = '[network]\ntop = "lid"\n'


def with_box_top(tmp_path, z_top):
    """poly500 with its box top moved to z_top [m] (headspace above the bed)."""
    lines = DUMP.read_text().splitlines()
    lines[7] = f"0 {z_top!r}"  # the z bounds line
    out = tmp_path / f"headspace_{z_top:.4g}.dump"
    out.write_text("\n".join(lines) + "\n")
    return out


def porosity(log):
    return float(re.search(r"porosity of the network ([0-9.]+)", log).group(1))


def surface_rule(dump):
    """The sample top, computed here: the 99th percentile of z + r, linear between order
    statistics, capped at the box top."""
    cols, box = read_dump(dump)
    tops = np.array(cols["z"]) + np.array(cols["radius"])
    return min(np.percentile(tops, 99, method="linear"), box[2][1])


@pytest.fixture(scope="module")
def headspace(tmp_path_factory):
    d = tmp_path_factory.mktemp("sample")
    dump = with_box_top(d, 4e-3)
    (d / "lid.toml").write_text(LID)
    logs = {}
    for name, dmp, extra in (("fixture", DUMP, []), ("surface", dump, []), ("lid", dump, ["--config", d / "lid.toml"])):
        p = run(["network", dmp, "--out", d / f"{name}.h5", *extra])
        logs[name] = p.stdout + p.stderr
    return d, dump, logs


def test_headspace_is_not_part_of_the_sample(headspace):
    d, dump, logs = headspace
    # poly500 was compacted against its lid: its surface reaches the box top, which stays
    assert porosity(logs["surface"]) == pytest.approx(porosity(logs["fixture"]), abs=2e-3)
    with h5py.File(d / "surface.h5") as f, h5py.File(d / "fixture.h5") as g:
        assert f.attrs["box_hi"][2] == pytest.approx(surface_rule(dump), rel=1e-12)
        assert g.attrs["box_hi"][2] == pytest.approx(surface_rule(DUMP), rel=1e-12)
        assert f.attrs["option.top"] == b"surface" or f.attrs["option.top"] == "surface"
        assert f["pore.volume"].shape[0] == pytest.approx(g["pore.volume"].shape[0], rel=0.02)
    assert "the aggregate's surface at z = " in logs["surface"] and "mean diameters below the box top" in logs["surface"]
    # a lid at the box top fills the headspace: what the old rule did silently, now a warning
    assert porosity(logs["lid"]) > 0.7
    assert re.search(r'\[network\] top = "lid" takes the box top z = 0.004 m as the open top, [0-9.]+ mean particle '
                     r"diameters above the aggregate's surface", logs["lid"])


def test_dry_from_the_dump_dries_the_same_sample(headspace, tmp_path):
    """`dry DUMP` builds the network as `network` does: the same drying as from the file."""
    d, dump, _ = headspace
    run(["dry", dump, "--out", tmp_path / "a", "--quiet"])
    run(["dry", "--network", d / "surface.h5", "--out", tmp_path / "b", "--quiet"])
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["n_pores"] == b["n_pores"]
    assert a["total_drying_time_s"] == pytest.approx(b["total_drying_time_s"], rel=1e-12)
    # and as the fixture without headspace, to the sliver of surface above its box top
    run(["dry", "--network", d / "fixture.h5", "--out", tmp_path / "c", "--quiet"])
    c = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert a["total_drying_time_s"] == pytest.approx(c["total_drying_time_s"], rel=0.02)


def test_scene_of_a_dump_uses_the_same_sample(headspace):
    d, dump, _ = headspace
    out = run(["scene", dump]).stdout
    assert float(out.split("porosity ")[1].split()[0]) == pytest.approx(0.384, abs=5e-3)


def test_periodic_sides_are_refused(tmp_path):
    lines = DUMP.read_text().splitlines()
    lines[4] = "ITEM: BOX BOUNDS pp ff ff"
    dump = tmp_path / "periodic.dump"
    dump.write_text("\n".join(lines) + "\n")
    p = run(["network", dump, "--out", tmp_path / "n.h5"], check=False)
    assert p.returncode == 2
    assert f"{dump}:5: periodic boundary 'pp' along x" in p.stderr
    assert not (tmp_path / "n.h5").exists()
