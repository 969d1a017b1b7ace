"""The bad-network corpus (tests/bad_inputs/make_bad_networks.py, made from the mono500
fixture's network): each damaged file is refused by `poredry dry --network` with exit 2 and
one error line naming the file and the dataset or attribute, or, for a documented repair,
dries exactly like the original. The same files are read by the ASan+UBSan reader binary."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import BIN, ROOT, run

sys.path.insert(0, str(ROOT / "tests" / "bad_inputs"))
import make_bad_networks  # noqa: E402

NAMES = [c[0] for c in make_bad_networks.cases()] + ["not_hdf5", "signature_then_junk", "truncated"]
SANITIZED = BIN.parent / "tests" / "cpp" / "poredry_sanitized_readers"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad_networks")
    good = d / "good.h5"
    run(["network", ROOT / "tests" / "fixtures" / "mono500.dump", "--out", good])
    make_bad_networks.main(good, d / "cases")
    rows = {}
    for line in (d / "cases" / "expected.tsv").read_text().splitlines():
        name, stage, fragment = line.split("\t")
        rows[name[:-3]] = (d / "cases" / name, stage, fragment)
    return good, rows


def outputs(folder):
    return sorted(p.name for p in folder.iterdir() if p.name != ".poredry.lock") if folder.exists() else []


@pytest.mark.parametrize("name", NAMES)
def test_bad_network(name, corpus, tmp_path):
    good, rows = corpus
    path, stage, fragment = rows[name]
    out = tmp_path / "o"
    p = run(["dry", "--network", path, "--out", out, "--max-jumps", 40, "--quiet"], check=False)
    if stage == "same":
        assert p.returncode == 0, p.stderr
        ref = tmp_path / "ref"
        run(["dry", "--network", good, "--out", ref, "--max-jumps", 40, "--quiet"])
        # bit for bit: the repair changes how the flags are stored, not what they are
        assert (out / "drying.csv").read_text() == (ref / "drying.csv").read_text()
        return
    assert p.returncode == 2, p.stderr
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert len(errors) == 1 and "HDF5-DIAG" not in p.stderr, p.stderr
    assert fragment in errors[0], errors[0]
    if stage == "read":
        assert errors[0].startswith(f"poredry: error: {path}"), errors[0]
    assert outputs(out) == []  # refused before anything was written


def test_sanitized_reader_reads_every_case(corpus):
    """Under AddressSanitizer + UndefinedBehaviorSanitizer: no out-of-bounds read, no overflow,
    the same verdicts as the CLI."""
    if not SANITIZED.exists():
        pytest.skip(f"{SANITIZED} not built")
    good, rows = corpus
    env = dict(os.environ, POREDRY_BAD_NETWORKS=str(next(iter(rows.values()))[0].parent),
               ASAN_OPTIONS="detect_leaks=1:abort_on_error=1", UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    p = subprocess.run([SANITIZED, "--gtest_filter=BadNetworks.*"], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-4000:]
    assert "[  PASSED  ] 1 test" in p.stdout, p.stdout[-2000:]
