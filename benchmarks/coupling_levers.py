"""The levers of the coupled run measured alone against a reference, on one packing: each
variant is the default scene's two-way coupling (liggghts_inputs/couple_default.toml, jumps
per event scaled to the size as coupling.py does) with some [coupling] keys changed, run to
the end (or --end-saturation), and compared with the reference run: wall time, DEM steps (of
the coupled run, from the packing's last step) and time per step, rebuilds and their cost,
drying time, volumetric strain at S = 0.9, 0.5, 0.2 and at the end,
the mean and 99th-percentile displacement from the packing to the end (mean radii) and the
containment checks of the tests (mean <= 0.5, 99th percentile <= 2, highest top rises <= 0.5).
The run-to-run spread of the reference itself comes from the variant "ranks=2" (the same run
on two MPI ranks: LIGGGHTS sums in another order, and the two-way drying parts ways at
round-off). Writes benchmarks/results/coupling_levers.csv. Not a test.

    .venv/bin/python benchmarks/coupling_levers.py --particles 600 \\
        --variant two-ranks=ranks:2 --variant rebuild0.1=rebuild_displacement:0.1

A variant is NAME=KEY:VALUE[,KEY:VALUE...] with [coupling] keys; `ranks` is the MPI ranks and
`var.NAME` a LIGGGHTS variable of the script (`--var NAME VALUE`, e.g. var.coupling_damping).
"""
import argparse
import csv
import json
from pathlib import Path

import numpy as np

from results_table import default_coupled_run, print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "liggghts_inputs" / "couple.in"


def last_frame(path):
    """(ids, positions, radii, DEM step) of the last frame of a LIGGGHTS dump, sorted by id."""
    lines = Path(path).read_text().splitlines()
    i = max(k for k, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP"))
    n = int(lines[i + 3])
    cols = lines[i + 8].split()[2:]
    a = np.array([[float(v) for v in l.split()] for l in lines[i + 9:i + 9 + n]])
    a = a[np.argsort(a[:, cols.index("id")])]
    return (a[:, cols.index("id")], a[:, [cols.index("x"), cols.index("y"), cols.index("z")]],
            a[:, cols.index("radius")], int(lines[i + 1]))


def strain_at(c, saturation):
    """The volumetric strain of the first event at or below `saturation` (nan if never reached)."""
    k = np.flatnonzero(c["saturation"] <= saturation + 1e-12)
    return float(c["volumetric_strain"][k[0]]) if len(k) else float("nan")


def measure(name, out, pack, ref=None):
    s = json.loads((out / "summary.json").read_text())
    rows = np.genfromtxt(out / "coupling.csv", delimiter=",", names=True)
    c = {k: np.atleast_1d(rows[k]) for k in rows.dtype.names}
    i0, x0, r, step0 = last_frame(pack / "packing.dump")
    i1, x1, _, _ = last_frame(out / "dem.dump")
    steps = s["dem_steps"] - step0  # summary.json's is the DEM's step, the packing's included
    t = s["timing_s"]
    kept = len(i0) == len(i1) and bool((i0 == i1).all())
    d = np.linalg.norm(x1 - x0, axis=1) / r.mean() if kept else np.array([np.inf])
    rise = ((x1[:, 2] + r).max() - (x0[:, 2] + r).max()) / r.mean() if kept else np.inf
    row = {"variant": name, "wall_s": round(s["wall_time_s"], 1), "events": s["events"], "dem_steps": steps,
           "dem_steps_per_event": round(steps / max(s["events"], 1)),
           "dem_ms_per_step": round(1e3 * t["dem"] / max(steps, 1), 3),
           "rebuilds": s["network_rebuilds"], "rebuilds_per_event": round(s["network_rebuilds"] / max(s["events"], 1), 2),
           "dem_s": round(t["dem"], 1), "rebuild_s": round(t["rebuild"], 1),
           "s_per_rebuild": round(t["rebuild"] / max(s["network_rebuilds"], 1), 3),
           "relaxations_capped": s["relaxations_capped"], "final_saturation": round(s["final_saturation"], 4),
           "drying_time_s": round(s["total_drying_time_s"], 2)}
    for x in (0.9, 0.5, 0.2):
        row[f"strain_at_S={x}"] = round(strain_at(c, x), 6)
    row["strain_end"] = round(float(c["volumetric_strain"][-1]), 6)
    row["mean_displacement_radii"] = round(float(d.mean()), 4)
    row["p99_displacement_radii"] = round(float(np.percentile(d, 99)), 4)
    row["contained"] = bool(kept and d.mean() <= 0.5 and np.percentile(d, 99) <= 2.0 and rise <= 0.5)
    if ref is not None:
        row["drying_time_error"] = round(row["drying_time_s"] / ref["drying_time_s"] - 1, 5)
        for k in ("strain_at_S=0.9", "strain_at_S=0.5", "strain_at_S=0.2", "strain_end"):
            row[f"{k} error"] = round(row[k] - ref[k], 6)
        row["speed-up"] = round(ref["wall_s"] / row["wall_s"], 2)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--variant", action="append", default=[], help="NAME=KEY:VALUE[,KEY:VALUE...]")
    ap.add_argument("--end-saturation", type=float, default=0.0, help="0: to the end")
    ap.add_argument("--jumps-per-event", type=int, default=0, help="0: 50 N / 2000")
    ap.add_argument("--work", default="/tmp/poredry-bench-levers")
    ap.add_argument("--reuse", action="store_true", help="keep runs already finished in --work")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "coupling_levers.csv"))
    args = ap.parse_args()
    n = args.particles
    work, pack, jumps, base = default_coupled_run(args)
    if args.end_saturation:
        base += f"end_saturation = {args.end_saturation}\n"
    rows, ref = [], None
    for spec in ["reference=", *args.variant]:
        name, _, keys = spec.partition("=")
        ranks, text, dem_vars = 1, base, []
        for kv in filter(None, keys.split(",")):
            k, _, v = kv.partition(":")
            if k == "ranks":
                ranks = int(v)
            elif k.startswith("var."):
                dem_vars += ["--var", k[4:], v]
            elif f"\n{k} =" in text:
                text = "\n".join(f"{k} = {v}" if l.startswith(f"{k} =") else l for l in text.splitlines()) + "\n"
            else:
                text += f"{k} = {v}\n"
        cfg = work / f"{name}.toml"
        cfg.write_text(text)
        out = work / name
        if not (args.reuse and (out / "summary.json").exists()):
            run([args.bin, "couple", "--in", SCRIPT, "--config", cfg, "--out", out, "--var", "pack", pack, *dem_vars,
                 "--quiet"],
                ranks=ranks)
        row = {"particles": n, "seed": args.seed, "jumps_per_event": jumps, "keys": keys or "(default)",
               **measure(name, out, pack, ref)}
        if ref is None:
            ref = row
        rows.append(row)
        print_row(row)
    if Path(args.out).exists():  # rows of other packings stay
        with open(args.out, newline="") as f:
            kept = [r for r in csv.DictReader(f) if (int(r["particles"]), int(r["seed"])) != (n, args.seed)]
        rows = kept + rows
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
