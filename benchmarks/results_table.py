"""What every benchmark does: run poredry, print each row of figures as it comes, write them all as CSV,
each row stamped with where and when it was measured (commit, date, host, threads)."""
import csv
import datetime
import os
import platform
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROVENANCE = ("commit", "date", "host", "threads")

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


def run(cmd, ranks=1, env=None):
    """Runs a command (under mpirun with ranks > 1, in env or this process' environment);
    stops the benchmark with its output if it fails. Returns the wall time in seconds."""
    cmd = [str(c) for c in cmd]
    if ranks > 1:
        cmd = ["mpirun", "-np", str(ranks), *cmd]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=dict(env or os.environ, **MPI_ENV))
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stdout}\n{p.stderr}")
    return time.perf_counter() - t0


def print_row(row):
    print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)


def provenance():
    """The commit (with "+changes" when the tree differs from it), today's date, the machine
    (host name and CPU model) and the cores a run could use."""
    def git(*a):
        return subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True).stdout.strip()
    commit = git("rev-parse", "--short=12", "HEAD") or "unknown"
    if git("status", "--porcelain", "--untracked-files=no"):
        commit += "+changes"
    cpu = ""
    try:
        cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    host = platform.node() + (f" ({cpu})" if cpu else "")
    return {"commit": commit, "date": datetime.date.today().isoformat(), "host": host, "threads": os.cpu_count()}


def write_table(rows, path):
    """Writes the rows to a CSV file (complete or not at all), creating its folder; a key some rows lack
    is left empty there. Rows measured now get this run's provenance; rows kept from an earlier file
    keep theirs (a row without any says "unrecorded")."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    here = provenance()
    for row in rows:
        fresh = not any(k in row for k in PROVENANCE[:3])
        for k in PROVENANCE:
            if not row.get(k):
                row[k] = here[k] if fresh else "unrecorded"
    keys = list(dict.fromkeys([*PROVENANCE, *(k for row in rows for k in row)]))
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)
    print(f"wrote {path}")


def default_coupled_run(args):
    """What the coupled benchmarks share: the `poly` packing of args.particles and args.seed in
    args.work (packed unless --reuse finds it there) and the default scene's coupled config
    (liggghts_inputs/couple_default.toml) with its jumps per event scaled to the size as
    coupling.py does (50 N / 2000; args.jumps_per_event overrides). Returns (work folder,
    pack folder, jumps per event, config text)."""
    n = args.particles
    work = Path(args.work) / f"poly{n}-seed{args.seed}"
    work.mkdir(parents=True, exist_ok=True)
    pack = work / "pack"
    if not (args.reuse and (pack / "packing.restart").exists()):
        run([args.bin, "pack", "--preset", "poly", "--particles", n, "--seed", args.seed, "--out", pack, "--quiet"])
    jumps = args.jumps_per_event or max(1, round(50 * n / 2000))
    text = (ROOT / "liggghts_inputs" / "couple_default.toml").read_text().replace(
        "jumps_per_event = 50", f"jumps_per_event = {jumps}")
    return work, pack, jumps, text
