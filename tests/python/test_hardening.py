"""Inputs that are not files, outputs that would replace inputs, two runs into one folder,
damaged checkpoints, resumes of another run, and dumps as real LIGGGHTS scripts write them:
each refused with one clear error (exit 2), nothing lost, nothing hung."""
import fcntl
import json
import os
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import BIN, ROOT, run

FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"


def error_line(p):
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert p.returncode == 2 and len(errors) == 1, (p.returncode, p.stderr)
    return errors[0]


@pytest.mark.parametrize("option", ["config", "network", "dump"])
def test_a_fifo_is_refused_not_read(tmp_path, option):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    args = {"config": ["dry", FIXTURE, "--config", fifo], "network": ["dry", "--network", fifo],
            "dump": ["network", fifo]}[option]
    p = run([*args, "--out", tmp_path / "o"], check=False, timeout=60)  # a hang fails by the timeout
    assert "is a FIFO (named pipe), not a" in error_line(p)


def test_a_folder_as_config_is_refused(tmp_path):
    p = run(["config", "--check", tmp_path], check=False)
    assert f"{tmp_path}: is a folder, not a config file" in error_line(p)


def test_a_device_as_dump_is_refused(tmp_path):
    p = run(["network", "/dev/zero", "--out", tmp_path / "n.h5"], check=False, timeout=60)
    assert "/dev/zero: is a device" in error_line(p)


def test_an_out_folder_holding_an_input_is_refused(tmp_path):
    pack = tmp_path / "pack"
    pack.mkdir()
    shutil.copy(FIXTURE, pack / "packing.dump")
    (pack / "summary.json").write_text('{"the pack": "summary"}\n')
    p = run(["dry", pack / "packing.dump", "--out", pack], check=False)
    assert "holds the input" in error_line(p)
    assert json.loads((pack / "summary.json").read_text()) == {"the pack": "summary"}  # untouched
    o = tmp_path / "o"
    run(["dry", FIXTURE, "--out", o, "--snapshot-every", 100, "--max-jumps", 100, "--quiet"])
    before = (o / "snapshots.h5").read_bytes()
    p = run(["dry", "--network", o / "snapshots.h5", "--out", o], check=False)
    assert "holds the input" in error_line(p)
    assert (o / "snapshots.h5").read_bytes() == before


def test_two_runs_into_one_folder_do_not_mix(tmp_path):
    o = tmp_path / "o"
    o.mkdir()
    with open(o / ".poredry.lock", "w") as held:  # another run holds the folder
        fcntl.flock(held, fcntl.LOCK_EX)
        p = run(["dry", FIXTURE, "--out", o, "--max-jumps", 10], check=False)
        assert "another poredry run is writing into this folder" in error_line(p)
    assert sorted(x.name for x in o.iterdir()) == [".poredry.lock"]
    run(["dry", FIXTURE, "--out", o, "--max-jumps", 10, "--quiet"])  # free again


def test_tutorial_dump_with_a_repeated_column_reads(tmp_path):
    """LIGGGHTS' packing tutorial dumps `id type type x y z ix iy iz vx vy vz fx fy fz omegax
    omegay omegaz radius`: the repeated, identical `type` is accepted; the network is the one
    of the plain dump."""
    lines = FIXTURE.read_text().splitlines()
    head = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[head].split()[2:]
    want = "id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius".split()
    out = lines[:head] + ["ITEM: ATOMS " + " ".join(want)]
    for l in lines[head + 1:]:
        v = dict(zip(cols, l.split()))
        out.append(" ".join(v.get(c, "1" if c == "type" else "0") for c in want))
    tut = tmp_path / "tutorial.dump"
    tut.write_text("\n".join(out) + "\n")
    run(["network", tut, "--out", tmp_path / "a.h5"])
    run(["network", FIXTURE, "--out", tmp_path / "b.h5"])
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        assert np.array_equal(a["throat.conns"][()], b["throat.conns"][()])
        assert np.array_equal(a["pore.volume"][()], b["pore.volume"][()])
    # a repeated column that poredry reads, with copies that differ, is refused
    bad = tmp_path / "bad.dump"
    bad.write_text("\n".join(out[:head] + ["ITEM: ATOMS id x y z radius x"] +
                             [f"{l} 0.5" for l in (" ".join(r.split()[k] for k in (0, 3, 4, 5, 18))
                                                   for r in out[head + 1:])]) + "\n")
    p = run(["network", bad, "--out", tmp_path / "c.h5"], check=False)
    assert "column 'x' appears twice in the ATOMS header and its copies differ" in error_line(p)


# ---- checkpoints and resumes ------------------------------------------------------------------

@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    """A run stopped after 300 jumps with a checkpoint, to be damaged case by case."""
    d = tmp_path_factory.mktemp("stopped")
    run(["network", FIXTURE, "--out", d / "net.h5"])
    run(["dry", "--network", d / "net.h5", "--out", d / "run", "--max-jumps", 300, "--checkpoint-every", 100,
         "--quiet"])
    return d


def damaged(stopped_run, tmp_path, edit):
    shutil.copytree(stopped_run / "run", tmp_path / "run")
    with h5py.File(tmp_path / "run" / "checkpoint.h5", "r+") as f:
        edit(f)
    return tmp_path / "run"


def replace(name, data):
    def edit(f):
        del f[name]
        f[name] = data
    return edit


CHECKPOINT_CASES = {
    "changed_out_of_range": (replace("local.changed", np.array([10 ** 9])), "local.changed[0] = 1000000000 names no node"),
    "nan_u": (lambda f: replace("vapour.u", np.where(np.arange(f["vapour.u"].shape[0]) == 3, np.nan,
                                                     f["vapour.u"][()]))(f), "vapour.u[3] = nan"),
    "gas_short": (lambda f: replace("vapour.gas", f["vapour.gas"][()][:-1])(f), "dataset 'vapour.gas' has"),
    "liquid_short": (lambda f: replace("pore.liquid_volume", f["pore.liquid_volume"][()][:-1])(f),
                     "pores and"),
    "negative_liquid": (lambda f: replace("pore.liquid_volume", -f["pore.liquid_volume"][()])(f),
                        "pore.liquid_volume[0] = -"),
    "liquid_in_gas_pore": (lambda f: replace("vapour.gas", np.ones(f["vapour.gas"].shape, np.uint8))(f),
                           "is marked gas but holds"),
    "negative_step": (lambda f: f.attrs.__setitem__("step", -5), "attribute 'step' = -5: must be a whole number"),
    "huge_step": (lambda f: f.attrs.__setitem__("step", 1e300), "attribute 'step' = 1e+300"),
    "options_not_json": (lambda f: f.attrs.__setitem__("options", "{not json"), "is not the JSON object"),
    "missing_time": (lambda f: f.attrs.__delitem__("time_s"), "attribute 'time_s' missing"),
    "negative_wall_time": (lambda f: f.attrs.__setitem__("wall_time_total_s", -3.0),
                           "attribute 'wall_time_total_s' = -3: must be >= 0"),
    # heat's held temperatures: per vapour node, finite, > 0 K, and only in a heat run's checkpoint
    "negative_temperature": (lambda f: f.__setitem__("heat.T", np.full(f["vapour.u"].shape, -1.0)),
                             "heat.T[0] = -1: must be a finite temperature > 0 K"),
    "temperatures_short": (lambda f: f.__setitem__("heat.T", np.full(f["vapour.u"].shape[0] - 1, 290.0)),
                           "dataset 'heat.T' has"),
    "temperatures_without_heat": (lambda f: f.__setitem__("heat.T", np.full(f["vapour.u"].shape, 290.0)),
                                  "it holds temperatures (heat.T), but this run has [physics] heat off"),
    # a total 1 % off is not round-off: it belongs to another state
    "liquid_total_of_another_state": (lambda f: f.attrs.__setitem__("liquid_total_m3", f.attrs["liquid_total_m3"] * 1.01),
                                      "but the pores hold"),
}


@pytest.mark.parametrize("case", sorted(CHECKPOINT_CASES))
def test_a_damaged_checkpoint_is_refused(stopped_run, tmp_path, case):
    edit, fragment = CHECKPOINT_CASES[case]
    out = damaged(stopped_run, tmp_path, edit)
    before = (out / "drying.csv").read_bytes()
    p = run(["dry", "--network", stopped_run / "net.h5", "--out", out, "--resume", "--quiet"], check=False)
    assert fragment in error_line(p)
    assert (out / "drying.csv").read_bytes() == before  # the run's results are not lost


def test_a_checkpoint_total_off_by_round_off_resumes_from_its_pores(stopped_run, tmp_path):
    """Checkpoints of older builds hold a running liquid total that drifted from the pores' sum
    (1.4e-9 of the pore space after 546,628 jumps at 100,000 particles, which their resume
    refused). Such a total resumes, and the saturation is taken from the pores, not from it."""
    with h5py.File(stopped_run / "run" / "checkpoint.h5") as f:
        pores = float(np.sum(f["pore.liquid_volume"][()]))
    with h5py.File(stopped_run / "net.h5") as f:
        void = float(np.sum(f["pore.volume"][()]))
    out = damaged(stopped_run, tmp_path, lambda f: f.attrs.__setitem__("liquid_total_m3", pores + 3e-9 * void))
    run(["dry", "--network", stopped_run / "net.h5", "--out", out, "--resume", "--max-jumps", 301, "--checkpoint-every", 1,
         "--quiet"])
    last = (out / "drying.csv").read_text().splitlines()[-1].split(",")
    header = (out / "drying.csv").read_text().splitlines()[0].split(",")
    s301 = float(last[header.index("saturation")])
    with h5py.File(out / "checkpoint.h5") as f:  # written at jump 301
        assert f.attrs["step"] == 301
        after = float(np.sum(f["pore.liquid_volume"][()]))
        assert f.attrs["liquid_total_m3"] == pytest.approx(after, rel=1e-14, abs=1e-14 * void)
    # from the drifted total the saturation would be 3e-9 higher; the pores' sum to round-off
    assert s301 == pytest.approx(after / void, rel=0, abs=1e-15)


@pytest.fixture(scope="module")
def compensated_run(tmp_path_factory):
    """A compensated drying stopped after 300 jumps (its checkpoint holds the draining clock and
    the far-field share's estimate)."""
    d = tmp_path_factory.mktemp("compensated")
    (d / "c.toml").write_text('[solver]\nmode = "compensated"\n')
    run(["network", FIXTURE, "--out", d / "net.h5"])
    run(["dry", "--network", d / "net.h5", "--config", d / "c.toml", "--out", d / "run", "--max-jumps", 300,
         "--checkpoint-every", 100, "--quiet"])
    return d


@pytest.mark.parametrize("attr, value, fragment", [
    ("far_field_share", 1.5, "attribute 'far_field_share' = 1.5: must be in [0, 1]"),
    ("far_field_measures", -1, "attribute 'far_field_measures' = -1: must be a whole number >= 0"),
    ("far_field_measures", 2.5, "attribute 'far_field_measures' = 2.5: must be a whole number >= 0"),
    ("held_flux_kg_s", np.nan, "attribute 'held_flux_kg_s'"),
    # finite but impossible: the mass balance overflowed to NaN (found by test_fuzz.py)
    ("evaporated_compensation_kg", 1e308, "its compensation at most the mass itself"),
    ("evaporated_kg", 1.0, "the evaporated mass must be at most twice that"),
])
def test_a_damaged_compensated_checkpoint_is_refused(compensated_run, tmp_path, attr, value, fragment):
    out = damaged(compensated_run, tmp_path, lambda f: f.attrs.__setitem__(attr, value))
    before = (out / "drying.csv").read_bytes()
    p = run(["dry", "--network", compensated_run / "net.h5", "--config", compensated_run / "c.toml", "--out", out,
             "--resume", "--quiet"], check=False)
    assert fragment in error_line(p)
    assert (out / "drying.csv").read_bytes() == before


def test_a_compensated_checkpoint_without_a_measure_count_resumes(compensated_run, tmp_path):
    """Checkpoints written before far_field_measures existed resume; with a measured share they
    count as measured often enough, so the held-flux limit is the whole tolerance at once."""
    with h5py.File(compensated_run / "run" / "checkpoint.h5") as f:
        assert f.attrs["far_field_share"] > 0 and f.attrs["far_field_measures"] >= 1
    out = damaged(compensated_run, tmp_path, lambda f: f.attrs.__delitem__("far_field_measures"))
    run(["dry", "--network", compensated_run / "net.h5", "--config", compensated_run / "c.toml", "--out", out,
         "--resume", "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["final_saturation"] < 1e-3 and abs(summary["mass_balance_error"]) < 1e-12


def without_option(key):
    def edit(f):
        options = json.loads(f.attrs["options"])
        options.pop(key, None)  # a factor run no longer records amg_flux_tolerance at all
        f.attrs["options"] = json.dumps(options)
    return edit


def test_a_checkpoint_from_before_amg_flux_tolerance(compensated_run, tmp_path):
    """Checkpoints written before amg_flux_tolerance existed stopped every amg solve at 1e-6 of
    the drive: a run with the factor resumes from them (its options record 0); an amg run at
    the new default 0.1 would dry differently from the run it continues, and is refused."""
    out = damaged(compensated_run, tmp_path, without_option("amg_flux_tolerance"))
    run(["dry", "--network", compensated_run / "net.h5", "--config", compensated_run / "c.toml", "--out", out,
         "--resume", "--max-jumps", 310, "--quiet"])
    assert len((out / "drying.csv").read_text().splitlines()) == 311
    amg = tmp_path / "amg.toml"
    amg.write_text('[solver]\nmode = "compensated"\nfull_solver = "amg"\n')
    run(["dry", "--network", compensated_run / "net.h5", "--config", amg, "--out", tmp_path / "amg", "--max-jumps", 300,
         "--checkpoint-every", 100, "--quiet"])
    with h5py.File(tmp_path / "amg" / "checkpoint.h5", "r+") as f:
        without_option("amg_flux_tolerance")(f)
    before = (tmp_path / "amg" / "drying.csv").read_bytes()
    p = run(["dry", "--network", compensated_run / "net.h5", "--config", amg, "--out", tmp_path / "amg", "--resume",
             "--quiet"], check=False)
    assert "does not record amg_flux_tolerance" in error_line(p)
    assert (tmp_path / "amg" / "drying.csv").read_bytes() == before


def test_resume_refuses_another_network(stopped_run, tmp_path):
    net = tmp_path / "halved.h5"
    shutil.copy(stopped_run / "net.h5", net)
    with h5py.File(net, "r+") as f:
        a = f["throat.area"][()]
        del f["throat.area"]
        f["throat.area"] = a / 2
    shutil.copytree(stopped_run / "run", tmp_path / "run")
    p = run(["dry", "--network", net, "--out", tmp_path / "run", "--resume"], check=False)
    assert "the run used network_fingerprint" in error_line(p) and "same DUMP or --network" in p.stderr


def test_resume_refuses_another_molar_mass(stopped_run, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[vapour]\nmolar_mass_kg_kmol = 28.0\n")
    shutil.copytree(stopped_run / "run", tmp_path / "run")
    p = run(["dry", "--network", stopped_run / "net.h5", "--config", cfg, "--out", tmp_path / "run", "--resume"],
            check=False)
    assert "the run used molar_mass_kg_kmol = 18.015, this config has 28.0" in error_line(p)


def test_resume_refuses_a_curve_shorter_than_its_checkpoint(stopped_run, tmp_path):
    shutil.copytree(stopped_run / "run", tmp_path / "run")
    csv = tmp_path / "run" / "drying.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:101]) + "\n")  # 100 of 300 rows
    p = run(["dry", "--network", stopped_run / "net.h5", "--out", tmp_path / "run", "--resume"], check=False)
    assert "the curve ends at step 100, the checkpoint is at step 300" in error_line(p)


def test_network_out_cannot_replace_its_dump(tmp_path):
    dump = tmp_path / "p.dump"
    shutil.copy(FIXTURE, dump)
    p = run(["network", dump, "--out", dump], check=False)
    assert "is the dump itself" in error_line(p)
    assert dump.read_bytes() == FIXTURE.read_bytes()


def test_a_boundary_layer_grid_too_fine_is_refused_before_allocating(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[boundary_layer]\ncell_size_m = 1e-9\n")
    p = run(["dry", FIXTURE, "--config", cfg, "--out", tmp_path / "o"], check=False, timeout=60)
    assert "more than the limit 2e+07: raise cell_size_m" in error_line(p)


READER_CASES = {"changed_out_of_range", "nan_u", "gas_short", "negative_liquid", "negative_step", "huge_step",
                "missing_time", "negative_wall_time", "negative_temperature", "temperatures_short"}  # the others are refused when the state meets the network (Drying::restore)


def test_sanitized_reader_reads_every_damaged_checkpoint(stopped_run, tmp_path):
    """The damaged checkpoints under AddressSanitizer + UndefinedBehaviorSanitizer: the reader's
    cases end in their error, the others read (and are refused later, as above)."""
    from test_bad_networks import SANITIZED
    if not SANITIZED.exists():
        pytest.skip(f"{SANITIZED} not built")
    d = tmp_path / "checkpoints"
    d.mkdir()
    rows = []
    for case, (edit, fragment) in sorted(CHECKPOINT_CASES.items()):
        f = d / f"{case}.h5"
        shutil.copy(stopped_run / "run" / "checkpoint.h5", f)
        with h5py.File(f, "r+") as h:
            edit(h)
        rows.append(f"{f.name}\t{'read' if case in READER_CASES else 'later'}\t{fragment}")
    (d / "expected.tsv").write_text("\n".join(rows) + "\n")
    env = dict(os.environ, POREDRY_BAD_CHECKPOINTS=str(d), ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    p = subprocess.run([SANITIZED, "--gtest_filter=BadCheckpoints.*"], capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 0 and "[  PASSED  ] 1 test" in p.stdout, p.stdout[-4000:] + p.stderr[-4000:]


def test_a_checkpoint_that_records_unused_options_as_0_resumes(stopped_run, tmp_path):
    """Older versions recorded the options a mode does not read as 0 (local_hops of the exact
    mode, viscosity_Pa_s with viscosity off, ...); they are left out now, and a checkpoint
    holding those placeholders still resumes. A real 0 against a set value is still refused."""
    old = {"local_hops": 0, "full_solve_every": 0, "held_flux_tolerance": 0.0, "amg_flux_tolerance": 0.0,
           "gravity_m_s2": 0.0, "viscosity_Pa_s": 0.0, "heat_W_m_K_air_solid_liquid": [], "latent_heat_J_kg": 0.0,
           "heat_bottom": "adiabatic", "heat_bottom_value": 0.0}

    def with_placeholders(f):
        options = json.loads(f.attrs["options"])
        assert not set(old) & set(options)  # none of them recorded by this version
        f.attrs["options"] = json.dumps(options | old)

    out = damaged(stopped_run, tmp_path, with_placeholders)
    run(["dry", "--network", stopped_run / "net.h5", "--out", out, "--resume", "--max-jumps", 310, "--quiet"])
    assert len((out / "drying.csv").read_text().splitlines()) == 311
    cfg = tmp_path / "v.toml"
    cfg.write_text("[physics]\nviscosity = true\n")
    p = run(["dry", "--network", stopped_run / "net.h5", "--config", cfg, "--out", out, "--resume", "--quiet"],
            check=False)
    assert "the run used viscosity = false" in error_line(p)
