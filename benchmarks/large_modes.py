"""The approximate solver modes on one large packing, against exact: wall time, speed-up and
the errors of benchmarks/tradeoff.py (drying time, saturation curve, rate curve).

    .venv/bin/python benchmarks/large_modes.py [--particles 20000] [--reuse]

At 20,000 particles the exact run takes about 45 minutes on this machine; --reuse reads the
runs already in --work instead of drying again. Appends to benchmarks/results/large_modes.csv.
"""
import argparse
import json
from pathlib import Path

from results_table import print_row, run, write_table
from tradeoff import ROOT, curve_errors, poredry

MODES = [("exact", ""), ("local", '[solver]\nmode = "local"\n'),
         ("batched10", '[solver]\nmode = "batched"\njumps_per_solve = 10\n')]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--preset", default="poly")
    ap.add_argument("--work", default="/tmp/poredry-large")
    ap.add_argument("--reuse", action="store_true", help="use finished runs in --work")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "large_modes.csv"))
    args = ap.parse_args()
    work = Path(args.work)
    pack = work / f"{args.preset}{args.particles}"
    if not (pack / "packing.dump").exists():
        run([args.bin, "pack", "--preset", args.preset, "--particles", args.particles, "--seed", 1, "--out", pack,
             "--quiet"])
    net = pack / "network.h5"
    if not net.exists():
        run([args.bin, "network", pack / "packing.dump", "--out", net])
    runs = {}
    for name, cfg in MODES:
        out = work / f"dry-{name}"
        if not (args.reuse and (out / "summary.json").exists()):
            f = work / f"{name}.toml"
            f.write_text(cfg)
            run([args.bin, "dry", "--network", net, "--config", f, "--out", out, "--quiet"])
        runs[name] = poredry.load_run(out)
    ref = runs["exact"]
    rows = []
    for name, r in runs.items():
        dt, ds, de = curve_errors(r, ref)
        s = r["summary"]
        rows.append({"packing": f"{args.preset}{args.particles}", "mode": name, "pores": s["n_pores"],
                     "wall_s": round(s["wall_time_s"], 1),
                     "speedup": round(ref["summary"]["wall_time_s"] / s["wall_time_s"], 2),
                     "drying_time_s": s["total_drying_time_s"], "err_drying_time": f"{dt:.3g}",
                     "err_saturation_curve": f"{ds:.3g}", "err_rate_curve": f"{de:.3g}",
                     "options": json.dumps(s["options"].get("solver_mode"))})
        print_row(rows[-1])
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
