"""`poredry couple`: the coupled-drying script on a small packing, serial against 2 ranks."""
import csv
import json
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from conftest import ROOT, read_dump, run

SCRIPT = ROOT / "liggghts_inputs" / "couple.in"


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    out = tmp_path_factory.mktemp("pack")
    run(["pack", "--preset", "poly", "--particles", 300, "--seed", 2, "--out", out, "--quiet"])
    return out


def couple(tmp, pack, ranks=None):
    cfg = tmp / "c.toml"
    cfg.write_text("[coupling]\njumps_per_event = 100\ndem_steps_per_event = 200\noutput_every = 2\n")
    out = tmp / f"run{ranks or 1}"
    run(["couple", "--in", SCRIPT, "--config", cfg, "--out", out, "--var", "pack", pack, "--quiet"], ranks=ranks)
    return out


def test_coupled_drying_serial_equals_two_ranks(packed, tmp_path):
    a, b = couple(tmp_path, packed), couple(tmp_path, packed, ranks=2)
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert sa["mpi_ranks"] == 1 and sb["mpi_ranks"] == 2
    assert sa["stop_reason"].startswith(("dry", "1 liquid", "2 liquid", "3 liquid"))
    assert sa["n_jumps"] == sb["n_jumps"] and sa["total_drying_time_s"] == sb["total_drying_time_s"]
    ra, rb = (list(csv.DictReader(open(p / "coupling.csv"))) for p in (a, b))
    assert len(ra) == len(rb) == sa["events"]
    for x, y in zip(ra, rb):
        assert x["time_s"] == y["time_s"] and x["saturation"] == y["saturation"]  # to the last digit
        assert float(x["max_force_N"]) == pytest.approx(float(y["max_force_N"]), rel=1e-12)
    with h5py.File(a / "events.h5") as fa, h5py.File(b / "events.h5") as fb:
        assert sorted(fa) == sorted(fb)
        for name in fa:
            np.testing.assert_array_equal(fa[name]["pore.liquid_volume"][:], fb[name]["pore.liquid_volume"][:])
            fa_f, fb_f = fa[name]["particle.capillary_force"][:], fb[name]["particle.capillary_force"][:]
            scale = max(np.abs(fa_f).max(), 1e-30)
            assert np.abs(fa_f - fb_f).max() <= 1e-12 * scale
            # every liquid body in equilibrium: particles + walls sum to zero
            total = fa_f.sum(axis=0) + fa[name]["wall.capillary_force"][:].sum(axis=0)
            assert np.abs(total).max() <= 1e-10 * scale


def test_event_outputs(packed, tmp_path):
    out = couple(tmp_path, packed)
    s = json.loads((out / "summary.json").read_text())
    vtks = sorted((out / "vtk").glob("particles_*.vtp"))
    assert len(vtks) >= s["events"] // 2
    root = ET.parse(vtks[len(vtks) // 2]).getroot()
    piece = root.find("PolyData/Piece")
    arrays = {d.get("Name"): np.array(d.text.split(), float) for d in piece.iter("DataArray")}
    assert int(piece.get("NumberOfPoints")) == 300
    f = arrays["capillary_force"].reshape(-1, 3)
    assert np.allclose(np.linalg.norm(f, axis=1), arrays["capillary_force_magnitude"], rtol=1e-12)
    assert (out / "dem.dump").stat().st_size > 0  # the script's own LIGGGHTS dump


def test_missing_fix_is_reported(packed, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[coupling]\nfix_id = "nope"\n')
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", tmp_path / "o", "--var", "pack", packed], check=False)
    assert p.returncode == 2 and "defines no fix 'nope'" in p.stderr


def test_a_liggghts_error_ends_the_run_with_its_message(tmp_path):
    bad = tmp_path / "bad.in"
    bad.write_text(f"include {ROOT / 'tests' / 'fixtures' / 'free_particles.in'}\nbogus_command 1 2\n")
    p = run(["couple", "--in", bad, "--out", tmp_path / "o"], check=False)
    assert p.returncode != 0
    assert "LIGGGHTS stopped: ERROR: Unknown command: bogus_command 1 2" in p.stderr
    assert str(tmp_path / "o" / "log.liggghts") in p.stderr


def test_an_atom_style_without_radius_is_refused(tmp_path):
    p = run(["couple", "--in", ROOT / "tests" / "fixtures" / "atomic_style.in", "--out", tmp_path / "o"], check=False)
    assert p.returncode == 2 and "the atom style has no radius" in p.stderr


def test_a_bad_config_ends_both_ranks_with_one_message(packed, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[coupling]\njumps_per_evnt = 5\n")
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", tmp_path / "o", "--var", "pack", packed], ranks=2,
            check=False)
    assert p.returncode != 0
    assert p.stderr.count("unknown key (did you mean 'jumps_per_event'?)") == 1, p.stderr


def test_loader_and_force_field_plot_of_a_coupled_run(packed, tmp_path):
    import matplotlib.collections

    import poredry
    import poredry.plot

    out = couple(tmp_path, packed)
    r = poredry.load_run(out)
    assert r["kind"] == "couple" and len(r["curve"]["event"]) == r["summary"]["events"]
    snaps = poredry.plot.force_snapshots(r)
    assert len(snaps) == len(r["snapshots"]) >= 2
    dump, _ = read_dump(packed / "packing.dump")
    first = snaps[0]
    assert first["particle.position"].shape == (300, 3) and first["particle.capillary_force"].shape == (300, 3)
    # event 0 is the packing itself: positions and radii as dumped (17 digits)
    order = np.argsort(dump["id"])
    np.testing.assert_array_equal(first["particle.id"], np.array(dump["id"])[order])
    np.testing.assert_allclose(first["particle.radius"], np.array(dump["radius"])[order], rtol=1e-15)

    targets = (0.8, 0.4)
    fig = poredry.plot.force_field(r, targets)
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "x [mm]"]
    assert len(panels) == 2
    sat = np.array([s["saturation"] for s in snaps])
    for ax, target in zip(panels, targets):
        s = snaps[int(np.argmin(np.abs(sat - target)))]
        assert ax.get_ylabel() == "z [mm]" and ax.get_title().startswith(f"S = {s['saturation']:.2f}")
        sel = poredry.plot.slab_mask(s["particle.position"], s["particle.radius"])
        assert 0 < sel.sum() < 300
        discs = [c for c in ax.collections if isinstance(c, matplotlib.collections.PatchCollection)][0]
        np.testing.assert_allclose(discs.get_array(), np.linalg.norm(s["particle.capillary_force"][sel], axis=1),
                                   rtol=1e-15)
        arrows = [c for c in ax.collections if isinstance(c, matplotlib.quiver.Quiver)][0]
        np.testing.assert_allclose(arrows.U, s["particle.capillary_force"][sel, 0], rtol=1e-15)
        np.testing.assert_allclose(arrows.V, s["particle.capillary_force"][sel, 2], rtol=1e-15)
    assert fig.axes[-1].get_ylabel() == "capillary force |F| [N]"
    poredry.plot.main([str(out), "--out", str(tmp_path / "fig")])
    assert (tmp_path / "fig" / f"force_field_{out.name}.png").stat().st_size > 5000
    assert not (tmp_path / "fig" / "drying_curves.png").exists()  # a coupled run has no per-jump curve


@pytest.mark.parametrize("ranks", [None, 2])
def test_coupled_resume_from_an_event_checkpoint(packed, tmp_path, ranks):
    """A coupled run stopped at an event boundary and resumed (LIGGGHTS restart + drying
    state) has the uninterrupted run's drying: the same events, jumps, times and forces,
    serially and on 2 ranks (write_restart is collective)."""
    cfg = tmp_path / "c.toml"
    common = "[coupling]\njumps_per_event = 100\ndem_steps_per_event = 50\noutput_every = 2\n"
    cfg.write_text(common)
    args = ["--in", SCRIPT, "--config", cfg, "--var", "pack", packed, "--quiet"]
    run(["couple", "--out", tmp_path / "full", *args], ranks=ranks)
    part_cfg = tmp_path / "p.toml"
    part_cfg.write_text(common + "checkpoint_every = 4\nmax_events = 9\n")
    run(["couple", "--in", SCRIPT, "--config", part_cfg, "--var", "pack", packed, "--quiet", "--out", tmp_path / "part"], ranks=ranks)
    assert (tmp_path / "part" / "checkpoint.restart").exists()
    other = tmp_path / "o.toml"
    other.write_text(common.replace("jumps_per_event = 100", "jumps_per_event = 50"))
    p = run(["couple", "--in", SCRIPT, "--config", other, "--var", "pack", packed, "--out", tmp_path / "part",
             "--resume"], check=False, ranks=ranks)
    assert p.returncode == 2 and "resume with the same --config" in p.stderr
    # the stop conditions may change (here: no max_events); the physics and the coupling may not
    run(["couple", "--out", tmp_path / "part", "--resume", *args], ranks=ranks)
    a = list(csv.DictReader(open(tmp_path / "part" / "coupling.csv")))
    b = list(csv.DictReader(open(tmp_path / "full" / "coupling.csv")))
    assert len(a) == len(b) and [r["event"] for r in a] == [r["event"] for r in b]
    for x, y in zip(a, b):
        assert x["n_jumps"] == y["n_jumps"] and x["n_clusters"] == y["n_clusters"] and x["dem_step"] == y["dem_step"]
        assert float(x["time_s"]) == pytest.approx(float(y["time_s"]), rel=1e-11)
        assert float(x["max_force_N"]) == pytest.approx(float(y["max_force_N"]), rel=1e-9)
    with h5py.File(tmp_path / "part" / "events.h5") as fa, h5py.File(tmp_path / "full" / "events.h5") as fb:
        assert sorted(fa) == sorted(fb)
        for g in fa:
            np.testing.assert_allclose(fa[g]["particle.capillary_force"][:], fb[g]["particle.capillary_force"][:],
                                       rtol=1e-8, atol=1e-12 * np.abs(fb[g]["particle.capillary_force"][:]).max())
