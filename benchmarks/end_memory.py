"""Peak memory of network + drying at the end of a drying, where the vapour factor is largest,
without drying the whole packing first.

    .venv/bin/python benchmarks/end_memory.py [--sizes 5000 100000] [--wet-fraction 0.002]
                                              [--work /tmp/poredry-scale]

The `exact` factor only grows: it holds the fill of every gas node, so its largest state is the
last one, with (nearly) every pore gas. A full `exact` drying of 100,000 particles takes many
hours here, so this benchmark makes that state directly: it dries one jump with a checkpoint,
rewrites the checkpoint so that only the lowest pores holding `--wet-fraction` of the pore
volume are still full (the last liquid of a drying from the top; the evaporated mass set so
that the mass balance holds), and resumes it to the end. The resume factorises the gas region
afresh and then row-adds the last pores, as the drying would.

The packings and networks are scale.py's (made in --work if missing). Where scale.py's full
`exact` run of a size is in --work, its measured peak is printed beside the resumed one: the
resumed state is an upper bound if it is the larger (a fresh factorisation of the whole gas
region needs more working memory than the row-adds that built the same factor). Writes
benchmarks/results/end_memory.csv.
"""
import argparse
import json
import time
from pathlib import Path

import h5py
import numpy as np

from results_table import print_row, run, write_table
from tradeoff import ROOT

import scale


def late_state(network, checkpoint, wet_fraction):
    """Rewrites a checkpoint of the first jump: pores below the height that holds wet_fraction
    of the pore volume full, every other pore gas. Returns (wet pores, their volume fraction)."""
    with h5py.File(network, "r") as f:
        z = f["pore.centre"][:, 2]
        volume = f["pore.volume"][:]
    with h5py.File(checkpoint, "r+") as f:
        density = json.loads(f.attrs["options"])["density_kg_m3"]
        gas = f["vapour.gas"][:]
        order = np.argsort(z, kind="stable")
        below = np.cumsum(volume[order]) <= wet_fraction * volume.sum()
        wet = np.zeros(len(z), bool)
        wet[order[below]] = True
        # a pore emptied in the first jump stays gas: its u is a solved value, not the
        # Dirichlet value a wet pore must carry
        wet &= gas[: len(z)] == 0
        liquid = np.where(wet, volume, 0.0)
        gas[: len(z)] = (~wet).astype(np.uint8)
        f["pore.liquid_volume"][...] = liquid
        f["vapour.gas"][...] = gas
        f.attrs["liquid_total_m3"] = liquid.sum()
        f.attrs["evaporated_kg"] = (f.attrs["pore_volume_sum"] - liquid.sum()) * density
        f.attrs["evaporated_compensation_kg"] = 0.0
    return int(wet.sum()), float(liquid.sum() / volume.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 100000])
    ap.add_argument("--wet-fraction", type=float, default=0.002,
                    help="pore volume still full at the resume (the lowest pores)")
    ap.add_argument("--pack-ranks", type=int, default=2)
    ap.add_argument("--work", default="/tmp/poredry-scale")
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "end_memory.csv"))
    args = ap.parse_args()
    Path(args.work).mkdir(parents=True, exist_ok=True)
    rows = []
    for n in sorted(args.sizes):
        pack, _, _ = scale.prepare(args, n)
        net, out = pack / "network.h5", pack / "end-memory"
        start = run([args.bin, "dry", "--network", net, "--out", out, "--max-jumps", 1, "--checkpoint-every", 1,
                     "--quiet"])
        wet, fraction = late_state(net, out / "checkpoint.h5", args.wet_fraction)
        t0 = time.perf_counter()
        run([args.bin, "dry", "--network", net, "--out", out, "--resume", "--quiet"])
        wall = time.perf_counter() - t0
        s = json.loads((out / "summary.json").read_text())
        v = s.get("vapour_solver", {})
        row = {"particles": n, "pores": s["n_pores"], "wet_pores": wet, "wet_fraction": f"{fraction:.4g}",
               "resumed_jumps": s["n_jumps"] - 1, "factor_nonzeros": v.get("factor_nonzeros", ""),
               "factorise_s": round(v.get("factorise_s", float("nan")), 1), "wall_s": round(wall, 1),
               "first_jump_s": round(start, 1), "peak_memory_mib": round(s["peak_memory_mib"]),
               "mass_balance_error": f"{s.get('mass_balance_error', float('nan')):.2g}"}
        full = pack / "dry-exact" / "summary.json"
        if full.exists():
            f = json.loads(full.read_text())
            row.update(full_run_peak_mib=round(f["peak_memory_mib"]),
                       full_run_factor_nonzeros=f.get("vapour_solver", {}).get("factor_nonzeros", ""))
        rows.append(row)
        print_row(row)
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
