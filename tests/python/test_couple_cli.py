"""`poredry couple`: the coupled-drying script on a small packing, serial against 2 ranks."""
import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import ROOT, assert_figure, read_dump, run
import reference

# the frozen one-way case's settings (tests/reference/cases), without its event count
ONE_WAY = "".join(l + "\n" for l in reference.load("couple_one_way_poly300")["config"].splitlines()
                  if l and not l.startswith("max_events"))
ONE_WAY_EVENTS = 10

SCRIPT = ROOT / "liggghts_inputs" / "couple.in"


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    out = tmp_path_factory.mktemp("pack")
    run([*reference.COUPLE_PACK, "--out", out])  # the frozen coupled case's packing
    return out


def couple(tmp, pack, ranks=None, extra="", name=None, output_every=2):
    cfg = tmp / f"{name or 'c'}.toml"
    cfg.write_text(f"[coupling]\njumps_per_event = 100\noutput_every = {output_every}\n" + extra)
    out = tmp / (name or f"run{ranks or 1}")
    # a whole two-way run: 3.6 min alone on two ranks; three times that on a loaded machine
    run(["couple", "--in", SCRIPT, "--config", cfg, "--out", out, "--var", "pack", pack, "--quiet"], ranks=ranks,
        timeout=1800)
    return out


def dem_frames(path):
    """{timestep: (ids, positions, radii)} of every frame of a LIGGGHTS dump, sorted by id."""
    lines = Path(path).read_text().splitlines()
    out = {}
    for i, l in enumerate(lines):
        if l.startswith("ITEM: TIMESTEP"):
            n = int(lines[i + 3])
            cols = lines[i + 8].split()[2:]
            a = np.array([[float(v) for v in r.split()] for r in lines[i + 9:i + 9 + n]])
            a = a[np.argsort(a[:, cols.index("id")])]
            c = {k: a[:, j] for j, k in enumerate(cols)}
            out[int(lines[i + 1])] = (c["id"], np.c_[c["x"], c["y"], c["z"]], c["radius"])
    return out


def vtk_particles(path):
    piece = ET.parse(path).getroot().find("PolyData/Piece")
    arrays = {d.get("Name"): np.array(d.text.split(), float) for d in piece.iter("DataArray")}
    pts = piece.find("Points/DataArray")
    return np.array(pts.text.split(), float).reshape(-1, 3), arrays


@pytest.fixture(scope="module")
def two_way(packed, tmp_path_factory):
    """The default coupling (two-way) of the 300-particle packing, run to the end."""
    return couple(tmp_path_factory.mktemp("two_way"), packed, name="full")


def test_two_way_run_stays_contained_and_shrinks(packed, two_way):
    """The aggregate keeps its particles and shrinks a little: displacements from the packing
    to the end of the drying (mean <= 0.5, 99th percentile <= 2 mean radii, the highest top
    rises <= 0.5 mean radii) and the height strain (99th percentile of the tops) between -5 %
    and +0.2 %: a drying aggregate that keeps its grains and shrinks a little."""
    s = json.loads((two_way / "summary.json").read_text())
    assert s["stop_reason"].startswith(("dry", "1 liquid", "2 liquid", "3 liquid")), s["stop_reason"]
    assert s["options"]["coupling"] == "two-way" and s["network_rebuilds"] > 0
    assert s["mass_balance_error"] <= 1e-13  # liquid + evaporated + expelled = initial, to round-off
    start = dem_frames(packed / "packing.dump")
    end = dem_frames(two_way / "dem.dump")
    ids0, x0, r = start[max(start)]
    ids1, x1, _ = end[max(end)]
    np.testing.assert_array_equal(ids0, ids1)  # no particle lost
    rm = r.mean()
    d = np.linalg.norm(x1 - x0, axis=1) / rm
    assert d.mean() <= 0.5 and np.percentile(d, 99) <= 2.0, (d.mean(), np.percentile(d, 99))
    assert ((x1[:, 2] + r).max() - (x0[:, 2] + r).max()) / rm <= 0.5
    h0, h1 = np.percentile(x0[:, 2] + r, 99), np.percentile(x1[:, 2] + r, 99)
    assert -0.05 <= h1 / h0 - 1 <= 0.002, h1 / h0 - 1
    rows = list(csv.DictReader(open(two_way / "coupling.csv")))
    assert len(rows) == s["events"]
    for row in rows:
        assert float(row["mass_balance_error"]) <= 1e-13
        assert float(row["kinetic_energy_J"]) < s["options"]["relax_kinetic_energy_J"] or row["relax_capped"] == "1"
    assert min(float(r["volumetric_strain"]) for r in rows) < -0.005  # the capillary load compacts it


def test_two_way_events_equal_the_frozen_reference(two_way):
    """The serial two-way run is the frozen case couple_two_way_poly300 (same settings)."""
    assert reference.load("couple_two_way_poly300")["config"].strip() == "[coupling]\njumps_per_event = 100\noutput_every = 2"
    bad = reference.compare("couple_two_way_poly300", reference.couple_quantities(two_way))
    assert not bad, "\n".join(bad)


def test_force_free_control_does_not_move(packed, tmp_path):
    """The same coupled run without capillary forces (surface tension 1e-7 of water's): the
    start is an equilibrium of the simulated configuration, so nothing moves (<= 0.05 mean
    radii on average)."""
    out = couple(tmp_path, packed, extra="max_events = 6\n[liquid]\nsurface_tension_N_m = 7.27e-9\n")
    start = dem_frames(packed / "packing.dump")
    _, x0, r = start[max(start)]
    x1, _ = vtk_particles(sorted((out / "vtk").glob("particles_*.vtp"))[-1])
    d = np.linalg.norm(x1 - x0, axis=1) / r.mean()
    assert d.mean() <= 0.05, d.mean()


def test_quasi_static_result_does_not_depend_on_the_relaxation_settings(packed, two_way, tmp_path):
    """Two chunk sizes and kinetic-energy thresholds of the quasi-static relaxation: the
    positions after the same events (equal saturation) agree within 0.05 mean radii."""
    a = couple(tmp_path, packed, extra="max_events = 6\n", name="a", output_every=1)
    b = couple(tmp_path, packed, extra="max_events = 6\nrelax_chunk_steps = 100\n", name="b", output_every=1)
    # two-way serial runs are reproducible: `a` is the start of the full run (other output)
    full = list(csv.DictReader(open(two_way / "coupling.csv")))[:6]
    for x, y in zip(csv.DictReader(open(a / "coupling.csv")), full):
        assert (x["time_s"], x["saturation"], x["dem_step"]) == (y["time_s"], y["saturation"], y["dem_step"])
    sa = [float(r["saturation"]) for r in csv.DictReader(open(a / "coupling.csv"))]
    sb = [float(r["saturation"]) for r in csv.DictReader(open(b / "coupling.csv"))]
    rm = np.mean(dem_frames(packed / "packing.dump")[max(dem_frames(packed / "packing.dump"))][2])
    for k in (2, 5):  # b's event nearest a's saturation after event k
        j = int(np.argmin(np.abs(np.array(sb) - sa[k])))
        xa, _ = vtk_particles(a / "vtk" / f"particles_{k:06d}.vtp")
        xb, _ = vtk_particles(b / "vtk" / f"particles_{j:06d}.vtp")
        d = np.linalg.norm(xa - xb, axis=1) / rm
        assert d.mean() <= 0.05, (k, sa[k], sb[j], d.mean())




@pytest.fixture(scope="module")
def one_way(packed, tmp_path_factory):
    """The first events of the one-way coupling (the paper's scheme), serially and on 2 ranks:
    {ranks: out folder}."""
    tmp = tmp_path_factory.mktemp("one_way")
    cfg = tmp / "c.toml"
    cfg.write_text(ONE_WAY + f"max_events = {ONE_WAY_EVENTS}\n")
    out = {}
    for ranks in (1, 2):
        out[ranks] = tmp / f"ranks{ranks}"
        run(["couple", "--in", SCRIPT, "--config", cfg, "--out", out[ranks], "--var", "pack", packed, "--quiet"],
            ranks=ranks if ranks > 1 else None)
    return out


def test_one_way_events_equal_the_frozen_reference(one_way):
    """The serial one-way run is the frozen case couple_one_way_poly300 (tests/reference)."""
    bad = reference.compare("couple_one_way_poly300", reference.couple_quantities(one_way[1]))
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("ranks", [1, 2])
def test_one_way_run_stays_contained(packed, one_way, ranks):
    """One-way forces are those of the start's network: applied wherever the grains go
    (one_way_force_range = 0), they move a loose grain of this packing 14.5 mean radii and
    lift its top 9.8 out of the sample. With the default range: containment and
    shrinkage (mean displacement <= 0.5 and 99th percentile <= 2 mean
    radii, the highest top rises <= 0.5 mean radii, height strain of the 99th percentile of
    tops <= +0.2 %), and no grain moves more than 2 mean radii (1.02 here)."""
    start = dem_frames(packed / "packing.dump")
    end = dem_frames(one_way[ranks] / "dem.dump")
    ids0, x0, r = start[max(start)]
    ids1, x1, _ = end[max(end)]
    np.testing.assert_array_equal(ids0, ids1)
    rm = r.mean()
    d = np.linalg.norm(x1 - x0, axis=1) / rm
    assert d.mean() <= 0.5 and np.percentile(d, 99) <= 2.0, (d.mean(), np.percentile(d, 99))
    assert d.max() <= 2.0, (d.max(), ids0[np.argmax(d)])
    assert ((x1[:, 2] + r).max() - (x0[:, 2] + r).max()) / rm <= 0.5
    h0, h1 = np.percentile(x0[:, 2] + r, 99), np.percentile(x1[:, 2] + r, 99)
    assert h1 / h0 - 1 <= 0.002, h1 / h0 - 1


def test_one_way_serial_equals_two_ranks(one_way):
    """One-way: the drying is that of the fixed network whatever LIGGGHTS does, so serial and
    2 ranks agree to the last digit."""
    a, b = one_way[1], one_way[2]
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert sa["mpi_ranks"] == 1 and sb["mpi_ranks"] == 2 and sa["options"]["coupling"] == "one-way"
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


def test_two_way_on_two_ranks_agrees_with_serial(packed, two_way, tmp_path):
    """Two-way: LIGGGHTS sums in another order on 2 ranks, so the networks differ at
    round-off and the runs part ways as far as equivalent serial runs do (docs/couple.md:
    relax_chunk_steps 197-203 dry this packing in 3,264.7-3,410.9 s, range 4.4 %, standard
    deviation 1.7 %; 2 ranks 3,328.5-3,344.8 s, 2.4 % from the serial default). Bounded at
    6 %, one and a half times that range: a rank count that changed the physics would show."""
    b = couple(tmp_path, packed, ranks=2, name="two2")
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (two_way, b))
    assert sb["mpi_ranks"] == 2
    assert sb["total_drying_time_s"] == pytest.approx(sa["total_drying_time_s"], rel=0.06)


def test_event_outputs(two_way):
    s = json.loads((two_way / "summary.json").read_text())
    vtks = sorted((two_way / "vtk").glob("particles_*.vtp"))
    assert len(vtks) >= s["events"] // 2
    x, arrays = vtk_particles(vtks[len(vtks) // 2])
    assert x.shape == (300, 3)
    f = arrays["capillary_force"].reshape(-1, 3)
    assert np.allclose(np.linalg.norm(f, axis=1), arrays["capillary_force_magnitude"], rtol=1e-12)
    # ParaView's time series of the events: every particles_*.vtp once, in event order
    series = ET.parse(two_way / "vtk" / "particles.pvd").getroot().find("Collection")
    listed = [(int(d.get("timestep")), d.get("file")) for d in series.iter("DataSet")]
    assert [f for _, f in listed] == [v.name for v in vtks]
    assert [t for t, _ in listed] == [int(v.stem.split("_")[1]) for v in vtks]
    assert (two_way / "dem.dump").stat().st_size > 0  # the script's own LIGGGHTS dump
    header = open(two_way / "coupling.csv").readline().strip().split(",")
    for col in ("relax_steps", "kinetic_energy_J", "max_displacement_m", "height_m", "bulk_volume_m3",
                "volumetric_strain", "coordination", "mean_contact_force_N", "mass_balance_error",
                "capillary_pressure_Pa", "capillary_pressure_end_Pa", "largest_body_liquid_share", "wet_top_share"):
        assert col in header
    # the liquid body's P_c while it is one: the entry pressures of this network's pores and
    # throats (surface pores ~1 kPa up to 2 gamma / r_min = 2.9 kPa and throats above), never
    # hydrostatic (rho g h = 14 Pa) nor molecular
    rows = [r for r in csv.DictReader(open(two_way / "coupling.csv")) if r["n_clusters"] == "1"]
    assert rows
    for r in rows:
        for col in ("capillary_pressure_Pa", "capillary_pressure_end_Pa"):
            assert 300 < float(r[col]) < 3e4, (r["event"], col, r[col])
    # the largest body's share of the liquid: all of it at the first event, a share while any is left
    every = list(csv.DictReader(open(two_way / "coupling.csv")))
    assert float(every[0]["largest_body_liquid_share"]) == 1.0
    # the open top's wet share: the surface pores empty first (after the first event's 100
    # jumps of this 1,568-pore network a fifth of the open top is still wet), none at the end
    top = [float(r["wet_top_share"]) for r in every]
    assert top[0] > 0.05 and top[-1] == 0.0 and all(0 <= x <= 1 for x in top), top
    assert np.mean(top[:3]) > np.mean(top[-3:]), top
    for r in every:
        assert 0 < float(r["largest_body_liquid_share"]) <= 1 or float(r["saturation"]) == 0, r


def test_removed_key_is_explained(packed, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[coupling]\ndem_steps_per_event = 50\n")
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", tmp_path / "o", "--var", "pack", packed], check=False)
    assert p.returncode == 2 and "events are quasi-static now" in p.stderr


def test_missing_fix_is_reported(packed, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[coupling]\nfix_id = "nope"\n')
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", tmp_path / "o", "--var", "pack", packed], check=False)
    assert p.returncode == 2 and "defines no fix 'nope'" in p.stderr


@pytest.mark.parametrize("line, error, screen", [
    # Error::all: exit(), written to the log
    ("bogus_command 1 2", "ERROR: Unknown command: bogus_command 1 2", False),
    # Error::one: MPI_Abort, written to LIGGGHTS' screen only (a file beside the log unless
    # --liggghts-screen), flushed before the abort
    ('print "${no_such_variable}"', "ERROR on proc 0: Substitution for illegal variable", False),
    ('print "${no_such_variable}"', "ERROR on proc 0: Substitution for illegal variable", True),
])
def test_a_liggghts_error_ends_the_run_with_its_message(tmp_path, line, error, screen):
    bad = tmp_path / "bad.in"
    bad.write_text(f"include {ROOT / 'tests' / 'fixtures' / 'free_particles.in'}\n{line}\n")
    p = run(["couple", "--in", bad, "--out", tmp_path / "o", *(["--liggghts-screen"] if screen else [])], check=False)
    assert p.returncode != 0
    assert "LIGGGHTS stopped: " in p.stderr and str(tmp_path / "o" / "log.liggghts") in p.stderr
    assert error in (p.stdout if screen else p.stderr), (p.stdout, p.stderr)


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


def test_loader_and_force_field_plot_of_a_coupled_run(packed, two_way, tmp_path):
    import matplotlib.collections

    import poredry
    import poredry.plot

    out = two_way
    r = poredry.load_run(out)
    assert r["kind"] == "couple" and len(r["curve"]["event"]) == r["summary"]["events"]
    snaps = poredry.plot.force_snapshots(r)
    assert len(snaps) == len(r["snapshots"]) >= 2
    dump, _ = read_dump(packed / "packing.dump")
    first = snaps[0]
    n = len(first["particle.id"])
    assert first["particle.position"].shape == (n, 3) and first["particle.capillary_force"].shape == (n, 3)
    # the network's particles (all but those on top of the surface), with the dump's radii
    assert 290 <= n <= 300
    radius = dict(zip(dump["id"], dump["radius"]))
    np.testing.assert_allclose(first["particle.radius"], [radius[i] for i in first["particle.id"]], rtol=1e-15)

    targets = (0.8, 0.4)
    fig = poredry.plot.force_field(r, targets)
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "x [mm]"]
    assert len(panels) == 2
    sat = np.array([s["saturation"] for s in snaps])
    for ax, target in zip(panels, targets):
        s = snaps[int(np.argmin(np.abs(sat - target)))]
        assert ax.get_ylabel() == "z [mm]" and ax.get_title().startswith(f"S = {s['saturation']:.2f}")
        sel = poredry.plot.slab_mask(s["particle.position"], s["particle.radius"])
        assert 0 < sel.sum() < len(s["particle.id"])
        discs = [c for c in ax.collections if isinstance(c, matplotlib.collections.PatchCollection)][0]
        np.testing.assert_allclose(discs.get_array(), np.linalg.norm(s["particle.capillary_force"][sel], axis=1),
                                   rtol=1e-15)
        arrows = [c for c in ax.collections if isinstance(c, matplotlib.quiver.Quiver)][0]
        np.testing.assert_allclose(arrows.U, s["particle.capillary_force"][sel, 0], rtol=1e-15)
        np.testing.assert_allclose(arrows.V, s["particle.capillary_force"][sel, 2], rtol=1e-15)
    assert fig.axes[-1].get_ylabel() == "capillary force |F| [N]"
    poredry.plot.main([str(out), "--out", str(tmp_path / "fig")])
    assert_figure(tmp_path / "fig" / f"force_field_{out.name}.png")
    assert not (tmp_path / "fig" / "drying_curves.png").exists()  # a coupled run has no per-jump curve
    fig = poredry.plot.shrinkage([r])
    sat, strain = fig.axes[1].lines[0].get_data()
    np.testing.assert_array_equal(sat, r["curve"]["saturation"])
    np.testing.assert_array_equal(strain, 100 * r["curve"]["volumetric_strain"])
    assert_figure(tmp_path / "fig" / "shrinkage.png")


@pytest.mark.parametrize("ranks", [1, 2])
def test_coupled_resume_from_an_event_checkpoint(packed, one_way, tmp_path, ranks):
    """A coupled run stopped at an event boundary and resumed (LIGGGHTS restart + drying
    state) has the uninterrupted run's drying: the same events, jumps, times and forces,
    serially and on 2 ranks (write_restart is collective). One-way, whose drying does not
    depend on the DEM's round-off; the two-way state's export and import is tested in C++."""
    mpi = ranks if ranks > 1 else None
    args = ["--in", SCRIPT, "--var", "pack", packed, "--quiet"]
    part_cfg = tmp_path / "p.toml"
    part_cfg.write_text(ONE_WAY + "checkpoint_every = 4\nmax_events = 5\n")  # stops at 5, checkpoint of 4
    run(["couple", *args, "--config", part_cfg, "--out", tmp_path / "part"], ranks=mpi)
    assert (tmp_path / "part" / "checkpoint.restart").exists()
    other = tmp_path / "o.toml"
    other.write_text(ONE_WAY.replace("jumps_per_event = 100", "jumps_per_event = 50"))
    p = run(["couple", *args, "--config", other, "--out", tmp_path / "part", "--resume"], check=False, ranks=mpi)
    assert p.returncode == 2 and "resume with the same --config" in p.stderr
    # the stop conditions may change (here: max_events); the physics and the coupling may not
    cfg = tmp_path / "c.toml"
    cfg.write_text(ONE_WAY + f"max_events = {ONE_WAY_EVENTS}\n")
    run(["couple", *args, "--config", cfg, "--out", tmp_path / "part", "--resume"], ranks=mpi)
    assert_same_drying(tmp_path / "part", one_way[ranks])


def assert_same_drying(part, full):
    """The resumed one-way run `part` has the drying of the uninterrupted `full`: the same
    events, jumps and clusters, times to 1e-11 (the drying is rank 0's, restored from its
    state) and forces to 1e-8 (their sums run in the order of a rebuilt network's arrays)."""
    a = list(csv.DictReader(open(part / "coupling.csv")))
    b = list(csv.DictReader(open(full / "coupling.csv")))
    assert len(a) == len(b) == ONE_WAY_EVENTS and [r["event"] for r in a] == [r["event"] for r in b]
    for x, y in zip(a, b):
        assert x["n_jumps"] == y["n_jumps"] and x["n_clusters"] == y["n_clusters"]
        assert float(x["time_s"]) == pytest.approx(float(y["time_s"]), rel=1e-11)
        assert float(x["max_force_N"]) == pytest.approx(float(y["max_force_N"]), rel=1e-9)
    with h5py.File(part / "events.h5") as fa, h5py.File(full / "events.h5") as fb:
        assert sorted(fa) == sorted(fb)
        for g in fa:
            np.testing.assert_allclose(fa[g]["particle.capillary_force"][:], fb[g]["particle.capillary_force"][:],
                                       rtol=1e-8, atol=1e-12 * np.abs(fb[g]["particle.capillary_force"][:]).max())


def test_a_stop_inside_an_event_checkpoints_there_and_resumes(packed, one_way, tmp_path):
    """A STOP file during an event's relaxation stops the run inside that event (at the next
    chunk once the forces are ramped in), not at its end: the checkpoint's DEM step lies
    between the uninterrupted run's steps at the ends of the event before and of this one, the
    unfinished event has no row, and the resumed run finishes it and continues as the
    uninterrupted run (serially, one-way: the drying does not depend on the DEM's round-off)."""
    import subprocess
    import time

    from conftest import BIN
    cfg = tmp_path / "c.toml"
    cfg.write_text(ONE_WAY)
    out = tmp_path / "part"
    args = ["couple", "--in", SCRIPT, "--var", "pack", packed, "--out", out]  # (not --quiet: its lines are checked)
    proc = subprocess.Popen([str(BIN), *map(str, args), "--config", str(cfg)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, errors="backslashreplace")
    # a row is written after the event's own stop check: a STOP seen right after the third
    # row falls into the fourth event (its 100 jumps take milliseconds, its relaxation seconds)
    deadline = time.time() + 600
    while not (out / "coupling.csv.tmp").exists() or len((out / "coupling.csv.tmp").read_text().splitlines()) < 4:
        assert time.time() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    (out / "STOP").touch()
    log, err = proc.communicate(timeout=600)
    log += err
    assert proc.returncode == 130, log[-3000:]
    assert "interrupted inside event 3 (it continues on --resume)" in log, log[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["stop_reason"] == "interrupted" and s["events"] == 3
    assert len(list(csv.DictReader(open(out / "coupling.csv")))) == 3
    full = list(csv.DictReader(open(one_way[1] / "coupling.csv")))
    with h5py.File(out / "checkpoint.h5") as f:
        assert f.attrs["event"] == 2 and f.attrs["in_event.n_jumps"] == f.attrs["step"] == int(full[3]["n_jumps"])
        step, relaxed = int(f.attrs["dem_step"]), int(f.attrs["in_event.relax_steps"])
        assert f.attrs["in_event.saturation"] == float(full[3]["saturation"])
    assert int(full[2]["dem_step"]) < step < int(full[3]["dem_step"])
    assert step == int(full[2]["dem_step"]) + relaxed
    cfg.write_text(ONE_WAY + f"max_events = {ONE_WAY_EVENTS}\n")
    # the event in progress is read like every other checkpoint field (before LIGGGHTS starts)
    import shutil
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    for name, value, says in [("in_event.quiet_checks", 2, "must be 0 or 1"),
                              ("in_event.n_jumps", 399, "an event's relaxation makes no jumps"),
                              ("in_event.saturation", float("nan"), "must be finite")]:
        with h5py.File(out / "checkpoint.h5") as f, h5py.File(bad / "checkpoint.h5", "r+") as g:
            for k in ("in_event.quiet_checks", "in_event.n_jumps", "in_event.saturation"):
                g.attrs[k] = f.attrs[k]
            g.attrs[name] = value
        p = run(["couple", "--in", SCRIPT, "--var", "pack", packed, "--out", bad, "--config", cfg, "--resume"],
                check=False)
        assert p.returncode == 2 and f"checkpoint.h5: attribute '{name}'" in p.stderr and says in p.stderr, p.stderr
    # so is the vapour factor's order (a permutation of the vapour nodes)
    shutil.copy(out / "checkpoint.h5", bad / "checkpoint.h5")
    with h5py.File(bad / "checkpoint.h5", "r+") as g:
        rank = g["network.pore_rank"][:]
        assert len(rank) == g.attrs["n_pores"] and len(rank) + len(g["network.layer_rank"]) == len(g["vapour.u"])
        rank[7] = rank[3]
        g["network.pore_rank"][...] = rank
    p = run(["couple", "--in", SCRIPT, "--var", "pack", packed, "--out", bad, "--config", cfg, "--resume"], check=False)
    assert p.returncode == 2 and f"network.pore_rank[7] = {rank[3]}: the ranks" in p.stderr, p.stderr
    p = run([*args, "--config", cfg, "--resume"])
    assert f"resuming inside event 3, {relaxed} steps into its relaxation" in p.stdout + p.stderr
    assert_same_drying(out, one_way[1])
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    # the finished event relaxed as long as the uninterrupted one (serially the DEM continues
    # from its restart at round-off only: the steps agree to a few chunks)
    assert abs(int(rows[3]["relax_steps"]) - int(full[3]["relax_steps"])) <= 5 * 200


# SIGTERM to every rank directly (what a batch scheduler may send) takes the SIGUSR1 path
# (tested by hand, and serially for `dry`)
@pytest.mark.parametrize("how", ["STOP file", "SIGUSR1 to mpirun", "Ctrl-C of mpirun"])
def test_a_two_rank_run_stops_with_its_results_saved(packed, tmp_path, how):
    """Under mpirun: a STOP file in --out, SIGUSR1 to mpirun (forwarded to every rank at
    once), or Ctrl-C of mpirun (SIGINT: mpirun sends the ranks SIGCONT, then SIGTERM after
    odls_base_sigkill_timeout and SIGKILL as long again after that, so it saves when that
    timeout is longer than an event) stops the run at the next event with coupling.csv,
    summary.json and a checkpoint on disk. The signals are blocked in the main thread: one that
    interrupted MPI's system calls left the two ranks in different collectives forever."""
    import os
    import signal
    import subprocess
    import time

    from conftest import BIN, MPI_ENV
    cfg = tmp_path / "c.toml"
    # Ctrl-C: mpirun's SIGTERM comes odls_base_sigkill_timeout after the SIGINT, so the run
    # must outlast it: one jump per event makes it 1,569 short events (53 s unloaded; the
    # 20-jump run of the other two cases ends in 18 s, before the SIGTERM), and 30 s
    # is many events plus the saving even on a loaded CI machine (two test workers beside
    # these two ranks)
    ctrl_c = how == "Ctrl-C of mpirun"
    cfg.write_text('[coupling]\nmode = "one-way"\n'
                   + ('jumps_per_event = 1\noutput_every = 50\n' if ctrl_c else 'jumps_per_event = 20\noutput_every = 5\n'))
    out = tmp_path / "o"
    mca = ["--mca", "odls_base_sigkill_timeout", "30"] if ctrl_c else []
    proc = subprocess.Popen(["mpirun", *mca, "-np", "2", str(BIN), "couple", "--in", str(SCRIPT), "--config", str(cfg),
                             "--out", str(out), "--var", "pack", str(packed), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, errors="backslashreplace",
                            env=dict(os.environ, **MPI_ENV))
    deadline = time.time() + 120
    while not (out / "coupling.csv.tmp").exists() or len((out / "coupling.csv.tmp").read_text().splitlines()) < 4:
        assert time.time() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.5)
    if how == "STOP file":
        (out / "STOP").touch()
    else:
        proc.send_signal(signal.SIGUSR1 if how == "SIGUSR1 to mpirun" else signal.SIGINT)
    _, err = proc.communicate(timeout=240)
    assert (out / "summary.json").exists(), (proc.returncode, err[-3000:])
    s = json.loads((out / "summary.json").read_text())
    assert s["stop_reason"] == "interrupted", err
    assert (out / "checkpoint.h5").exists() and (out / "checkpoint.restart").exists()
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    assert len(rows) == s["events"] and 0 < s["final_saturation"] < 1
    assert not (out / "STOP").exists()


def test_a_truncated_packing_restart_stops_both_ranks(packed, tmp_path):
    """LIGGGHTS reads a restart without checking it, and a truncated one makes both ranks spin:
    the pack's summary.json records the restart's fingerprint, compared first."""
    import shutil
    bad = tmp_path / "pack"
    shutil.copytree(packed, bad)
    data = (bad / "packing.restart").read_bytes()
    (bad / "packing.restart").write_bytes(data[: len(data) // 2])
    p = run(["couple", "--in", SCRIPT, "--out", tmp_path / "o", "--var", "pack", bad], ranks=2, check=False,
            timeout=120)
    assert p.returncode != 0 and "packing.restart: its content is not the one" in p.stderr


def test_a_failed_event_output_on_rank_0_stops_both_ranks(packed, tmp_path):
    """Rank 0 cannot write an event's VTK file (a folder holds its name): the error reaches
    rank 1 through the collective error handling instead of leaving it in a broadcast."""
    out = tmp_path / "o"
    (out / "vtk" / "particles_000000.vtp").mkdir(parents=True)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[coupling]\nmode = "one-way"\njumps_per_event = 20\noutput_every = 1\nmax_events = 3\n')
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", out, "--var", "pack", packed, "--quiet"], ranks=2,
            check=False, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "particles_000000.vtp" in p.stderr and p.stderr.count("poredry: error:") == 1, p.stderr
    assert not (out / "summary.json").exists()  # a run that failed writes no summary that looks complete


def test_a_two_way_checkpoint_resumes_with_a_particle_above_the_top(tmp_path):
    """The 200-particle packing of seed 3 has one particle above its aggregate's surface (left
    out of the sample). A two-way checkpoint after network rebuilds resumes: the network is
    cut again from every particle it was cut from (once it was cut from the cut set, at a lower
    surface: 1,066 pores against 1,067), the boundary-layer grid keeps the run's cell size
    (each rebuilt network once chose its own, and the resume refused the config), and a
    negative expelled_kg (liquid drawn back in through the top, docs/couple.md) is accepted."""
    import h5py

    pack = tmp_path / "pack"
    run(["pack", "--preset", "poly", "--particles", 200, "--seed", 3, "--out", pack, "--quiet"])
    cfg = tmp_path / "c.toml"
    base = "[coupling]\njumps_per_event = 100\noutput_every = 2\ncheckpoint_every = 2\n"
    cfg.write_text(base + "max_events = 3\n")
    args = ["couple", "--in", SCRIPT, "--var", "pack", pack, "--out", tmp_path / "o", "--quiet"]
    first = run([*args, "--config", cfg])
    assert "version 3 8" not in first.stdout  # LIGGGHTS' restart format line, kept out of poredry's
    with h5py.File(tmp_path / "o" / "checkpoint.h5", "r+") as f:
        assert f.attrs["event"] == 1 and f.attrs["rebuilds"] > 0
        f.attrs["expelled_kg"] = -1.04e-10
        m0 = f.attrs["initial_mass_kg"]
    cfg.write_text(base + "max_events = 5\n")
    run([*args, "--config", cfg, "--resume"])
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["events"] == 5
    rows = list(csv.DictReader(open(tmp_path / "o" / "coupling.csv")))
    assert [int(r["event"]) for r in rows] == [0, 1, 2, 3, 4]
    # the planted 1.04e-10 kg (this run expels none) is all the mass balance misses
    assert float(rows[2]["expelled_kg"]) == pytest.approx(-1.04e-10, rel=1e-9)
    assert float(rows[-1]["mass_balance_error"]) == pytest.approx(1.04e-10 / m0, rel=1e-3)


def test_a_script_without_ke_threshold_gets_the_packs_rest_threshold(packed, tmp_path):
    """A script of one's own need not define ke_threshold: the relaxation's threshold is
    derived from the particles as `poredry pack` derives it (0.5 N m v_quiet^2), within the
    sampling of the mean mass (the pack uses its distribution's; measured 1.6 % apart on 200
    particles)."""
    import re
    import shutil

    pack = tmp_path / "pack"
    shutil.copytree(packed, pack)
    settings = pack / "dem_settings.in"
    settings.write_text("".join(l for l in settings.read_text().splitlines(True) if "ke_threshold" not in l))
    cfg = tmp_path / "c.toml"
    cfg.write_text(ONE_WAY + "max_events = 2\n")
    p = run(["couple", "--in", SCRIPT, "--config", cfg, "--out", tmp_path / "o", "--var", "pack", pack, "--quiet"])
    m = re.search(r"defines no variable ke_threshold: the relaxation ends below ([0-9.e+-]+) J", p.stdout + p.stderr)
    assert m, p.stdout + p.stderr
    expected = json.loads((packed / "summary.json").read_text())["kinetic_energy_threshold_J"]
    assert float(m.group(1)) == pytest.approx(expected, rel=0.05)
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["events"] == 2


def test_a_top_load_compacts_the_packing_and_unloading_keeps_part(packed, tmp_path):
    """`poredry load`, the dry oedometer comparison of a coupled run (benchmarks/oedometer.py):
    no pressure leaves the relaxed packing where it is (strain below 1e-4), 1 and 3 kPa on the
    top compact it by 0.1-3 % (the coupled runs' range at these capillary pressures, the
    skeleton's stiffness being that of the contacts), more under more, the probe membrane
    covers the whole section, and unloading keeps part of the compaction (friction)."""
    history = tmp_path / "p.csv"
    history.write_text("stage,top_pressure_Pa\n0,0\n1,1000\n2,3000\n3,0\n")
    out = tmp_path / "o"
    run(["load", "--in", SCRIPT, "--pressures", history, "--out", out, "--var", "pack", packed, "--quiet"])
    rows = list(csv.DictReader(open(out / "load.csv")))
    e = [float(r["volumetric_strain"]) for r in rows]
    assert [float(r["top_pressure_Pa"]) for r in rows] == [0, 1000, 3000, 0]
    assert abs(e[0]) < 1e-4, e
    assert -0.03 < e[2] < e[1] < -0.001, e
    assert e[2] < e[3] < 0, e
    assert all(float(r["loaded_area_fraction"]) > 0.99 for r in rows[1:3])
    assert all(r["relax_capped"] == "0" for r in rows)
    s = json.loads((out / "summary.json").read_text())
    assert s["stages"] == 4 and s["stop_reason"] == "all stages done" and s["final_volumetric_strain"] == pytest.approx(e[3], rel=1e-8)
    # bad histories are refused before LIGGGHTS starts, naming the file and line
    for text, says in [("stage,pressure\n0,1\n", "p.csv:1: no column top_pressure_Pa"),
                       ("top_pressure_Pa\n100\nnan\n", "p.csv:3: top_pressure_Pa 'nan' is not a finite number"),
                       ("top_pressure_Pa\n-5\n", "p.csv:2: top_pressure_Pa = -5 < 0"),
                       ("top_pressure_Pa\n", "no stages"), ("", "empty")]:
        history.write_text(text)
        p = run(["load", "--in", SCRIPT, "--pressures", history, "--out", tmp_path / "bad", "--var", "pack", packed],
                check=False)
        assert p.returncode == 2 and says in p.stderr, (text, p.stderr)
