"""What each optional physics term does to the drying, and what it costs: for the default
scene (2,000 `poly`, seed 1) and for a scene where the term matters, the run with the term
against the same scene without it (the paper's model).

    .venv/bin/python benchmarks/physics_effects.py [--particles 2000] [--work DIR]

Per scene: the analyser's number for the term, the drying time with and without, the
largest |dS| at equal time t/t_dry,without and the largest |d(E/E0)| at equal saturation
between the two curves, the wall time of each and their ratio. Writes
benchmarks/results/physics_effects.csv and physics_effects.png (the drying curves).

Scenes where the term matters:
- heat: the default scene is one (dry air at 20 C, heat only from the air: the wet surface
  cools to 277.9 K and evaporates at 0.365 of the isothermal rate). Its whole heat run takes
  about 40 minutes here (one sparse LU of 2 x 11,960 unknowns per jump, 0.11 s early on, more
  as the gas region grows): --max-jumps bounds it.
  The approximation of held temperatures (`[heat] held_temperature_tolerance`, and with it
  the isothermal solver modes) against this exact heat run: --heat-held 0.003 0.01
  0.01:compensated (a tolerance, optionally with a [solver] mode).
- viscosity: a model liquid with water's vapour properties and a viscosity of 1 Pa s
  (glycerol's is 1.4 Pa s at 20 C) under a 0.1 mm boundary layer (strong forced convection):
  Ca ~ 0.2. For water the capillary number does not depend on the particle size (rate ~ d^2,
  conductance ~ d^3, thresholds ~ 1/d), so only a faster drying, a taller sample or a more
  viscous liquid raise it.
"""
import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from results_table import print_row, run, write_table
from tradeoff import curve_errors

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
import poredry  # noqa: E402

# term: (switch, [(scene name, scene config)])
EFFECTS = {
    "heat": ("[physics]\nheat = true\n", [
        ("default scene (dry air, heat from the air only)", ""),
    ]),
    "viscosity": ("[physics]\nviscosity = true\n", [
        ("default scene (water, s_BL 1 mm)", ""),
        ("viscous liquid 1 Pa s, s_BL 0.1 mm", "[liquid]\nviscosity_Pa_s = 1.0\n[boundary_layer]\nthickness_m = 1.0e-4\n"),
    ]),
}


def merge(*parts):
    """Concatenates config fragments, one [table] header each (TOML forbids a table twice)."""
    tables = {}
    for part in parts:
        table = None
        for line in part.splitlines():
            line = line.strip()
            if line.startswith("["):
                table = line
                tables.setdefault(table, [])
            elif line:
                tables[table].append(line)
    return "".join(f"{t}\n" + "".join(f"{l}\n" for l in lines) for t, lines in tables.items())


def compare(with_term, without):
    """(max |dS| at equal t / t_dry,without, max |d(E/E0)| at equal S)."""
    ca, cr = with_term["curve"], without["curve"]
    tr = without["summary"]["total_drying_time_s"]
    tau = np.linspace(0, 1, 401)
    sa = np.interp(tau * tr, np.r_[0, ca["time_s"]], np.r_[1, ca["saturation"]])
    sr = np.interp(tau * tr, np.r_[0, cr["time_s"]], np.r_[1, cr["saturation"]])
    s = np.linspace(0.02, 0.98, 97)
    ea = np.interp(s, ca["saturation"][::-1], ca["normalised_rate"][::-1])
    er = np.interp(s, cr["saturation"][::-1], cr["normalised_rate"][::-1])
    return float(np.abs(sa - sr).max()), float(np.abs(ea - er).max())


def scene_number(bin_, net, cfg, term):
    out = run_capture([bin_, "scene", "--network", net, "--config", cfg])
    key = {"viscosity": "capillary:", "heat": "heat:"}[term]
    line = next(l for l in out.splitlines() if l.startswith(key))
    return float(line.split()[-5])  # value, threshold, matters, "<term> on|off"


def run_capture(cmd):
    import subprocess
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=True)
    return p.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--work", default="/tmp/poredry-physics")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--terms", nargs="+", default=list(EFFECTS))
    ap.add_argument("--network", help="a network file to use instead of the default scene's packing")
    ap.add_argument("--label", default="", help="prefix of the scene names (with --network)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "physics_effects.csv"))
    ap.add_argument("--max-jumps", type=int, default=0,
                    help="every run stops after this many jumps (0: whole dryings); the drying-time "
                         "and curve columns are then those of the first jumps")
    ap.add_argument("--baseline-bin", help="also run the term with this (older) build: its wall time beside "
                                           "today's and whether both give the same drying")
    ap.add_argument("--baseline-blas", help="a folder with the libblas.so.3 the baseline runs with "
                                            "(e.g. /usr/lib/x86_64-linux-gnu/blas, the reference BLAS)")
    ap.add_argument("--heat-held", nargs="*", default=[], metavar="TOL[:MODE]",
                    help="heat with held temperatures at these tolerances (and [solver] modes), each against "
                         "the exact heat run: cost, coupled solves, drying-time and curve errors")
    args = ap.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.network:
        net = Path(args.network)
    else:
        pack = work / f"poly{args.particles}"
        if not (pack / "packing.dump").exists():
            run([args.bin, "pack", "--preset", "poly", "--particles", args.particles, "--seed", 1, "--out", pack, "--quiet"])
        net = work / "network.h5"
        if not net.exists():
            run([args.bin, "network", pack / "packing.dump", "--out", net])
    rows, curves = [], []
    for term in args.terms:
        switch, scenes = EFFECTS[term]
        for k, (scene, scene_cfg) in enumerate(scenes):
            runs = {}
            limit = ["--max-jumps", args.max_jumps] if args.max_jumps else []
            for on in (False, True):
                cfg = work / f"{term}-{k}-{int(on)}.toml"
                cfg.write_text(merge(scene_cfg, switch if on else ""))
                out = work / f"{term}-{k}-{int(on)}"
                run([args.bin, "dry", "--network", net, "--config", cfg, "--out", out, "--quiet"] + limit)
                runs[on] = poredry.load_run(out)
            before = {}
            if args.baseline_bin:
                out = work / f"{term}-{k}-1-baseline"
                env = dict(os.environ)
                if args.baseline_blas:
                    env["LD_LIBRARY_PATH"] = args.baseline_blas + ":" + env.get("LD_LIBRARY_PATH", "")
                run([args.baseline_bin, "dry", "--network", net, "--config", work / f"{term}-{k}-1.toml", "--out", out,
                     "--quiet"] + limit, env=env)
                base = poredry.load_run(out)
                ca, cb = runs[True]["curve"], base["curve"]
                same = len(ca["time_s"]) == len(cb["time_s"]) and bool(np.all(ca["emptied_pore"] == cb["emptied_pore"]))
                before = {"wall_with_before_s": round(base["summary"]["wall_time_s"], 2),
                          "speedup": round(base["summary"]["wall_time_s"] / runs[True]["summary"]["wall_time_s"], 2),
                          "same_pores_as_before": same,
                          "max_rel_dt_before": f"{np.abs(ca['time_s'] / cb['time_s'] - 1).max():.2g}" if same else "",
                          }
            ds, de = compare(runs[True], runs[False])
            t_on, t_off = (runs[x]["summary"]["total_drying_time_s"] for x in (True, False))
            w_on, w_off = (runs[x]["summary"]["wall_time_s"] for x in (True, False))
            rows.append({"term": term, "scene": args.label + scene, "pores": runs[True]["summary"]["n_pores"],
                         "analyser_number": f"{scene_number(args.bin, net, work / f'{term}-{k}-0.toml', term):.3g}",
                         "drying_time_without_s": round(t_off, 1), "drying_time_with_s": round(t_on, 1),
                         "rel_change_drying_time": f"{t_on / t_off - 1:.3g}",
                         "max_dS_equal_time": f"{ds:.3g}", "max_dE_equal_S": f"{de:.3g}",
                         "wall_without_s": round(w_off, 2), "wall_with_s": round(w_on, 2),
                         "cost_factor": round(w_on / w_off, 2), "jumps": runs[True]["summary"]["n_jumps"],
                         **before})
            print_row(rows[-1])
            curves.append((term, args.label + scene, runs))
            if term == "heat":
                rows += held_temperature_rows(args, work, net, k, scene_cfg + switch, runs, limit)
    # rows of the terms not run this time stay as they were
    if Path(args.out).exists():
        import csv
        ran = {(r["term"], r["scene"]) for r in rows}
        kept = [r for r in csv.DictReader(open(args.out)) if (r["term"], r["scene"]) not in ran]
        rows = kept + rows
    write_table(rows, args.out)
    tag = "_".join(args.terms) + ("_" + Path(args.network).stem if args.network else "")
    plot(curves, Path(args.out).with_suffix(f".{tag}.png"))


def held_temperature_rows(args, work, net, k, cfg_text, runs, limit):
    """Heat with the menisci's temperatures held between coupled solves, against the exact heat
    run (runs[True]); its cost against the isothermal one (runs[False])."""
    rows = []
    exact, iso = runs[True], runs[False]
    for spec in args.heat_held:
        tol, _, mode = spec.partition(":")
        extra = f"[heat]\nheld_temperature_tolerance = {float(tol)}\n" + (f'[solver]\nmode = "{mode}"\n' if mode else "")
        name = f"held{tol}" + (f"-{mode}" if mode else "")
        cfg = work / f"heat-{k}-{name}.toml"
        cfg.write_text(merge(cfg_text, extra))
        out = work / f"heat-{k}-{name}"
        run([args.bin, "dry", "--network", net, "--config", cfg, "--out", out, "--quiet"] + limit)
        r = poredry.load_run(out)
        dt, ds, de = curve_errors(r, exact)
        ca, ce = r["curve"], exact["curve"]
        n = min(len(ca["time_s"]), len(ce["time_s"]))
        dT = np.nanmax(np.abs(ca["meniscus_temperature_mean_K"][:n] - ce["meniscus_temperature_mean_K"][:n]))
        w = r["summary"]["wall_time_s"]
        rows.append({"term": "heat", "scene": f"{args.label}held temperatures {tol}" + (f", mode {mode}" if mode else ""),
                     "pores": r["summary"]["n_pores"], "jumps": r["summary"]["n_jumps"],
                     "drying_time_with_s": round(r["summary"]["total_drying_time_s"], 1),
                     "wall_with_s": round(w, 2), "cost_factor": round(w / iso["summary"]["wall_time_s"], 2),
                     "coupled_solves": r["summary"]["heat"]["coupled_solves"],
                     "speedup_vs_exact_heat": round(exact["summary"]["wall_time_s"] / w, 1),
                     "err_drying_time_vs_exact_heat": f"{dt:.3g}", "err_dS_vs_exact_heat": f"{ds:.3g}",
                     "err_dE_vs_exact_heat": f"{de:.3g}", "max_dT_menisci_K_same_jump": f"{dT:.3g}"})
        print_row(rows[-1])
    return rows


def plot(curves, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(curves), figsize=(4.2 * len(curves), 6.5), squeeze=False)
    for j, (term, scene, runs) in enumerate(curves):
        for on, style in ((False, "--"), (True, "-")):
            c = runs[on]["curve"]
            label = f"{term} {'on' if on else 'off'}"
            axes[0, j].plot(c["time_s"] / 3600, c["saturation"], style, label=label)
            axes[1, j].plot(c["saturation"], c["normalised_rate"], style, label=label)
        axes[0, j].set_title(scene, fontsize=9)
        axes[0, j].set_xlabel("drying time [h]")
        axes[0, j].set_ylabel("saturation S [-]")
        axes[1, j].set_xlabel("saturation S [-]")
        axes[1, j].set_ylabel("E / E0 [-]")
        axes[1, j].invert_xaxis()
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
