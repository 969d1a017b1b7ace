"""The coupled run's mechanics checked from outside, as an oedometer (Terzaghi/Bishop): while
the liquid is one body at p_l = -P_c with its menisci at the open top, the skeleton between
the rigid side walls and bottom carries what a top pressure P_c would give it. Packs N `poly`
particles (or reuses --work), runs `poredry couple` two-way with
liggghts_inputs/couple_default.toml (jumps per event scaled to N as in coupling.py) down to
--end-saturation, then `poredry load` on the same packing in the same script with the coupled
run's P_c history as the top pressure, and compares the volumetric strains event by event.
Two load paths: the coupled run's own (each event's P_c after its jumps, then at its end,
after its rebuilds: the load it relaxed under first and the one it came to rest under), and
each event's end value alone (a load without the overshoot of events that run their jumps
on the last rebuild's network). Writes benchmarks/results/oedometer.csv (one row per event
and path) and oedometer_N.png. Not a test.

    .venv/bin/python benchmarks/oedometer.py [--particles 600] [--end-saturation 0.4]

An event is compared while the liquid is one body: the largest body holds at least
--min-share of the liquid (small clusters at the top come and go), and, with --min-top, wet
pores hold that share of the open top's void area. The ratio of the strains is printed per
band of saturation: the analogy needs the menisci at the top, and as the drying front
recedes the dry crust above it is not loaded while a top pressure still loads it. The table
keeps every event (its columns say which were compared).
"""
import argparse
import csv
import json
from pathlib import Path

import numpy as np

from results_table import default_coupled_run, print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "liggghts_inputs" / "couple.in"


def read_csv(path):
    rows = np.genfromtxt(path, delimiter=",", names=True)
    return {k: np.atleast_1d(rows[k]) for k in rows.dtype.names}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--end-saturation", type=float, default=0.4)
    ap.add_argument("--jumps-per-event", type=int, default=0, help="0: 50 N / 2000, as coupling.py")
    ap.add_argument("--min-share", type=float, default=0.95,
                    help="compared while the largest body holds at least this share of the liquid")
    ap.add_argument("--min-top", type=float, default=0.0,
                    help="compared while wet pores hold at least this share of the open top's void area")
    ap.add_argument("--work", default="/tmp/poredry-bench-oedometer")
    ap.add_argument("--reuse", action="store_true", help="keep the pack and the coupled run already in --work")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "oedometer.csv"))
    args = ap.parse_args()
    n = args.particles
    work, pack, jumps, text = default_coupled_run(args)
    cfg = work / "couple.toml"
    cfg.write_text(text + f"end_saturation = {args.end_saturation}\n")
    coupled = work / "couple"
    if not (args.reuse and (coupled / "summary.json").exists()):
        wall = run([args.bin, "couple", "--in", SCRIPT, "--config", cfg, "--out", coupled, "--var", "pack", pack,
                    "--quiet"])
    else:
        wall = json.loads((coupled / "summary.json").read_text())["wall_time_s"]
    c = read_csv(coupled / "coupling.csv")
    # up to the first event that fails (the load path is the coupled run's from its start)
    one_body = np.cumprod((c["largest_body_liquid_share"] >= args.min_share) &
                          (c["wet_top_share"] >= args.min_top)).astype(bool)
    k = int(one_body.sum())
    if k == 0:
        raise SystemExit(f"{coupled}: the liquid is split or off the top from the first event: nothing to compare")
    print(f"{n} particles, {jumps} jumps per event: coupled run {wall:.0f} s, {len(c['event'])} events, "
          f"one body for the first {k} (down to S = {c['saturation'][k - 1]:.3f}); the top-load paths "
          f"run over all {len(c['event'])}")
    k_all = len(c["event"])
    p0, p1 = c["capillary_pressure_Pa"], c["capillary_pressure_end_Pa"]
    paths = {"start-end": np.ravel(np.c_[p0, p1]), "end": p1}
    strain = {}
    for name, stages in paths.items():
        history = work / f"pressures-{name}.csv"
        with open(history, "w") as f:
            f.write("stage,top_pressure_Pa\n" + "".join(f"{i},{float(p)!r}\n" for i, p in enumerate(stages)))
        out = work / f"load-{name}"
        run([args.bin, "load", "--in", SCRIPT, "--config", cfg, "--pressures", history, "--out", out, "--var", "pack",
             pack, "--quiet"])
        l = read_csv(out / "load.csv")
        # the strain at the end of each event's stages: where the coupled event came to rest
        strain[name] = l["volumetric_strain"][1::2] if name == "start-end" else l["volumetric_strain"]
        capped = int(l["relax_capped"].sum())
        print(f"load path {name}: {len(stages)} stages, {capped} relaxations capped, loaded area "
              f"{l['loaded_area_fraction'].min():.4f}-{l['loaded_area_fraction'].max():.4f} of the section")
    rows = []
    ec = c["volumetric_strain"]
    for name in paths:
        el = strain[name]
        # the ratio where the strain is well above the noise of a relaxed packing (1e-4)
        sel = (np.abs(el) > 1e-3) & one_body
        ratio = ec[sel] / el[sel]
        for i in range(k_all):
            rows.append({"particles": n, "seed": args.seed, "jumps_per_event": jumps, "path": name,
                         "event": int(c["event"][i]), "saturation": round(float(c["saturation"][i]), 5),
                         "largest_body_liquid_share": round(float(c["largest_body_liquid_share"][i]), 4),
                         "wet_top_share": round(float(c["wet_top_share"][i]), 4), "compared": bool(one_body[i]),
                         "capillary_pressure_Pa": round(float(p0[i]), 2),
                         "capillary_pressure_end_Pa": round(float(p1[i]), 2),
                         "coupled_strain": float(ec[i]), "top_load_strain": float(el[i]),
                         "ratio": round(float(ec[i] / el[i]), 4) if abs(el[i]) > 1e-3 else ""})
        bands = []
        for hi in np.arange(1.0, 0.0, -0.1):
            b = sel & (c["saturation"] <= hi + 1e-12) & (c["saturation"] > hi - 0.1 + 1e-12)
            if b.any():
                r = ec[b] / el[b]
                bands.append(f"S {hi - 0.1:.1f}-{hi:.1f}: {np.median(r):.3f} ({r.min():.3f}-{r.max():.3f}, {b.sum()})")
        print_row({"path": name, "events compared": k, "ratio median": round(float(np.median(ratio)), 3),
                   "ratio 10-90 %": f"{np.percentile(ratio, 10):.3f}-{np.percentile(ratio, 90):.3f}",
                   "coupled strain at the last compared": round(float(ec[k - 1]), 5),
                   "top-load strain there": round(float(el[k - 1]), 5),
                   "at the run's end": f"{ec[-1]:.5f} against {el[-1]:.5f}"})
        print(f"  {name}: coupled / top-load strain by saturation, median (range, events): " + "; ".join(bands))
    if Path(args.out).exists():  # rows of other sizes and seeds stay
        with open(args.out, newline="") as f:
            kept = [r for r in csv.DictReader(f) if (int(r["particles"]), int(r["seed"])) != (n, args.seed)]
        rows = kept + rows
    write_table(rows, args.out)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    s = c["saturation"]
    a.plot(s, p0, ".-", label="P_c after the jumps (event start)")
    a.plot(s, p1, ".-", label="P_c at the event's end")
    a.set_xlabel("saturation")
    a.set_ylabel("capillary pressure of the liquid body [Pa]")
    a.invert_xaxis()
    a.legend()
    b.plot(s, 100 * ec, "k.-", label="coupled (capillary forces)")
    b.plot(s, 100 * strain["start-end"], ".-", label="top load, the coupled path")
    b.plot(s, 100 * strain["end"], ".-", label="top load, each event's end P_c")
    b.axvspan(s[k - 1], s[0], color="0.92", zorder=0, label="one body (compared)")
    b.set_xlabel("saturation")
    b.set_ylabel("volumetric strain [%]")
    b.invert_xaxis()
    b.legend(fontsize=8)
    fig.suptitle(f"oedometer check: {n} poly particles, {jumps} jumps per event")
    fig.tight_layout()
    png = Path(args.out).with_name(f"{Path(args.out).stem}_{n}.png")
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
