"""Drying curves and cluster counts of one or several runs (the paper's Fig. 4).

    python -m poredry.plot DIR [DIR ...] --out FIG_DIR

writes drying_curves.png/.pdf and clusters.png/.pdf into FIG_DIR.
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from . import load_run  # noqa: E402


def _label(run):
    name = run["path"].name
    return f"{name} (t_dry = {run['summary']['total_drying_time_s']:.3g} s)"


def drying_curves(runs, ax_rate=None, ax_sat=None):
    """Normalised drying rate E/E0 vs saturation S, and S vs normalised time t / t_dry.

    E0 = A_top (delta / s_BL) P M_v / (R T) ln((P - p_v,inf) / (P - p_v*)) is the free-water
    rate of the run; t_dry its total drying time. Returns the figure.
    """
    if ax_rate is None or ax_sat is None:
        fig, (ax_rate, ax_sat) = plt.subplots(1, 2, figsize=(10, 4))
    else:
        fig = ax_rate.figure
    for run in runs:
        c = run["curve"]
        ax_rate.plot(c["saturation"], c["normalised_rate"], label=_label(run))
        ax_sat.plot(c["time_s"] / run["summary"]["total_drying_time_s"], c["saturation"], label=_label(run))
    ax_rate.set_xlabel("saturation S [-]")
    ax_rate.set_ylabel("normalised drying rate E/E0 [-]")
    ax_rate.invert_xaxis()
    ax_sat.set_xlabel("normalised time t / t_dry [-]")
    ax_sat.set_ylabel("saturation S [-]")
    for ax in (ax_rate, ax_sat):
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def clusters(runs, ax=None):
    """Number of liquid clusters vs saturation. Returns the figure."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 4))
    else:
        fig = ax.figure
    for run in runs:
        ax.plot(run["curve"]["saturation"], run["curve"]["n_clusters"], label=_label(run))
    ax.set_xlabel("saturation S [-]")
    ax.set_ylabel("liquid clusters [-]")
    ax.invert_xaxis()
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="output folders of poredry dry")
    ap.add_argument("--out", default="figures")
    args = ap.parse_args(argv)
    runs = [load_run(d) for d in args.runs]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in (("drying_curves", drying_curves(runs)), ("clusters", clusters(runs))):
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{name}.{ext}", dpi=150)
        plt.close(fig)
        print(f"wrote {out / name}.png and .pdf")


if __name__ == "__main__":
    main()
