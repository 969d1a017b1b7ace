"""The bad-input corpus (tests/bad_inputs/expected.tsv) through the command line: each file
ends the command with exit status 2 and one error line naming the file and the problem; no
crash, no traceback, no output file left behind."""
import pytest

from conftest import ROOT, run

BAD = ROOT / "tests" / "bad_inputs"
CASES = [line.split("\t", 1) for line in (BAD / "expected.tsv").read_text().splitlines()
         if line and not line.startswith("#")]


@pytest.mark.parametrize("name, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(name, fragment, tmp_path):
    path = BAD / name
    if name.startswith("dumps/"):
        out = tmp_path / "net.h5"
        p = run(["network", path, "--out", out], check=False)
        assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written
    else:
        p = run(["config", "--check", path], check=False)
    assert p.returncode == 2, p.stderr
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert len(errors) == 1, p.stderr
    assert errors[0].startswith(f"poredry: error: {path}") and fragment in errors[0]


def test_a_bad_config_stops_dry_before_any_output(tmp_path):
    out = tmp_path / "dry"
    p = run(["dry", ROOT / "tests" / "fixtures" / "mono500.dump", "--config", BAD / "configs" / "integer_for_bool.toml",
             "--out", out], check=False)
    assert p.returncode == 2 and "[vapour] stefan: expected true or false" in p.stderr
    assert not (out / "drying.csv").exists()
