"""A full disk: the run ends with exit 2 and one error line, no crash, no HDF5 error stacks,
and no output under its final name that looks complete (a small tmpfs as the output folder;
needs root to mount one, skipped otherwise)."""
import os
import subprocess

import pytest

from conftest import ROOT, run

FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"


@pytest.fixture
def small_disk(tmp_path, request):
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root (the suite runs as root in CI)")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    size = request.param
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


@pytest.mark.parametrize("small_disk, extra, what", [
    ("256k", [], "drying.csv"),                            # the curve itself does not fit (it needs ~260 kB)
    ("600k", ["--snapshot-every", "20"], "snapshots.h5"),  # the curve fits, the states do not
], indirect=["small_disk"], ids=["curve", "snapshots"])
def test_a_full_disk_is_an_error_not_a_short_file(small_disk, extra, what):
    out = small_disk / "o"
    p = run(["dry", FIXTURE, "--out", out, "--quiet", *extra], check=False)
    assert p.returncode == 2, (p.returncode, p.stderr)  # never a signal, never 0
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert len(errors) == 1 and "disk full?" in errors[0], p.stderr
    assert "HDF5-DIAG" not in p.stderr
    assert not (out / what).exists() and not (out / "summary.json").exists()


@pytest.mark.parametrize("small_disk", ["3M", "4200k"], indirect=True)
def test_a_full_disk_at_a_later_save_keeps_the_earlier_states_readable(small_disk):
    """The disk fills while snapshots.h5 grows (saved with every checkpoint, beside the
    network.h5 dry keeps): at 3 MB while it is copied to append (once an "internal error";
    measured 2.5-3.7 MB), at 4.2 MB while the new states are written (3.85-4.6 MB).
    One error line, exit 2, and the states saved before are still a readable file."""
    import h5py

    out = small_disk / "o"
    p = run(["dry", FIXTURE, "--out", out, "--quiet", "--snapshot-every", 20, "--checkpoint-every", 100],
            check=False)
    assert p.returncode == 2, (p.returncode, p.stderr)
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert len(errors) == 1 and "disk full?" in errors[0] and "snapshots.h5" in errors[0], p.stderr
    with h5py.File(out / "snapshots.h5") as f:
        assert len(f) >= 5 and all("pore.liquid_volume" in f[g] for g in f)
    assert not (out / "snapshots.h5.tmp").exists()
