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


def test_auto_model_is_resolved_and_recorded(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[physics]\nmodel = "auto"\n')
    out = run(["scene", DUMP, "--config", cfg]).stdout
    assert 'model = "auto": a run of this config has kelvin off and gravity off' in out
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "d", "--quiet", "--max-jumps", 50])
    o = json.loads((tmp_path / "d" / "summary.json").read_text())["options"]
    assert o["physics_model"] == "auto" and o["kelvin"] is False and o["gravity"] is False
    cfg.write_text("[physics]\nkelvin = true\n")
    run(["dry", DUMP, "--config", cfg, "--out", tmp_path / "k", "--quiet", "--max-jumps", 50])
    o = json.loads((tmp_path / "k" / "summary.json").read_text())["options"]
    assert o["physics_model"] == "paper" and o["kelvin"] is True
