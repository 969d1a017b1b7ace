"""Speed against accuracy: one poly and one mono packing dried in `exact` mode and in every
approximate option, each compared with `exact` on the same packing.

    .venv/bin/python benchmarks/tradeoff.py [--particles 2000] [--presets poly mono] [--no-couple | --only-couple]

For each option: wall time, speed-up over exact, and the error against exact: total drying
time (relative), the saturation curve (max |dS| at equal normalised time t/t_dry), the
normalised drying-rate curve (max |d(E/E0)| at equal saturation). `msp` against `inscribed` is
another model, not an approximation: its distance is reported the same way. Coupled runs
(a 500-particle poly packing, two-way coupling) vary jumps_per_event and rebuild_displacement
and report the force field's relative RMS difference over the particles at S = 0.9, 0.5,
0.2 and the largest difference in volumetric strain at equal saturation against 10 jumps per event (the network particles of the two runs matched by id). Writes benchmarks/results/tradeoff.csv and tradeoff.png
(speed-up vs error, log axes).
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from results_table import print_row, run, write_table

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
import poredry  # noqa: E402

OPTIONS = [  # (name, config text)
    ("exact", ""),
    ("batched jumps_per_solve=2", '[solver]\nmode = "batched"\njumps_per_solve = 2\n'),
    ("batched jumps_per_solve=5", '[solver]\nmode = "batched"\njumps_per_solve = 5\n'),
    ("batched jumps_per_solve=10", '[solver]\nmode = "batched"\njumps_per_solve = 10\n'),
    ("batched jumps_per_solve=50", '[solver]\nmode = "batched"\njumps_per_solve = 50\n'),
    ("local hops=2 full_every=10", '[solver]\nmode = "local"\nlocal_hops = 2\n'),
    ("local hops=4 full_every=10", '[solver]\nmode = "local"\n'),
    ("local hops=8 full_every=10", '[solver]\nmode = "local"\nlocal_hops = 8\n'),
    ("local hops=4 full_every=50", '[solver]\nmode = "local"\nfull_solve_every = 50\n'),
    ("column boundary layer", '[boundary_layer]\nmodel = "column"\n'),
    ("grid cell 0.5x", "cell:0.5"),
    ("grid cell 2x", "cell:2"),
    ("grid cell 4x", "cell:4"),
    ("entry radius msp (other model)", "msp"),
    ("meniscus throat (other model)", '[vapour]\nmeniscus = "throat"\n'),
    ("kelvin on (extra physics)", "[physics]\nkelvin = true\n"),
    ("gravity on (extra physics)", "[physics]\ngravity = true\n"),
    ("viscosity on (extra physics)", "[physics]\nviscosity = true\n"),
]




def curve_errors(run_a, ref, s_grid=None):
    """(relative drying-time error, max |dS| at equal t/t_dry, max |d(E/E0)| at equal S, over
    s_grid, by default 0.02-0.98). A run stopped early: its drying time is its last jump's."""
    ca, cr = run_a["curve"], ref["curve"]
    ta, tr = run_a["summary"]["total_drying_time_s"], ref["summary"]["total_drying_time_s"]
    tau = np.linspace(0, 1, 401)
    sa = np.interp(tau, np.r_[0, ca["time_s"] / ta], np.r_[1, ca["saturation"]])
    sr = np.interp(tau, np.r_[0, cr["time_s"] / tr], np.r_[1, cr["saturation"]])
    s_grid = np.linspace(0.02, 0.98, 97) if s_grid is None else s_grid
    ea = np.interp(s_grid, ca["saturation"][::-1], ca["normalised_rate"][::-1])
    er = np.interp(s_grid, cr["saturation"][::-1], cr["normalised_rate"][::-1])
    return abs(ta / tr - 1), float(np.abs(sa - sr).max()), float(np.abs(ea - er).max())


def drying_rows(args, work, preset):
    pack = work / f"{preset}{args.particles}"
    if not (pack / "packing.dump").exists():
        run([args.bin, "pack", "--preset", preset, "--particles", args.particles, "--seed", 1, "--out", pack, "--quiet"])
    nets = {}
    for er in ("inscribed", "msp"):
        nets[er] = pack / f"network_{er}.h5"
        if not nets[er].exists():
            run([args.bin, "network", pack / "packing.dump", "--out", nets[er], "--entry-radius", er])
    rows, ref, ref_wall = [], None, None
    for name, cfg in OPTIONS:
        net = nets["msp"] if cfg == "msp" else nets["inscribed"]
        if cfg.startswith("cell:"):  # multiples of the default cell, as the exact run used it
            h = ref["summary"]["options"]["boundary_layer_cell_size_m"]
            cfg = f"[boundary_layer]\ncell_size_m = {float(cfg[5:]) * h:.6e}\n"
        elif cfg == "msp":
            cfg = ""
        f = work / "cfg.toml"
        f.write_text(cfg)
        out = work / f"dry-{preset}-{len(rows)}"
        run([args.bin, "dry", "--network", net, "--config", f, "--out", out, "--quiet"])
        r = poredry.load_run(out)
        wall = r["summary"]["wall_time_s"]  # the drying itself, without reading the network
        if ref is None:
            ref, ref_wall = r, wall
        dt, ds, de = curve_errors(r, ref)
        rows.append({"packing": f"{preset}{args.particles}", "option": name, "pores": r["summary"]["n_pores"],
                     "wall_s": round(wall, 3), "speedup": round(ref_wall / wall, 2), "drying_time_s": r["summary"]["total_drying_time_s"],
                     "err_drying_time": f"{dt:.3g}", "err_saturation_curve": f"{ds:.3g}", "err_rate_curve": f"{de:.3g}",
                     "err_force_rms": ""})
        print_row(rows[-1])
    return rows


def curve_of(out):
    """(saturation, volumetric strain) per event of a coupled run."""
    c = np.genfromtxt(out / "coupling.csv", delimiter=",", names=True)
    return c["saturation"], c["volumetric_strain"]


def couple_rows(args, work):
    pack = work / "couple-poly500"
    if not (pack / "packing.restart").exists():
        run([args.bin, "pack", "--preset", "poly", "--particles", 500, "--seed", 1, "--out", pack, "--quiet"])
    # (jumps per event, rebuild tolerance in smallest radii): two-way, the default coupling
    variants = [(10, 0.05), (20, 0.05), (50, 0.05), (100, 0.05), (50, 0.1), (50, 0.2)]
    rows, ref, ref_wall = [], None, None
    for jpe, tol in variants:
        f = work / "couple.toml"
        f.write_text(f"[coupling]\njumps_per_event = {jpe}\nrebuild_displacement = {tol}\noutput_every = 1\n")
        out = work / f"couple-{jpe}-{tol}"
        if not (args.reuse and (out / "summary.json").exists()):
            run([args.bin, "couple", "--in", ROOT / "liggghts_inputs" / "couple.in", "--config", f, "--out", out,
                 "--var", "pack", pack, "--quiet"])
        r = poredry.load_run(out)
        wall = r["summary"]["wall_time_s"]
        if ref is None:
            ref, ref_wall = r, wall
        errs = []
        for target in (0.9, 0.5, 0.2):
            a = min(r["snapshots"], key=lambda s: abs(s["saturation"] - target))
            b = min(ref["snapshots"], key=lambda s: abs(s["saturation"] - target))
            common, ia, ib = np.intersect1d(a["particle.id"], b["particle.id"], return_indices=True)
            fa, fb = a["particle.capillary_force"][ia], b["particle.capillary_force"][ib]
            errs.append(np.sqrt(np.mean(np.sum((fa - fb) ** 2, axis=1)) / np.mean(np.sum(fb ** 2, axis=1))))
        # the mechanical result: volumetric strain at equal saturation, against the reference
        mine, theirs = curve_of(out), curve_of(work / f"couple-{variants[0][0]}-{variants[0][1]}")
        grid = np.linspace(max(mine[0].min(), theirs[0].min()), min(mine[0].max(), theirs[0].max()), 200)
        strain = lambda c: np.interp(grid, c[0][::-1], c[1][::-1])  # saturation falls along the run
        err_strain = float(np.max(np.abs(strain(mine) - strain(theirs))))
        rows.append({"packing": "poly500 coupled", "option": f"jumps_per_event={jpe} rebuild_displacement={tol}",
                     "pores": r["summary"]["n_pores"], "wall_s": round(wall, 3), "speedup": round(ref_wall / wall, 2),
                     "drying_time_s": r["summary"]["total_drying_time_s"],
                     "err_drying_time": f"{abs(r['summary']['total_drying_time_s'] / ref['summary']['total_drying_time_s'] - 1):.3g}",
                     "err_saturation_curve": "", "err_rate_curve": "",
                     "err_force_rms": "/".join(f"{e:.3g}" for e in errs),
                     "err_strain": f"{err_strain:.3g}"})
        print_row(rows[-1])
    return rows


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = ["batched", "local", "grid", "column", "entry", "meniscus", "kelvin", "gravity", "viscosity"]
    colours = dict(zip(families, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, ax = plt.subplots(figsize=(8, 5.5))
    seen = set()
    for r in rows:
        if r["option"] == "exact" or not r["err_saturation_curve"]:
            continue
        fam = r["option"].split()[0]
        err = max(float(r["err_saturation_curve"]), 1e-6)
        label = fam if fam not in seen else None
        seen.add(fam)
        ax.scatter(float(r["speedup"]), err, color=colours.get(fam, "k"), label=label,
                   marker="o" if r["packing"].startswith("poly") else "s")
        short = r["option"].replace("jumps_per_solve=", "").replace(" (other model)", "").replace(" (extra physics)", "")
        short = short.replace("batched ", "").replace("local ", "").replace("boundary layer", "")
        ax.annotate(short, (float(r["speedup"]), err), fontsize=6, xytext=(3, 2), textcoords="offset points",
                    color=colours.get(fam, "k"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("speed-up over exact [-]  (circles: poly 2,000; squares: mono 2,000)")
    ax.set_ylabel("max |dS| at equal t/t_dry against exact [-]")
    ax.legend(fontsize="small", title="option")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--presets", nargs="+", default=["poly", "mono"])
    ap.add_argument("--no-couple", action="store_true")
    ap.add_argument("--only-couple", action="store_true", help="re-run the coupled rows, keep the others from the CSV")
    ap.add_argument("--reuse", action="store_true", help="coupled runs already finished in --work are not run again")
    ap.add_argument("--work", default="/tmp/poredry-tradeoff")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "tradeoff.csv"))
    ap.add_argument("--plot-only", action="store_true", help="redraw the plot from the CSV")
    args = ap.parse_args()
    if args.plot_only:
        import csv
        plot(list(csv.DictReader(open(args.out))), Path(args.out).with_suffix(".png"))
        return
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    if args.only_couple:
        import csv
        rows = [r for r in csv.DictReader(open(args.out)) if "coupled" not in r["packing"]]
    else:
        for preset in args.presets:
            rows += drying_rows(args, work, preset)
    if not args.no_couple:
        rows += couple_rows(args, work)
    write_table(rows, args.out)
    plot(rows, Path(args.out).with_suffix(".png"))


if __name__ == "__main__":
    main()
