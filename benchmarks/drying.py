"""Drying cost: full drying of mono and poly LIGGGHTS packings of 1k, 5k and 20k particles
in `exact` mode, and `reference` mode on 1k (full) and 5k (first --reference-jumps jumps, the
reference being O(N) per jump: a full 5k run would take hours). Prints pores, jumps, wall
time, jumps per second, peak memory and the speed-up of exact over reference on the same
packing (per jump, over the same jumps), and writes benchmarks/results/drying.csv.

    .venv/bin/python benchmarks/drying.py [--sizes 1000 5000 20000] [--presets mono poly]
"""
import argparse
import json
from pathlib import Path

from results_table import print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]




def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    ap.add_argument("--presets", nargs="+", default=["mono", "poly"])
    ap.add_argument("--reference-jumps", type=int, default=400)
    ap.add_argument("--work", default="/tmp/poredry-bench")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "drying.csv"))
    args = ap.parse_args()
    work = Path(args.work)
    rows = []
    for n in args.sizes:
        for preset in args.presets:
            pack = work / f"{preset}{n}"
            if not (pack / "packing.dump").exists():
                run([args.bin, "pack", "--preset", preset, "--particles", n, "--out", pack, "--quiet"])
            net = pack / "network.h5"
            if not net.exists():
                run([args.bin, "network", pack / "packing.dump", "--out", net])
            for mode in ["exact", "reference"]:
                if mode == "reference" and n > 5000:
                    continue
                cfg = work / f"{mode}.toml"
                cfg.write_text(f'[solver]\nmode = "{mode}"\n')
                partial = mode == "reference" and n > 1000
                outs = [("full", [])] if not partial else [("first", ["--max-jumps", args.reference_jumps])]
                if mode == "exact":
                    outs.append(("first", ["--max-jumps", args.reference_jumps]))
                for kind, extra in outs:
                    out = work / f"dry-{preset}{n}-{mode}-{kind}"
                    wall = run([args.bin, "dry", "--network", net, "--config", cfg, "--out", out, "--quiet", *extra])
                    s = json.loads((out / "summary.json").read_text())
                    rows.append({"preset": preset, "particles": n, "pores": s["n_pores"], "mode": mode, "run": kind,
                                 "jumps": s["n_jumps"], "drying_time_s": s["total_drying_time_s"],
                                 "wall_s": round(s["wall_time_s"], 3), "jumps_per_s": round(s["n_jumps"] / s["wall_time_s"], 1),
                                 "peak_mib": round(s["peak_memory_mib"]), "mass_balance_error": s["mass_balance_error"]})
                    print_row(rows[-1])
    # speed-up over the same first jumps
    for r in rows:
        if r["mode"] == "reference":
            e = next((x for x in rows if x["mode"] == "exact" and x["run"] == "first" and x["preset"] == r["preset"]
                      and x["particles"] == r["particles"]), None)
            if e and r["run"] == "first":
                print(f"speed-up exact/reference, {r['preset']} {r['particles']}, first {r['jumps']} jumps: "
                      f"{r['wall_s'] / e['wall_s']:.1f}x")
            ef = next((x for x in rows if x["mode"] == "exact" and x["run"] == "full" and x["preset"] == r["preset"]
                       and x["particles"] == r["particles"]), None)
            if ef and r["run"] == "full":
                print(f"speed-up exact/reference, {r['preset']} {r['particles']}, full drying: {r['wall_s'] / ef['wall_s']:.1f}x")
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
