"""`python -m poredry.study`: a two-scene study under mpirun -np 2 against the single-scene
runs, a failing scene that does not stop the others, and study-file validation."""
import csv
import os
import subprocess
import sys

import pytest

import poredry
import poredry.study as study

from conftest import BIN, MPI_ENV, ROOT, assert_figure, run

FIXTURES = ROOT / "tests" / "fixtures"


def test_two_scenes_on_two_ranks_match_single_runs(tmp_path):
    # poly500 with its own config: the network and the drying both take it (entry radius msp)
    (tmp_path / "msp.toml").write_text('[network]\nentry_radius = "msp"\n')
    f = tmp_path / "s.toml"
    f.write_text(f"""
[study]
out = "{tmp_path / 'study'}"
[[scene]]
name = "mono500"
dump = "{FIXTURES / 'mono500.dump'}"
[[scene]]
name = "poly500"
dump = "{FIXTURES / 'poly500.dump'}"
config = "msp.toml"
[[scene]]
name = "broken"
dump = "{FIXTURES / 'free_particles.in'}"
""")
    env = dict(os.environ, **MPI_ENV, POREDRY_BIN=str(BIN))
    p = subprocess.run(["mpirun", "-np", "2", sys.executable, "-m", "poredry.study", str(f)], capture_output=True,
                       text=True, env=env, timeout=600)
    assert p.returncode != 0  # one scene failed: reported, and the exit status says so
    assert "'broken' failed: poredry network exited with 2" in p.stdout
    rows = list(csv.DictReader(open(tmp_path / "study" / "study.csv")))
    assert [r["scene"] for r in rows] == ["mono500", "poly500", "broken"]
    assert {r["rank"] for r in rows} == {"0", "1"}  # both ranks took scenes
    assert rows[2]["status"] == "failed" and "no 'ITEM: TIMESTEP' line" in rows[2]["error"]
    for r in rows[:2]:
        assert r["status"] == "ok"
        single = tmp_path / f"single_{r['scene']}"
        config = ["--config", tmp_path / "msp.toml"] if r["scene"] == "poly500" else []
        run(["dry", FIXTURES / f"{r['scene']}.dump", "--out", single, "--quiet", *config])
        s = poredry.load_run(single)["summary"]
        scene = poredry.load_run(tmp_path / "study" / r["scene"] / "dry")["summary"]
        assert scene["options"]["entry_radius"] == ("msp" if r["scene"] == "poly500" else "inscribed")
        # the same deterministic computation: equal to the digits the CSV carries (repr, 17)
        assert float(r["total_drying_time_s"]) == s["total_drying_time_s"]
        assert int(r["n_pores"]) == s["n_pores"] and int(r["n_jumps"]) == s["n_jumps"]
        assert 0.3 < float(r["porosity"]) < 0.45
        # the surface drop (S near 0.95), then the semi-constant period to S of 0.2-0.4 here
        assert 0.9 < float(r["saturation_surface_drop"]) < 1
        assert 0.15 < float(r["saturation_end_of_semi_constant_rate"]) < 0.45
        assert 0.3 < float(r["plateau_rate_normalised"]) < 0.6
    assert_figure(tmp_path / "study" / "figures" / "drying_curves.png")


def test_default_study_is_the_four_paper_aggregates():
    assert study.presets() == ("mono", "bi30", "bi70", "poly")  # from `poredry pack --presets`
    options, scenes = study.read_study(None)
    assert [s["preset"] for s in scenes] == [p for p in ["mono", "bi30", "bi70", "poly"] for _ in range(3)]
    assert [s["name"] for s in scenes[:3]] == ["mono/r1", "mono/r2", "mono/r3"]
    assert all(s["particles"] == 2000 for s in scenes) and [s["seed"] for s in scenes] == [1, 2, 3] * 4
    options2, scenes2 = study.read_study(ROOT / "studies" / "paper_aggregates.toml")
    assert scenes2 == scenes and options2["out"] == options["out"]


@pytest.mark.parametrize("text, message", [
    ('[study]\nparticle = 5\n[[scene]]\nname = "a"\npreset = "mono"\n', "unknown key 'particle'; did you mean 'particles'?"),
    ('[[scene]]\nname = "a"\npreset = "poli"\n', "unknown preset 'poli'; did you mean 'poly'?"),
    ('[[scene]]\nname = "a"\n', "give exactly one of 'preset'"),
    ('[[scene]]\nname = "a"\npreset = "mono"\n[[scene]]\nname = "a"\npreset = "poly"\n', "scene name 'a' used twice"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nparticles = -3\n', "'particles' must be a positive integer"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nparticles = 3\n', "'particles' = 3: poredry pack needs at least 50"),
    ('[[scene]]\nname = "a"\ndump = "nowhere.dump"\n', "dump file 'nowhere.dump' not found"),
    ('[study]\nout = "x"\n', "no [[scene]] tables"),
    ('[study\n', "not valid TOML"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nreplicates = 0\n', "'replicates' must be a positive integer"),
    (f'[[scene]]\nname = "a"\ndump = "{FIXTURES / "mono500.dump"}"\nreplicates = 2\n',
     "replicates = 2 needs a preset: a dump is one packing"),
    # a name is one folder of the study's out: not outside it, not another scene's replicate
    ('[[scene]]\nname = "../x"\npreset = "mono"\n', "name '../x': must be a non-empty string without '/'"),
    ('[[scene]]\nname = "/tmp/x"\npreset = "mono"\n', "name '/tmp/x': must be a non-empty string"),
    ('[[scene]]\nname = "a/r1"\npreset = "mono"\n', "name 'a/r1': must be a non-empty string"),
    ('[[scene]]\nname = 3\npreset = "mono"\n', "name 3: must be a non-empty string"),
    ('scene = 3\n', "'scene' must be an array of tables"),
    ('study = 3\n[[scene]]\nname = "a"\npreset = "mono"\n', "'study' must be a table"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nradius_m = -1e-4\n', "'radius_m' must be a positive length"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nsolid_fraction = 1.5\n', "'solid_fraction' must be a number in (0, 1)"),
    ('[[scene]]\nname = "a"\ndump = "."\n', "is a folder; the dump file must be a regular file"),
])
def test_bad_study_files_name_the_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(study.StudyError) as e:
        study.read_study(f)
    assert str(f) in str(e.value) and message in str(e.value)


def test_a_study_file_that_is_not_a_file_or_not_text(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for path, message in ((fifo, "is a FIFO; the study file must be a regular file"),
                          (tmp_path, "is a folder; the study file must be a regular file")):
        with pytest.raises(study.StudyError) as e:
            study.read_study(path)  # a FIFO once blocked here forever
        assert str(path) in str(e.value) and message in str(e.value)
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'[[scene]]\nname = "\xe9"\npreset = "mono"\n')
    with pytest.raises(study.StudyError, match="not UTF-8 text"):
        study.read_study(bad)


def test_curve_measures():
    """The three named points of a drying curve on a made-up curve with known answers."""
    import numpy as np

    curve = {"saturation": np.array([0.9, 0.8, 0.7, 0.6]), "evaporation_rate_kg_s": np.array([1.0, 0.95, 0.85, 0.5])}
    assert poredry.surface_drop(curve) == 0.7  # first rate below 0.9 x the first
    assert poredry.surface_drop(curve, fraction=0.4) == 0.0  # never that low
    # E/E0: 0.9 at the wet surface, a plateau of 0.5 on S = 0.5-0.9 with one jump to 0.2
    # (a cluster splitting: the windowed median ignores it), then 0.3 below S = 0.32
    sat = np.linspace(1.0, 0.0, 1001)
    rate = np.where(sat > 0.95, 0.9, np.where(sat > 0.32, 0.5, 0.3))
    rate[550] = 0.2  # S = 0.45: one low jump inside the plateau
    curve = {"saturation": sat, "normalised_rate": rate}
    assert poredry.plateau_rate(curve) == 0.5
    # the median over (S - 0.05, S] falls below 0.75 x 0.5 once most of the window lies under
    # S = 0.32: at S = 0.34 (30 of its 50 jumps)
    assert poredry.semi_constant_rate_end(curve) == 0.34
    assert poredry.semi_constant_rate_end(curve, fraction=0.5) == 0.0


def test_replicates_give_an_ensemble_with_confidence_intervals(tmp_path):
    """Two packings of one preset (seeds 5 and 6): study.csv has both, ensemble.csv their mean
    and the 95 % interval t(0.975, 1) s / sqrt(2), t = 12.706 (statistics tables)."""
    f = tmp_path / "s.toml"
    f.write_text(f'[study]\nout = "{tmp_path / "study"}"\nparticles = 120\nseed = 5\n'
                 '[[scene]]\nname = "poly"\npreset = "poly"\nreplicates = 2\n'
                 f'[[scene]]\nname = "fixture"\ndump = "{FIXTURES / "mono500.dump"}"\n')
    env = dict(os.environ, **MPI_ENV, POREDRY_BIN=str(BIN))
    p = subprocess.run([sys.executable, "-m", "poredry.study", str(f)], capture_output=True, text=True, env=env,
                       timeout=900)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = list(csv.DictReader(open(tmp_path / "study" / "study.csv")))
    assert [(r["scene"], r["group"], r["replicate"], r["seed"]) for r in rows] == [
        ("poly/r1", "poly", "1", "5"), ("poly/r2", "poly", "2", "6"), ("fixture", "fixture", "1", "")]
    ens = {r["scene"]: r for r in csv.DictReader(open(tmp_path / "study" / "ensemble.csv"))}
    t = [float(r["total_drying_time_s"]) for r in rows[:2]]
    assert t[0] != t[1]  # two packings, two drying times
    assert float(ens["poly"]["total_drying_time_s_mean"]) == pytest.approx((t[0] + t[1]) / 2, rel=1e-12)
    assert float(ens["poly"]["total_drying_time_s_ci95"]) == pytest.approx(12.7062 * abs(t[0] - t[1]) / 2, rel=1e-4)
    assert ens["fixture"]["finished"] == "1" and ens["fixture"]["total_drying_time_s_ci95"] == ""
    assert "poly: 2 of 2 packing(s): drying time" in p.stdout and "(95 % CI)" in p.stdout
    assert "poly: two packings give a wide, rough interval" in p.stdout  # and not for the one packing
    assert "fixture: two packings" not in p.stdout
    assert_figure(tmp_path / "study" / "figures" / "ensemble.png")
    assert len(study.ENSEMBLE_TITLES) == len(study.ENSEMBLE) == 5  # ensemble.png has a panel for each


@pytest.mark.parametrize("case", ["out is a file", "bad study file"])
def test_a_study_error_under_mpirun_ends_every_rank(tmp_path, case):
    """Under `mpirun -np 2 python -m poredry.study` an error on rank 0 (an --out that is a
    file, a study file that is not TOML) is reported once and ends both ranks: rank 1 once
    waited in bcast forever when the error was not a StudyError."""
    f = tmp_path / "s.toml"
    f.write_text('[[scene]]\nname = "a"\npreset = "mono"\nparticles = 60\n' if case == "out is a file" else "[study\n")
    blocker = tmp_path / "blocker"
    blocker.write_text("a file\n")
    env = dict(os.environ, **MPI_ENV, POREDRY_BIN=str(BIN))
    p = subprocess.run(["mpirun", "-np", "2", sys.executable, "-m", "poredry.study", str(f), "--out", str(blocker)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2, p.stdout + p.stderr
    assert p.stderr.count("[study] error:") == 1 and "Traceback" not in p.stderr
    assert ("is a file; the study writes a folder" if case == "out is a file" else "not valid TOML") in p.stderr


def test_study_errors_give_the_line_of_the_scene(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[study]\nparticles = 120\n\n[[scene]]\nname = "a"\npreset = "mono"\n\n'
                 '[[scene]]\nname = "b"\npreset = "poli"\n')
    with pytest.raises(study.StudyError) as e:
        study.read_study(f)
    assert str(e.value).startswith(f"{f}:8 [[scene]] #2: unknown preset 'poli'")
    f.write_text('[study]\nparticle = 120\n[[scene]]\nname = "a"\npreset = "mono"\n')
    with pytest.raises(study.StudyError, match=r"s\.toml:1 \[study\]: unknown key 'particle'"):
        study.read_study(f)
