"""Coupled drying, two-way against one-way: where the time goes (DEM relaxation, network
rebuilds with the liquid transfer, drying, forces, gather), how many rebuilds, the final
shrinkage, and what the two-way coupling changes in the drying (total drying time and E/E0
at S = 0.9, 0.5, 0.2 against the one-way run). Packs each size once (or reuses --work),
runs `poredry couple` to the end with liggghts_inputs/couple_default.toml in both modes,
and writes benchmarks/results/coupling.csv. Not a test.

    .venv/bin/python benchmarks/coupling.py [--sizes 2000 20000] [--end-saturation S] [--reuse]

Events are spaced by jumps_per_event = 50 N / 2000 (the same saturation step per event at
every size; --jumps-per-event overrides). A run that stops early (--end-saturation,
--max-events) is compared with its partner at the lowest saturation both reached.
"""
import argparse
import csv
import json
from pathlib import Path

import numpy as np

from results_table import print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]


def curve(out):
    rows = np.genfromtxt(out / "coupling.csv", delimiter=",", names=True)
    return {k: rows[k] for k in rows.dtype.names}


def time_at(c, saturation):
    """Drying time when the saturation first falls to `saturation` (interpolated within the event)."""
    t, s = c["time_s"], c["saturation"]
    k = int(np.argmax(s <= saturation + 1e-12))
    if k == 0:
        return float(t[0])
    return float(np.interp(saturation, [s[k], s[k - 1]], [t[k], t[k - 1]]))


def rate_at(c, e0, saturations):
    """E/E0 per event (evaporated mass over the event's drying time), interpolated at S."""
    t, m, s = c["time_s"], c["evaporated_kg"], c["saturation"]
    e = np.diff(m) / np.maximum(np.diff(t), 1e-300) / e0
    smid = 0.5 * (s[1:] + s[:-1])
    order = np.argsort(smid)
    return [float(np.interp(x, smid[order], e[order])) if smid.min() <= x <= smid.max() else float("nan")
            for x in saturations]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000])
    ap.add_argument("--max-events", type=int, default=0, help="stop each run after N events (0: to the end)")
    ap.add_argument("--end-saturation", type=float, default=0.0, help="stop each run at this saturation (0: to the end)")
    ap.add_argument("--jumps-per-event", type=int, default=0, help="0: 50 N / 2000")
    ap.add_argument("--work", default="/tmp/poredry-bench-couple")
    ap.add_argument("--reuse", action="store_true", help="keep runs already finished in --work (their summary's wall time)")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "coupling.csv"))
    args = ap.parse_args()
    work = Path(args.work)
    rows = []
    base = (ROOT / "liggghts_inputs" / "couple_default.toml").read_text()
    for n in args.sizes:
        pack = work / f"poly{n}"
        if not (pack / "packing.restart").exists():
            run([args.bin, "pack", "--preset", "poly", "--particles", n, "--out", pack, "--quiet"])
        result = {}
        for mode in ("two-way", "one-way"):
            cfg = work / f"couple-{n}-{mode}.toml"
            jumps = args.jumps_per_event or max(1, round(50 * n / 2000))
            text = base.replace('mode = "two-way"', f'mode = "{mode}"').replace(
                "jumps_per_event = 50", f"jumps_per_event = {jumps}")
            if args.max_events:
                text += f"max_events = {args.max_events}\n"
            if args.end_saturation:
                text += f"end_saturation = {args.end_saturation}\n"
            cfg.write_text(text)
            out = work / f"couple-{n}-{mode}"
            if args.reuse and (out / "summary.json").exists():
                wall = json.loads((out / "summary.json").read_text())["wall_time_s"]
            else:
                wall = run([args.bin, "couple", "--in", ROOT / "liggghts_inputs" / "couple.in", "--config", cfg,
                            "--out", out, "--var", "pack", pack, "--quiet"])
            s = json.loads((out / "summary.json").read_text())
            c = curve(out)
            result[mode] = (s, c)
            t = s["timing_s"]
            ev = s["events"]
            e = rate_at(c, s["free_surface_rate_kg_s"], (0.9, 0.5, 0.2))
            rows.append({"particles": n, "mode": mode, "jumps_per_event": jumps, "events": ev,
                         "final_saturation": round(float(c["saturation"][-1]), 4), "wall_s": round(wall, 1),
                         "dem_s_per_event": round(t["dem"] / max(ev, 1), 2),
                         "s_per_rebuild": round(t["rebuild"] / max(s["network_rebuilds"], 1), 3),
                         "dem_s": round(t["dem"], 1), "rebuild_s": round(t["rebuild"], 1),
                         "drying_s": round(t["drying"], 2), "forces_s": round(t["forces"], 2),
                         "gather_s": round(t["gather"], 2), "rebuilds": s["network_rebuilds"],
                         "dem_steps": s["dem_steps"], "relaxations_capped": s["relaxations_capped"],
                         "drying_time_s": round(s["total_drying_time_s"], 1),
                         "E/E0 at S=0.9": round(e[0], 4), "E/E0 at S=0.5": round(e[1], 4),
                         "E/E0 at S=0.2": round(e[2], 4),
                         "min_volumetric_strain": round(float(c["volumetric_strain"].min()), 5),
                         "final_volumetric_strain": round(s["final_volumetric_strain"], 5),
                         "mass_balance_error": s["mass_balance_error"]})
            print_row(rows[-1])
        (s2, c2), (s1, c1) = result["two-way"], result["one-way"]
        s_end = max(float(c2["saturation"][-1]), float(c1["saturation"][-1]))
        t2, t1 = time_at(c2, s_end), time_at(c1, s_end)
        for row, t in ((rows[-2], t2), (rows[-1], t1)):
            row["compared_at_S"] = round(s_end, 4)
            row["time_to_S_s"] = round(t, 1)
        print(f"{n} particles: time to S = {s_end:.3f}: two-way {t2:.1f} s against one-way {t1:.1f} s "
              f"({100 * (t2 / t1 - 1):+.2f} %)")
    # rows of sizes not run this time stay as they were (a 2,000 run takes 40 min for both modes)
    if Path(args.out).exists():
        with open(args.out, newline="") as f:
            kept = [r for r in csv.DictReader(f) if int(r["particles"]) not in args.sizes]
        rows = kept + rows
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
