"""`python -m poredry.study`: a two-scene study under mpirun -np 2 against the single-scene
runs, a failing scene that does not stop the others, and study-file validation."""
import csv
import os
import subprocess
import sys

import pytest

import poredry
import poredry.study as study

from conftest import BIN, MPI_ENV, ROOT, run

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
        assert 0 < float(r["saturation_end_of_constant_rate"]) < 1
    assert (tmp_path / "study" / "figures" / "drying_curves.png").stat().st_size > 5000


def test_default_study_is_the_four_paper_aggregates():
    options, scenes = study.read_study(None)
    assert [s["preset"] for s in scenes] == ["mono", "bi30", "bi70", "poly"]
    assert all(s["particles"] == 2000 and s["seed"] == 1 for s in scenes)
    options2, scenes2 = study.read_study(ROOT / "studies" / "paper_aggregates.toml")
    assert scenes2 == scenes and options2["out"] == options["out"]


@pytest.mark.parametrize("text, message", [
    ('[study]\nparticle = 5\n[[scene]]\nname = "a"\npreset = "mono"\n', "unknown key 'particle'; did you mean 'particles'?"),
    ('[[scene]]\nname = "a"\npreset = "poli"\n', "unknown preset 'poli'; did you mean 'poly'?"),
    ('[[scene]]\nname = "a"\n', "give exactly one of 'preset'"),
    ('[[scene]]\nname = "a"\npreset = "mono"\n[[scene]]\nname = "a"\npreset = "poly"\n', "scene name 'a' used twice"),
    ('[[scene]]\nname = "a"\npreset = "mono"\nparticles = -3\n', "'particles' must be a positive integer"),
    ('[[scene]]\nname = "a"\ndump = "nowhere.dump"\n', "dump file 'nowhere.dump' not found"),
    ('[study]\nout = "x"\n', "no [[scene]] tables"),
    ('[study\n', "not valid TOML"),
])
def test_bad_study_files_name_the_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(study.StudyError) as e:
        study.read_study(f)
    assert str(f) in str(e.value) and message in str(e.value)


def test_constant_rate_end():
    import numpy as np

    curve = {"saturation": np.array([0.9, 0.8, 0.7, 0.6]), "evaporation_rate_kg_s": np.array([1.0, 0.95, 0.85, 0.5])}
    assert poredry.constant_rate_end(curve) == 0.7  # first rate below 0.9 x the first
    assert poredry.constant_rate_end(curve, fraction=0.4) == 0.0  # never that low
