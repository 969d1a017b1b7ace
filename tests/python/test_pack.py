"""`poredry pack`: presets, reproducibility, MPI. Small packings (500 particles, ~3 s each);
the 2,000-particle acceptance run is the command documented in docs/pack.md."""
import json
import math

import pytest

from conftest import ROOT, read_dump, run


def pack(tmp_path, preset, particles=500, seed=1, ranks=None):
    out = tmp_path / f"{preset}-{seed}-{ranks or 1}"
    run(["pack", "--preset", preset, "--particles", particles, "--seed", seed, "--out", out, "--quiet"], ranks=ranks)
    return out, json.loads((out / "summary.json").read_text())


def edited_script(tmp_path, *replacements):
    """A copy of pack.in in tmp_path with each (old, new) line start replaced once."""
    script = (ROOT / "liggghts_inputs" / "pack.in").read_text()
    for old, new in replacements:
        assert old in script
        script = script.replace(old, new, 1)
    (tmp_path / "pack.in").write_text(script)


@pytest.mark.parametrize("preset", ["mono", "bi30", "bi70", "poly"])
def test_preset_counts_sizes_and_fractions(tmp_path, preset):
    out, s = pack(tmp_path, preset)
    atoms, box = read_dump(out / "packing.dump")
    assert s["particles"] == 500 == len(atoms["id"])
    assert (out / "packing.restart").stat().st_size > 0
    assert not (out / "log.liggghts.screen").exists()  # kept only when LIGGGHTS aborted
    radii = atoms["radius"]
    volume = sum(4 / 3 * math.pi * r**3 for r in radii)
    box_volume = math.prod(hi - lo for lo, hi in box)
    # the summary's solid fraction is the dump's, to the dump's 6 printed digits of the box
    assert s["solid_fraction"] == pytest.approx(volume / box_volume, rel=1e-5)
    # at rest by itself, or stopped at a creep plateau with the coupling damping (never by running out of checks)
    plateau = "coupling damping after a creep plateau at check " + s["settled_by"].split()[-1]
    assert s["relaxed"] and s["settled_by"] in ("light damping", plateau), s
    # every preset has the same mean particle volume (4/3 pi r_v^3), so the same box
    r_v = s["radius"]["volume_equivalent"]
    assert volume / 500 == pytest.approx(4 / 3 * math.pi * r_v**3, rel=0.03)  # class counts are whole numbers
    ratio = max(radii) / min(radii)
    if preset == "mono":
        assert ratio == pytest.approx(1.0, abs=1e-12)
        # jammed at 200 Pa (overlaps ~0.01 %), not pressed: a 500-sphere box keeps a loose wall
        # layer, the interior is random-close-packed
        assert 0.54 <= s["solid_fraction"] <= 0.66
        assert 0.60 <= s["interior_solid_fraction"] <= 0.68
    elif preset.startswith("bi"):
        assert ratio == pytest.approx(2.0, rel=1e-12)
        target = 0.30 if preset == "bi30" else 0.70
        coarse = sum(4 / 3 * math.pi * r**3 for r in radii if r > 1.5 * min(radii)) / volume
        assert abs(coarse - target) <= 0.02, coarse
        assert s["coarse_volume_fraction"] == pytest.approx(coarse, rel=1e-9)
    else:
        assert ratio >= 3.0 - 1e-9
    # solid-like: the compaction ended on its pressure criterion (jammed), and the packing
    # settled without lid still has its particles in contact (pair contacts; wall contacts are
    # not counted) and carries its weight, with small overlaps
    assert s["jammed"] and s["compacted_pressure_Pa"] >= s["target_pressure_Pa"] == 200.0
    assert s["compaction_end"] == "confirmed"  # the pressure held within 10 % over a check
    # unloaded in the lid only above 4 x the target (pack.in's unload_above): these jam below
    # it, so no unloading step, and the lid's relaxation keeps the jam's pressure
    assert s["jam_pressure_Pa"] <= 4 * 200.0, s["jam_pressure_Pa"]
    assert "[pack] unloading" not in (out / "log.liggghts").read_text()
    assert s["compacted_pressure_Pa"] <= 1.05 * s["jam_pressure_Pa"]
    assert s["contacts_per_particle"] > 3.0
    g = 9.81 * 2500 * s["solid_fraction"] * (box[2][1] - box[2][0])  # hydrostatic weight at the bottom
    assert 0.05 * g < s["pressure_Pa"] < g  # the mean over the height: about half the bottom's
    assert s["mean_overlap"] < 0.01
    # the contact model the coupled runs continue with is the one the packing was made with
    settings = dict(line.split()[1:4:2] for line in (out / "dem_settings.in").read_text().splitlines()
                    if line.startswith("variable "))
    m = s["dem_material"]
    assert {k: float(settings[k]) for k in ("youngs", "poisson", "restitution", "friction", "rolling_friction")} == \
        {"youngs": m["youngs_Pa"], "poisson": m["poisson"], "restitution": m["restitution"],
         "friction": m["friction"], "rolling_friction": m["rolling_friction"]}
    # all inside the box
    for axis, (lo, hi) in zip("xyz", box):
        assert all(lo <= v <= hi for v in atoms[axis])


def test_same_seed_same_packing(tmp_path):
    a, _ = pack(tmp_path / "a", "poly", seed=7)
    b, _ = pack(tmp_path / "b", "poly", seed=7)
    c, _ = pack(tmp_path / "c", "poly", seed=8)
    da, db, dc = (read_dump(p / "packing.dump")[0] for p in (a, b, c))
    assert da == db  # to the last printed digit (17 significant)
    assert da["x"] != dc["x"]


def test_a_creep_plateau_is_stopped_with_the_coupling_damping(tmp_path):
    """A packing whose kinetic energy stays near the threshold (a large one creeps there for
    hours; here forced by a script without the energy test of the light-damped settle) is
    brought to rest with the damping and two-check test of the coupled runs' relaxations."""
    script = (ROOT / "liggghts_inputs" / "pack.in").read_text()
    at = script.index("label     release\n")
    test = 'if "${ke_now} < ${ke_threshold}" then "jump SELF released"'
    assert test in script[at:]
    (tmp_path / "pack.in").write_text(script[:at] + script[at:].replace(test, "# (no energy test)", 1))
    out = tmp_path / "p"
    run(["pack", "--preset", "poly", "--particles", 200, "--seed", 3, "--out", out, "--script", tmp_path / "pack.in",
         "--quiet"])
    s = json.loads((out / "summary.json").read_text())
    assert s["settled_by"].startswith("coupling damping after a creep plateau at check "), s["settled_by"]
    assert s["relaxed"] and s["final_kinetic_energy_J"] < s["kinetic_energy_threshold_J"]
    log = (out / "log.liggghts").read_text()
    assert "creep plateau at check" in log and "stopping it with the coupled runs' damping" in log


def test_a_jam_is_confirmed_check_by_check_with_progress_on_quiet(tmp_path):
    """A pressure above the target is taken for a jam only once it holds over a check; a
    script whose criterion cannot be met (the pressure would have to double in a check) uses
    its confirmation checks and says so. With --quiet the script's progress lines are still
    printed, with the elapsed time."""
    edited_script(tmp_path, ("variable confirm_ratio index 0.9 ", "variable confirm_ratio index 2.0 "),
                  ("variable max_confirm_checks index 10 ", "variable max_confirm_checks index 3 "))
    out = tmp_path / "p"
    proc = run(["pack", "--preset", "poly", "--particles", 200, "--seed", 3, "--out", out, "--script",
                tmp_path / "pack.in", "--quiet"])
    s = json.loads((out / "summary.json").read_text())
    assert s["compaction_end"] == "confirmation checks used" and s["jammed"], s
    log = (out / "log.liggghts").read_text()
    assert log.count("[pack] confirming the jam: check ") >= 3
    assert "confirming the jam: check 3/3, pressure" in proc.stdout + proc.stderr
    assert "increment 1/400: radii" in proc.stdout + proc.stderr and " s)" in proc.stdout + proc.stderr


@pytest.mark.parametrize("trigger", [
    ("variable unload_above index 4.0 ", "variable unload_above index 2.0 "),
    # the same packing taken for a large one: unload_above_large (2) is its trigger
    ("variable large_packing index 20000 ", "variable large_packing index 499 "),
], ids=["unload_above", "large_packing"])
def test_a_jam_far_past_the_target_is_unloaded_in_the_lid(tmp_path, trigger):
    """A jam above unload_above x the target (4 by default, below the 5.4 x at which a
    100,000-particle packing jams; 2 here), or in a packing of more than large_packing
    particles above unload_above_large x (2 by default), is unloaded quasi-statically (radii
    shrinking 0.01 % a step) to at most unload_to x the target (1.5 here, apart from the
    trigger so that the test tells the two apart), and stays jammed; 5 % for the relaxation in
    the lid that follows. This 500-sphere mono packing jams near 630 Pa (3.2 x): under the
    default trigger of its size, so only the edited one unloads it."""
    edited_script(tmp_path, trigger, ("variable unload_to    index 2.0 ", "variable unload_to    index 1.5 "))
    out = tmp_path / "p"
    run(["pack", "--preset", "mono", "--particles", 500, "--seed", 1, "--out", out, "--script", tmp_path / "pack.in",
         "--quiet"])
    s = json.loads((out / "summary.json").read_text())
    assert s["jam_pressure_Pa"] > 2 * 200.0, s["jam_pressure_Pa"]
    assert s["jammed"] and 200.0 <= s["compacted_pressure_Pa"] <= 1.05 * 1.5 * 200.0, s["compacted_pressure_Pa"]
    log = (out / "log.liggghts").read_text()
    assert "[pack] unloading 1/40: radii" in log
    assert s["relaxed"] and s["contacts_per_particle"] > 3.0


def test_packing_under_mpi(tmp_path):
    out, s = pack(tmp_path, "poly", ranks=2)
    assert s["mpi_ranks"] == 2
    assert s["particles"] == 500
    assert s["relaxed"]
    assert len(read_dump(out / "packing.dump")[0]["id"]) == 500


def test_bad_options_are_refused(tmp_path):
    p = run(["pack", "--preset", "tri", "--out", tmp_path], check=False)
    assert p.returncode != 0 and "tri" in p.stderr and "mono" in p.stderr
    p = run(["pack", "--radius", "-1e-4", "--out", tmp_path], check=False)
    assert p.returncode == 2 and "--radius -0.0001 m: the radius must be a positive length" in p.stderr
    p = run(["pack", "--solid-fraction", "0.9", "--out", tmp_path], check=False)
    assert p.returncode == 2 and "--solid-fraction 0.9" in p.stderr
