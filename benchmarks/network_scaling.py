"""Network build cost for random polydisperse packings of 10k, 100k and 1M spheres.

Random overlapping spheres (radii uniform on [50, 150] um, nominal solid fraction 0.6: the
stress case, with hidden spheres and many corrected cells) are written as LIGGGHTS dumps and
`poredry network` builds each network; its own timers and peak-memory figures per stage are
collected. Not a test: it prints a table and writes it to benchmarks/results/.

    .venv/bin/python benchmarks/network_scaling.py [--sizes 10000 100000 1000000]
"""
import argparse
import re
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from results_table import print_row, write_table

ROOT = Path(__file__).resolve().parents[1]


def write_dump(path, n, seed):
    rng = np.random.default_rng(seed)
    r = rng.uniform(50e-6, 150e-6, n)
    edge = float((np.sum(4 / 3 * np.pi * r**3) / 0.6) ** (1 / 3))
    x = rng.uniform(0, edge, (n, 3))
    with open(path, "w") as f:
        f.write(f"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n")
        for _ in range(3):
            f.write(f"0 {edge!r}\n")
        f.write("ITEM: ATOMS id type x y z radius\n")
        data = np.column_stack([np.arange(1, n + 1), np.ones(n), x, r])
        np.savetxt(f, data, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--bin", default=str(ROOT / "build" / "poredry"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "network_scaling.csv"))
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            dump = Path(tmp) / f"random_{n}.dump"
            write_dump(dump, n, seed=n)
            t0 = time.perf_counter()
            p = subprocess.run([args.bin, "network", str(dump), "--out", str(Path(tmp) / f"net_{n}.h5")],
                               capture_output=True, text=True, check=True)
            wall = time.perf_counter() - t0
            out = p.stdout + p.stderr
            num = lambda pat: float(re.search(pat, out).group(1))
            row = {
                "spheres": n,
                "pores": int(num(r"(\d+) pores")),
                "throats": int(num(r"(\d+) throats")),
                "hidden_spheres": int(num(r"(\d+) hidden spheres")),
                "read_s": num(r"read ([\d.]+) s"),
                "triangulation_s": num(r"triangulation ([\d.]+) s"),
                "geometry_s": num(r"geometry ([\d.]+) s"),
                "write_s": num(r"write ([\d.]+) s"),
                "total_s": num(r"total ([\d.]+) s"),
                "process_wall_s": round(wall, 3),
                "peak_mib_read": num(r"([\d.]+) MiB after reading"),
                "peak_mib_network": num(r"([\d.]+) MiB after the network"),
                "peak_mib_write": num(r"([\d.]+) MiB after writing"),
            }
            row["pores_per_s"] = round(row["pores"] / (row["triangulation_s"] + row["geometry_s"]))
            rows.append(row)
            print_row(row)
    write_table(rows, args.out)


if __name__ == "__main__":
    main()
