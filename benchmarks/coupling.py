"""Coupling overhead: time per event spent in the drying, the forces, the exchange (broadcast
+ callback table) and the gather, against the time in DEM steps, for 2k and 20k particles on
1 and 2 ranks. Packs each size once (or reuses --work), runs `poredry couple` for a fixed
number of events at the default dem_steps_per_event, and writes
benchmarks/results/coupling.csv. Not a test.

    .venv/bin/python benchmarks/coupling.py [--sizes 2000 20000] [--events 40]
"""
import argparse
import json
from pathlib import Path

from results_table import print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]




def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 20000])
    ap.add_argument("--events", type=int, default=40)
    ap.add_argument("--work", default="/tmp/poredry-bench-couple")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "coupling.csv"))
    args = ap.parse_args()
    work = Path(args.work)
    rows = []
    for n in args.sizes:
        pack = work / f"poly{n}"
        if not (pack / "packing.restart").exists():
            run([args.bin, "pack", "--preset", "poly", "--particles", n, "--out", pack, "--quiet"])
        cfg = work / "couple.toml"
        cfg.write_text(f"[coupling]\nmax_events = {args.events}\noutput_every = 1000000\n")
        for ranks in (1, 2):
            out = work / f"couple-{n}-{ranks}"
            run([args.bin, "couple", "--in", ROOT / "liggghts_inputs" / "couple.in", "--config", cfg, "--out", out,
                 "--var", "pack", pack, "--quiet"], ranks)
            s = json.loads((out / "summary.json").read_text())
            t = s["timing_s"]
            ev = s["events"]
            rows.append({"particles": n, "ranks": ranks, "events": ev,
                         "dem_steps_per_event": s["options"]["dem_steps_per_event"],
                         "dem_ms_per_event": round(1e3 * t["dem"] / ev, 3),
                         "drying_ms_per_event": round(1e3 * t["drying"] / ev, 3),
                         "forces_ms_per_event": round(1e3 * t["forces"] / ev, 3),
                         "exchange_ms_per_event": round(1e3 * t["exchange"] / ev, 4),
                         "gather_ms_per_event": round(1e3 * t["gather"] / ev, 4),
                         "coupling_percent_of_dem": round(100 * t["coupling_over_dem"], 2)})
            print_row(rows[-1])
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
