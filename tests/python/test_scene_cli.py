"""`poredry scene` and model = "auto" from the command line: the analyser's table, and the
run's summary recording which physics was on."""
import json

from conftest import ROOT, run

DUMP = ROOT / "tests" / "fixtures" / "poly500.dump"


def test_scene_prints_numbers_and_what_the_config_has_on(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[physics]\ngravity = true\n")
    out = run(["scene", DUMP, "--config", cfg]).stdout
    assert "Bond: rho g H / (P_e,90 - P_e,10)" in out
    bond = next(l for l in out.splitlines() if l.startswith("Bond"))
    value, threshold, matters, *config = bond.split()[-5:]
    assert float(value) < float(threshold) == 0.1 and matters == "no" and config == ["gravity", "on"]
    kelvin = next(l for l in out.splitlines() if l.startswith("Kelvin:")).split()
    assert kelvin[-3:] == ["no", "kelvin", "off"]
    assert "Kelvin radius l_K = 2 gamma M / (rho R T) = 1.08e-09 m" in out
    assert "gravity can stay off" in out
    # heat from the air only: docs/theory.md §5.4's wet-surface reference for dry air at 20 C
    heat = next(l for l in out.splitlines() if l.startswith("heat:")).split()
    assert float(heat[-5]) == 0.635 and heat[-3:] == ["yes", "heat", "off"]  # 1 - 0.365
    assert "a wet surface cools to 277.93 K (15.22 K below the air) and evaporates at 0.365" in out
    capillary = next(l for l in out.splitlines() if l.startswith("capillary:")).split()
    assert float(capillary[-5]) < 1e-3 and capillary[-3:] == ["no", "viscosity", "off"]
    cfg.write_text("[liquid]\nviscosity_Pa_s = 1.0e4\n[heat]\nair_conductivity_W_m_K = 1.0e6\n")
    out = run(["scene", DUMP, "--config", cfg]).stdout  # tar-like liquid, heat arriving freely
    assert next(l for l in out.splitlines() if l.startswith("capillary:")).split()[-3] == "yes"
    assert next(l for l in out.splitlines() if l.startswith("heat:")).split()[-3] == "no"


def test_auto_model_is_resolved_and_recorded(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[physics]\nmodel = "auto"\n')
    out = run(["scene", DUMP, "--config", cfg]).stdout
    assert 'model = "auto": a run of this config has kelvin off, gravity off, viscosity off and heat on' in out
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "d", "--quiet", "--max-jumps", 50])
    o = json.loads((tmp_path / "d" / "summary.json").read_text())["options"]
    assert o["physics_model"] == "auto" and o["kelvin"] is False and o["gravity"] is False
    # an option the run does not read is not recorded (was 0, read as a setting)
    assert o["viscosity"] is False and "viscosity_Pa_s" not in o
    assert o["heat"] is True  # dry air, heat only from the air: the wet surface cools by 15 K
    # a liquid 1e4 times water's viscosity under a 0.1 mm layer: Ca ~ 2, auto turns viscosity on
    cfg.write_text('[physics]\nmodel = "auto"\n[liquid]\nviscosity_Pa_s = 10.0\n[boundary_layer]\nthickness_m = 1e-4\n')
    assert "viscosity on" in run(["scene", DUMP, "--config", cfg]).stdout
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "v", "--quiet", "--max-jumps", 50])
    o = json.loads((tmp_path / "v" / "summary.json").read_text())["options"]
    assert o["viscosity"] is True and o["viscosity_Pa_s"] == 10.0
    cfg.write_text("[physics]\nkelvin = true\n")
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "k", "--quiet", "--max-jumps", 50])
    o = json.loads((tmp_path / "k" / "summary.json").read_text())["options"]
    assert o["physics_model"] == "paper" and o["kelvin"] is True
