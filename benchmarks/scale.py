"""Cost of the drying against the size of the aggregate: `poly` packings of 1,000 to 100,000
particles, each dried in every solver mode that finishes in the budget, against `exact`.

    .venv/bin/python benchmarks/scale.py [--sizes 1000 5000 20000] [--modes exact local batched10]
                                         [--budget 3600] [--work /tmp/poredry-scale] [--reuse]
                                         [--prefix-sizes 100000] [--prefix-jumps 20000 | --prefix-fraction F]
                                         [--baseline-bin OTHER/poredry --modes exact-baseline exact ...]

For every packing and mode: pores, wall time of the drying, jumps per second, peak memory of
the dry process (network read + drying), and the errors against `exact` on the same packing
(benchmarks/tradeoff.py's measures: total drying time, max |dS| at equal t/t_dry, max
|d(E/E0)| at equal S). The packing and network times are in the table too. A mode whose
cost, extrapolated from the smaller sizes with its fitted exponent, would exceed --budget
seconds is not run at that size (the row says so). Prints the cost exponent a of each mode
(wall time ~ N^a, least squares over the sizes it ran) and writes
benchmarks/results/scale.csv, scale.png (wall time against particles per mode; error against
wall time at the largest size, where exact ran).

The modes ending in amg2 split each full solve between two processes ([solver] amg_ranks = 2)
and are run under mpirun -np 2; their cpu_s is rank 0's alone.

A size in --prefix-sizes (one where `exact` cannot finish in reasonable time) is dried in every
mode only for its first --prefix-jumps Haines jumps, and compared with `exact` over that prefix:
the time of the last jump, max |dS| at equal t/t_last, max |d(E/E0)| at equal S over the
saturations both runs reached. Those rows say so in their note and stay out of the exponents.
"""
import argparse
import json
import math
import re
from pathlib import Path

import h5py
import numpy as np

from results_table import print_row, run, write_table
from tradeoff import ROOT, curve_errors, poredry

MODES = {
    "exact": "",
    # exact without its lookahead (one solve per jump): the same drying, the cost before it
    "exact-nolookahead": '[solver]\nlookahead = 0\n',
    "local": '[solver]\nmode = "local"\n',
    "batched10": '[solver]\nmode = "batched"\njumps_per_solve = 10\n',
    # the local mode's error grows about linearly with full_solve_every and falls with size
    # (docs/benchmarks.md): a rarer full solve for large packings
    "local40": '[solver]\nmode = "local"\nfull_solve_every = 40\n',
    # local re-solves, a full solve when the flux they held reaches held_flux_tolerance (0.1 by
    # default) of the rate, the far field made up in the clock meanwhile; with the row-add
    # factor or with multigrid full solves (no factor: what 100,000 particles need)
    "compensated": '[solver]\nmode = "compensated"\n',
    "compensated-amg": '[solver]\nmode = "compensated"\nfull_solver = "amg"\n',
    "compensated20-amg": '[solver]\nmode = "compensated"\nheld_flux_tolerance = 0.2\nfull_solver = "amg"\n',
    # the same with each full solve split between the machine's two cores (run under mpirun -np 2)
    "compensated-amg2": '[solver]\nmode = "compensated"\nfull_solver = "amg"\namg_ranks = 2\n',
    "compensated20-amg2": '[solver]\nmode = "compensated"\nheld_flux_tolerance = 0.2\nfull_solver = "amg"\namg_ranks = 2\n',
    "reference": '[solver]\nmode = "reference"\n',
    # exact with the executable of --baseline-bin (another build): an A/B of a change in one run
    "exact-baseline": "",
}


def drying_seconds(s):
    """Wall and CPU time of a whole drying from its summary: a run resumed in parts gives
    the totals over them (wall_time_total_s), a run in one part its own."""
    return (s.get("wall_time_total_s", s["wall_time_s"]),
            s.get("cpu_time_total_s", s.get("cpu_time_s")))


def fit_exponent(sizes, times):
    """Least-squares slope of log(time) against log(size); None with fewer than two sizes."""
    if len(sizes) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def prefix_errors(run_a, ref):
    """curve_errors over a prefix: the time of the last jump, S at equal t/t_last, and E/E0 at
    equal S between the lowest saturation both runs reached and 1."""
    lowest = max(run_a["curve"]["saturation"].min(), ref["curve"]["saturation"].min())
    return curve_errors(run_a, ref, np.linspace(lowest, 1.0, 97)[:-1])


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
    ap.add_argument("--sizes", type=int, nargs="+",
                    help="sizes dried in full (default 1000 5000 20000, none with --prefix-sizes alone)")
    ap.add_argument("--modes", nargs="+", default=["exact", "local", "batched10"], choices=sorted(MODES))
    ap.add_argument("--budget", type=float, default=3600.0, help="seconds a single drying may take")
    ap.add_argument("--threads", type=int, default=0, help="[solver] threads (0: every core)")
    ap.add_argument("--prefix-sizes", type=int, nargs="*", default=[],
                    help="sizes dried only for their first --prefix-jumps jumps, in every mode")
    ap.add_argument("--prefix-jumps", type=int, default=20000)
    ap.add_argument("--prefix-fraction", type=float,
                    help="instead of --prefix-jumps: this fraction of each prefix size's pores")
    ap.add_argument("--pack-ranks", type=int, default=2)
    ap.add_argument("--work", default="/tmp/poredry-scale")
    ap.add_argument("--reuse", action="store_true", help="use finished dryings in --work")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--baseline-bin", help="the executable of mode exact-baseline (an A/B against --bin)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "scale.csv"))
    args = ap.parse_args()
    if "exact-baseline" in args.modes and not args.baseline_bin:
        ap.error("mode exact-baseline needs --baseline-bin")
    if args.sizes is None:
        args.sizes = [] if args.prefix_sizes else [1000, 5000, 20000]
    Path(args.work).mkdir(parents=True, exist_ok=True)
    rows, cost = [], {m: ([], []) for m in args.modes}
    for n in sorted(set(args.sizes) | set(args.prefix_sizes)):
        pack, pack_s, net_s = prepare(args, n)
        prefix = n in args.prefix_sizes
        jumps = args.prefix_jumps
        if prefix and args.prefix_fraction:
            with h5py.File(pack / "network.h5", "r") as f:
                jumps = max(1, round(args.prefix_fraction * f["pore.volume"].shape[0]))
        runs = {}
        for mode in args.modes:
            out = pack / (f"dry-{mode}-first{jumps}" if prefix else f"dry-{mode}")
            sizes, times = cost[mode]
            a = fit_exponent(sizes, times)
            predicted = times[-1] * (n / sizes[-1]) ** (a if a else 1.5) if times else 0.0
            if not prefix and not (args.reuse and (out / "summary.json").exists()) and predicted > args.budget:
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
                limit = ["--max-jumps", jumps] if prefix else []
                ranks = re.search(r"amg_ranks = (\d+)", text)
                exe = args.baseline_bin if mode == "exact-baseline" else args.bin
                run([exe, "dry", "--network", pack / "network.h5", "--config", cfg, "--out", out, "--quiet",
                     *limit], ranks=int(ranks.group(1)) if ranks else 1)
            runs[mode] = poredry.load_run(out)
            if not prefix:
                sizes.append(n)
                times.append(drying_seconds(runs[mode]["summary"])[0])
        ref = runs.get("exact")
        for mode, r in runs.items():
            s = r["summary"]
            wall, cpu = drying_seconds(s)
            row = {"particles": n, "mode": mode, "pores": s["n_pores"], "jumps": s["n_jumps"],
                   "wall_s": round(wall, 1), "cpu_s": round(cpu, 1) if cpu is not None else "",
                   "jumps_per_s": round(s["n_jumps"] / wall, 1),
                   "peak_memory_mib": round(s["peak_memory_mib"]),
                   "factor_nonzeros": s.get("vapour_solver", {}).get("factor_nonzeros", ""),
                   "full_solves": s.get("vapour_solver", {}).get("solves", ""),
                   "threads": s.get("vapour_solver", {}).get("threads", ""),
                   "pack_s": round(pack_s, 1) if pack_s else "", "network_s": round(net_s, 1) if net_s else ""}
            if ref is not None:
                dt, ds, de = (prefix_errors if prefix else curve_errors)(r, ref)
                row.update(err_drying_time=f"{dt:.3g}", err_saturation=f"{ds:.3g}", err_rate=f"{de:.3g}")
            if prefix:
                row["note"] = f"first {s['n_jumps']} jumps (saturation {s['final_saturation']:.4f})"
            rows.append(row)
            print_row(row)
    for mode, (sizes, times) in cost.items():
        a = fit_exponent(sizes, times)
        if a is not None:
            print(f"cost exponent of {mode}: wall time ~ N^{a:.2f} over {', '.join(map(str, sizes))} particles")
            rows.append({"mode": mode, "note": f"cost exponent {a:.3f} over {' '.join(map(str, sizes))}"})
    write_table(rows, args.out)
    if any(sizes for sizes, _ in cost.values()):  # prefixes alone: nothing to plot
        plot(rows, cost, Path(args.out).with_suffix(".png"))


def plot(rows, cost, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    colour = {m: f"C{k}" for k, m in enumerate(cost)}  # a mode has one colour in both panels
    for mode, (sizes, times) in cost.items():
        if sizes:
            a1.loglog(sizes, times, "o-", label=mode, color=colour[mode])
    a1.set_xlabel("particles")
    a1.set_ylabel("wall time of the drying [s]")
    a1.legend()
    a1.grid(True, which="both", alpha=0.3)
    measured = [r for r in rows if "err_drying_time" in r and not r.get("note")]
    if measured:
        largest = max(r["particles"] for r in measured)
        # labels above and below the points by turns in order of wall time: neighbours ran together
        for k, r in enumerate(sorted((r for r in measured if r["particles"] == largest), key=lambda r: r["wall_s"])):
            err = max(float(r["err_drying_time"]), float(r["err_saturation"]), float(r["err_rate"]))
            if err < 1e-9:  # exact to round-off (exact itself, or exact without its lookahead): a cost, no error
                a2.axvline(r["wall_s"], color=colour.get(r["mode"]), ls="--", label=r["mode"])
                continue
            a2.loglog(r["wall_s"], err, "o", color=colour.get(r["mode"]))
            a2.annotate(r["mode"], (r["wall_s"], err), xytext=(4, 4 if k % 2 else -11), textcoords="offset points",
                        fontsize=8)
        if a2.get_legend_handles_labels()[0]:
            a2.legend(loc="upper right")
        a2.set_title(f"{largest} particles")
    a2.axhline(0.01, color="r", ls=":")
    a2.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # the minor labels ran together
    a2.set_xlabel("wall time [s]")
    a2.set_ylabel("largest error against exact")
    a2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
