"""Shared fixtures: the built `poredry` executable and small packings made once per session."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "reference"))  # the frozen reference results (reference.py)
BIN = Path(os.environ.get("POREDRY_BIN", ROOT / "build" / "poredry"))
# mpi_yield_when_idle: a rank waiting in a collective gives its core away instead of spinning
# (the test workers and the ranks share two cores; a spinning rank once pushed a two-rank
# test past its timeout on a loaded machine)
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1",
           "OMPI_MCA_mpi_yield_when_idle": "1"}


def run(args, ranks=None, check=True, timeout=600, **kw):
    """Runs poredry (under mpirun when ranks is given) and returns the CompletedProcess."""
    cmd = [str(BIN), *map(str, args)]
    env = dict(os.environ, **MPI_ENV)
    if ranks:
        cmd = ["mpirun", "-np", str(ranks), *cmd]
    # LIGGGHTS' Error::one can write bytes of freed memory after its ERROR line: decode them
    # as escapes so the test sees the message instead of a UnicodeDecodeError
    proc = subprocess.run(cmd, capture_output=True, text=True, encoding="utf-8", errors="backslashreplace", env=env,
                          timeout=timeout, **kw)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def read_dump(path):
    """Minimal independent reader of the last snapshot: {column: list of floats}."""
    lines = Path(path).read_text().splitlines()
    start = max(i for i, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP"))
    n = int(lines[start + 3])
    box = [tuple(map(float, lines[start + 5 + k].split()[:2])) for k in range(3)]
    cols = lines[start + 8].split()[2:]
    rows = [list(map(float, l.split())) for l in lines[start + 9:start + 9 + n]]
    return {c: [r[i] for r in rows] for i, c in enumerate(cols)}, box


@pytest.fixture(scope="session")
def poly_pack(tmp_path_factory):
    out = tmp_path_factory.mktemp("poly")
    run(["pack", "--preset", "poly", "--particles", 500, "--seed", 3, "--out", out, "--quiet"])
    return out


def assert_figure(path):
    """A written figure that holds a plot: a PNG at least 600 x 450 pixels (dpi 150) whose
    pixels are not one colour (an empty canvas is white), or a complete PDF."""
    path = Path(path)
    if path.suffix == ".pdf":
        data = path.read_bytes()
        assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF"), path
        return
    import matplotlib.image
    img = matplotlib.image.imread(path)
    assert img.shape[0] >= 450 and img.shape[1] >= 600, (path, img.shape)
    ink = (img[..., :3] < 0.9).any(axis=2).mean()  # share of pixels that are not near-white
    assert 0.01 < ink < 0.9, (path, ink)
