"""What every benchmark does: run poredry, print each row of figures as it comes, write them all as CSV."""
import csv
import os
import subprocess
import time
from pathlib import Path

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


def run(cmd, ranks=1):
    """Runs a command (under mpirun with ranks > 1); stops the benchmark with its output if it
    fails. Returns the wall time in seconds."""
    cmd = [str(c) for c in cmd]
    if ranks > 1:
        cmd = ["mpirun", "-np", str(ranks), *cmd]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, **MPI_ENV))
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stdout}\n{p.stderr}")
    return time.perf_counter() - t0


def print_row(row):
    print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)


def write_table(rows, path):
    """Writes the rows to a CSV file, creating its folder; a key some rows lack is left empty there."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for row in rows for k in row))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")
