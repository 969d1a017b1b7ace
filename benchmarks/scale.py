"""Cost of the drying against the size of the aggregate: `poly` packings of 1,000 to 100,000
particles, each dried in every solver mode that finishes in the budget, against `exact`.

    .venv/bin/python benchmarks/scale.py [--sizes 1000 5000 20000] [--modes exact local batched10]
                                         [--budget 3600] [--work /tmp/poredry-scale] [--reuse]

For every packing and mode: pores, wall time of the drying, jumps per second, peak memory of
the dry process (network read + drying), and the errors against `exact` on the same packing
(benchmarks/tradeoff.py's measures: total drying time, max |dS| at equal t/t_dry, max
|d(E/E0)| at equal S). The packing and network times are in the table too. A mode whose
cost, extrapolated from the smaller sizes with its fitted exponent, would exceed --budget
seconds is not run at that size (the row says so). Prints the cost exponent a of each mode
(wall time ~ N^a, least squares over the sizes it ran) and writes
benchmarks/results/scale.csv, scale.png (wall time against particles per mode; error against
wall time at the largest size, where exact ran).
"""
import argparse
import json
import math
from pathlib import Path

import numpy as np

from results_table import print_row, run, write_table
from tradeoff import ROOT, curve_errors, poredry

MODES = {
    "exact": "",
    "local": '[solver]\nmode = "local"\n',
    "batched10": '[solver]\nmode = "batched"\njumps_per_solve = 10\n',
    "reference": '[solver]\nmode = "reference"\n',
}


def fit_exponent(sizes, times):
    """Least-squares slope of log(time) against log(size); None with fewer than two sizes."""
    if len(sizes) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def prepare(args, n):
    """The packing and network of n particles (made once, reused after): (folder, pack s, network s)."""
    pack = Path(args.work) / f"poly{n}"
    pack_s = net_s = None
    if not (pack / "packing.dump").exists():
        cmd = [args.bin, "pack", "--preset", "poly", "--particles", n, "--seed", 1, "--out", pack, "--quiet"]
        pack_s = run(cmd, ranks=args.pack_ranks)
    elif (pack / "summary.json").exists():
        pack_s = json.loads((pack / "summary.json").read_text()).get("wall_time_s")
    net = pack / "network.h5"
    if not net.exists():
        net_s = run([args.bin, "network", pack / "packing.dump", "--out", net])
    return pack, pack_s, net_s


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    ap.add_argument("--modes", nargs="+", default=["exact", "local", "batched10"], choices=sorted(MODES))
    ap.add_argument("--budget", type=float, default=3600.0, help="seconds a single drying may take")
    ap.add_argument("--threads", type=int, default=0, help="[solver] threads (0: every core)")
    ap.add_argument("--pack-ranks", type=int, default=2)
    ap.add_argument("--work", default="/tmp/poredry-scale")
    ap.add_argument("--reuse", action="store_true", help="use finished dryings in --work")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "scale.csv"))
    args = ap.parse_args()
    Path(args.work).mkdir(parents=True, exist_ok=True)
    rows, cost = [], {m: ([], []) for m in args.modes}
    for n in sorted(args.sizes):
        pack, pack_s, net_s = prepare(args, n)
        runs = {}
        for mode in args.modes:
            out = pack / f"dry-{mode}"
            sizes, times = cost[mode]
            a = fit_exponent(sizes, times)
            predicted = times[-1] * (n / sizes[-1]) ** (a if a else 1.5) if times else 0.0
            if not (args.reuse and (out / "summary.json").exists()) and predicted > args.budget:
                rows.append({"particles": n, "mode": mode, "note": f"not run: about {predicted:.0f} s predicted"})
                print_row(rows[-1])
                continue
            if not (args.reuse and (out / "summary.json").exists()):
                cfg = pack / f"{mode}.toml"
                text = MODES[mode]
                if args.threads:
                    text = text if "[solver]" in text else "[solver]\n"
                    text = text.replace("[solver]\n", f"[solver]\nthreads = {args.threads}\n", 1)
                cfg.write_text(text)
                run([args.bin, "dry", "--network", pack / "network.h5", "--config", cfg, "--out", out, "--quiet"])
            runs[mode] = poredry.load_run(out)
            s = runs[mode]["summary"]
            sizes.append(n)
            times.append(s["wall_time_s"])
        ref = runs.get("exact")
        for mode, r in runs.items():
            s = r["summary"]
            row = {"particles": n, "mode": mode, "pores": s["n_pores"], "jumps": s["n_jumps"],
                   "wall_s": round(s["wall_time_s"], 1), "jumps_per_s": round(s["n_jumps"] / s["wall_time_s"], 1),
                   "peak_memory_mib": round(s["peak_memory_mib"]),
                   "factor_nonzeros": s.get("vapour_solver", {}).get("factor_nonzeros", ""),
                   "threads": s.get("vapour_solver", {}).get("threads", ""),
                   "pack_s": round(pack_s, 1) if pack_s else "", "network_s": round(net_s, 1) if net_s else ""}
            if ref is not None:
                dt, ds, de = curve_errors(r, ref)
                row.update(err_drying_time=f"{dt:.3g}", err_saturation=f"{ds:.3g}", err_rate=f"{de:.3g}")
            rows.append(row)
            print_row(row)
    for mode, (sizes, times) in cost.items():
        a = fit_exponent(sizes, times)
        if a is not None:
            print(f"cost exponent of {mode}: wall time ~ N^{a:.2f} over {', '.join(map(str, sizes))} particles")
            rows.append({"mode": mode, "note": f"cost exponent {a:.3f} over {' '.join(map(str, sizes))}"})
    write_table(rows, args.out)
    plot(rows, cost, Path(args.out).with_suffix(".png"))


def plot(rows, cost, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    colour = {m: f"C{k}" for k, m in enumerate(cost)}  # a mode has one colour in both panels
    for mode, (sizes, times) in cost.items():
        if sizes:
            a1.loglog(sizes, times, "o-", label=mode, color=colour[mode])
    a1.set_xlabel("particles")
    a1.set_ylabel("wall time of the drying [s]")
    a1.legend()
    a1.grid(True, which="both", alpha=0.3)
    measured = [r for r in rows if "err_drying_time" in r]
    if measured:
        largest = max(r["particles"] for r in measured)
        for r in (r for r in measured if r["particles"] == largest and r["mode"] != "exact"):
            err = max(float(r["err_drying_time"]), float(r["err_saturation"]), float(r["err_rate"]))
            a2.loglog(r["wall_s"], max(err, 1e-6), "o", color=colour.get(r["mode"]))
            a2.annotate(r["mode"], (r["wall_s"], max(err, 1e-6)))
        ex = [r for r in measured if r["particles"] == largest and r["mode"] == "exact"]
        if ex:
            a2.axvline(ex[0]["wall_s"], color="k", ls="--", label="exact")
            a2.legend()
        a2.set_title(f"{largest} particles")
    a2.axhline(0.01, color="r", ls=":")
    a2.set_xlabel("wall time [s]")
    a2.set_ylabel("largest error against exact")
    a2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
