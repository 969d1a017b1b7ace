"""One source of truth for a network's physics: a network file holds its entry pressures and
records the entry-radius method and surface tension they came from; `dry --network` uses
them, refuses a config that says otherwise, and its summary records what was used."""
import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import run

DUMP = Path(__file__).resolve().parents[1] / "fixtures" / "poly500.dump"
MSP = '[network]\nentry_radius = "msp"\n'
INSCRIBED_LOW_TENSION = '[network]\nentry_radius = "inscribed"\n[liquid]\nsurface_tension_N_m = 0.03\n'


def toml(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def options(out):
    return json.loads((out / "summary.json").read_text())["options"]


def curve(out):
    return np.genfromtxt(out / "drying.csv", delimiter=",", names=True)


@pytest.fixture(scope="module")
def msp_network(tmp_path_factory):
    d = tmp_path_factory.mktemp("msp")
    run(["network", DUMP, "--entry-radius", "msp", "--out", d / "msp.h5"])
    return d / "msp.h5"


@pytest.mark.parametrize("text, key, file_value", [
    ('[network]\nentry_radius = "inscribed"\n', '[network] entry_radius = "inscribed"', '"msp"'),
    ("[liquid]\nsurface_tension_N_m = 0.03\n", "[liquid] surface_tension_N_m = 0.03 N/m", "0.0727 N/m"),
])
def test_a_config_that_contradicts_the_file_is_refused_naming_both(msp_network, tmp_path, text, key, file_value):
    cfg = toml(tmp_path, "c.toml", text)
    p = run(["dry", "--network", msp_network, "--config", cfg, "--out", tmp_path / "o", "--quiet"], check=False)
    assert p.returncode == 2
    assert f"{cfg}:2: {key} contradicts the network file {msp_network}" in p.stderr
    assert f"computed with {file_value}" in p.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_the_file_physics_is_used_and_recorded(msp_network, tmp_path):
    """A config silent on the physics dries with the file's: the same run as the dump dried
    with the same physics in the config (emptied pores and times to the last digit)."""
    run(["dry", "--network", msp_network, "--out", tmp_path / "net", "--quiet"])
    run(["dry", DUMP, "--config", toml(tmp_path, "msp.toml", MSP), "--out", tmp_path / "dump", "--quiet"])
    o = options(tmp_path / "net")
    assert (o["entry_radius"], o["surface_tension_N_m"], o["entry_pressures_from"]) == ("msp", 0.0727, "network file")
    assert options(tmp_path / "dump")["entry_pressures_from"] == "config"
    a, b = curve(tmp_path / "net"), curve(tmp_path / "dump")
    assert len(a) == len(b) > 1000
    assert (a["emptied_pore"] == b["emptied_pore"]).all()
    assert (a["time_s"] == b["time_s"]).all()


def test_network_takes_the_config(tmp_path):
    """`network --config` builds with the config's method and surface tension: drying that
    file with the same config equals drying the dump with it; a flag against the config is refused."""
    cfg = toml(tmp_path, "c.toml", INSCRIBED_LOW_TENSION)
    run(["network", DUMP, "--config", cfg, "--out", tmp_path / "c.h5"])
    with h5py.File(tmp_path / "c.h5") as f:
        assert f.attrs["option.entry_radius"] == "inscribed"
        assert float(f.attrs["option.surface_tension_N_m"]) == 0.03
        r, pe = f["throat.radius"][:], f["throat.entry_pressure"][:]
        assert np.allclose(pe[r > 0], 2 * 0.03 / r[r > 0], rtol=1e-15)
    run(["dry", "--network", tmp_path / "c.h5", "--config", cfg, "--out", tmp_path / "net", "--quiet"])
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "dump", "--quiet"])
    assert options(tmp_path / "net")["surface_tension_N_m"] == 0.03
    a, b = curve(tmp_path / "net"), curve(tmp_path / "dump")
    assert (a["emptied_pore"] == b["emptied_pore"]).all() and (a["time_s"] == b["time_s"]).all()

    p = run(["network", DUMP, "--config", cfg, "--entry-radius", "msp", "--out", tmp_path / "x.h5"], check=False)
    assert p.returncode == 2
    assert f'--entry-radius msp contradicts {cfg}:2: [network] entry_radius = "inscribed"' in p.stderr
    p = run(["network", DUMP, "--config", cfg, "--surface-tension", "0.05", "--out", tmp_path / "x.h5"], check=False)
    assert p.returncode == 2 and f"--surface-tension 0.05 contradicts {cfg}:4" in p.stderr
    assert not (tmp_path / "x.h5").exists()


def test_a_file_that_records_nothing_dries_with_its_own_pressures(msp_network, tmp_path):
    """A network from another tool (no option.* attributes): its entry pressures as they are,
    a warning, and the summary says the method is not recorded."""
    foreign = tmp_path / "foreign.h5"
    shutil.copy(msp_network, foreign)
    with h5py.File(foreign, "r+") as f:
        for k in [k for k in f.attrs if k.startswith("option.")]:
            del f.attrs[k]
    p = run(["dry", "--network", foreign, "--config", toml(tmp_path, "c.toml", INSCRIBED_LOW_TENSION),
             "--out", tmp_path / "o", "--max-jumps", 200])
    assert "does not record how its entry pressures were computed" in p.stderr + p.stdout
    o = options(tmp_path / "o")
    assert (o["entry_radius"], o["entry_pressures_from"]) == ("not recorded", "network file (not recorded)")
    run(["dry", "--network", msp_network, "--out", tmp_path / "m", "--max-jumps", 200, "--quiet"])
    assert (curve(tmp_path / "o")["emptied_pore"] == curve(tmp_path / "m")["emptied_pore"]).all()


@pytest.mark.parametrize("edit, message", [
    (lambda f: f["throat.entry_pressure"].__setitem__(7, f["throat.entry_pressure"][7] * 1.01),
     "throat.entry_pressure row 7 = "),
    (lambda f: f.attrs.__delitem__("option.surface_tension_N_m"),
     "records attribute option.entry_radius but not option.surface_tension_N_m"),
    (lambda f: f.attrs.__setitem__("option.entry_radius", "washburn"), "attribute option.entry_radius: "),
    (lambda f: f.attrs.__setitem__("option.surface_tension_N_m", "-0.07"),
     "attribute option.surface_tension_N_m = '-0.07': must be a positive number"),
    (lambda f: f.attrs.__setitem__("option.surface_tension_N_m", np.bytes_(b"0.0727x")),
     "attribute option.surface_tension_N_m = '0.0727x'"),
])
def test_recorded_physics_is_validated(msp_network, tmp_path, edit, message):
    bad = tmp_path / "bad.h5"
    shutil.copy(msp_network, bad)
    with h5py.File(bad, "r+") as f:
        edit(f)
    p = run(["dry", "--network", bad, "--out", tmp_path / "o", "--quiet"], check=False)
    assert p.returncode == 2 and f"{bad}: " in p.stderr and message in p.stderr, p.stderr
