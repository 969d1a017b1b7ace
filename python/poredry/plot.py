"""Drying curves, cluster counts (the paper's Fig. 4) and capillary force fields (Fig. 5).

    python -m poredry.plot DIR [DIR ...] --out FIG_DIR [--saturations 0.9 0.5 0.2]

writes drying_curves.png/.pdf and clusters.png/.pdf into FIG_DIR, and for every run that
saved capillary forces (`poredry couple`, or `poredry dry --forces`) force_field_NAME.png/.pdf,
and for coupled runs shrinkage.png/.pdf (drying curve, volumetric strain against saturation and
time).
"""
import argparse
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from . import PoredryFileError, load_run  # noqa: E402

_AXES = {"x": 0, "y": 1, "z": 2}


def _runs(runs, needs=("curve",)):
    """The runs as load_run gives them; a folder (str or Path) is loaded here. A run without
    what the plot needs is a PoredryFileError naming its folder (was a bare TypeError)."""
    if isinstance(runs, (str, Path, dict)):
        runs = [runs]
    out = []
    for r in runs:
        run = load_run(r) if isinstance(r, (str, Path)) else r
        if not isinstance(run, dict) or "path" not in run or "summary" not in run:
            raise TypeError(f"expected a run folder or what poredry.load_run returns, got {type(r).__name__}")
        for key in needs:
            if not run.get(key):
                raise PoredryFileError(f"{run['path']}: no {key} (drying.csv or coupling.csv) to plot")
        out.append(run)
    return out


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
    for run in _runs(runs):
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
    for run in _runs(runs):
        ax.plot(run["curve"]["saturation"], run["curve"]["n_clusters"], label=_label(run))
    ax.set_xlabel("saturation S [-]")
    ax.set_ylabel("liquid clusters [-]")
    ax.invert_xaxis()
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def force_snapshots(run):
    """The saved states of a run that carry capillary forces and particle positions."""
    return [s for s in run["snapshots"] if "particle.capillary_force" in s and "particle.position" in s]


def nearest_snapshots(run, saturations):
    """For each target saturation S [-], the force-carrying snapshot whose saturation is closest."""
    snaps = force_snapshots(run)
    if not snaps:
        raise ValueError(f"{run['path']}: no saved capillary forces (run `poredry couple`, or `poredry dry --forces`)")
    sat = np.array([s["saturation"] for s in snaps])
    return [snaps[int(np.argmin(np.abs(sat - target)))] for target in saturations]


def slab_mask(position, radius, normal="y", thickness=None):
    """Particles whose centre lies within thickness/2 [m] of the sample's mid-plane normal to
    `normal`; thickness defaults to 4 mean radii. thickness = inf selects the whole sample."""
    k = _AXES[normal]
    if thickness is None:
        thickness = 4.0 * float(np.mean(radius))
    c = position[:, k]
    mid = 0.5 * (c.min() + c.max())
    return np.abs(c - mid) <= 0.5 * thickness


def force_field(run, saturations=(0.9, 0.5, 0.2), normal="y", thickness=None, axes=None):
    """The capillary force field (the paper's Fig. 5): the particles of a slab drawn as discs in
    the plane normal to `normal` (the vertical z always upwards), coloured by the magnitude
    |F| [N] of their capillary force, with arrows of the in-plane force components; one panel
    per target saturation (the nearest saved state). Colour scale and arrow scale are shared by
    the panels (the longest arrow is two mean radii). Returns the figure.
    """
    snaps = nearest_snapshots(run, saturations)
    horiz = 0 if normal != "x" else 1
    if axes is None:
        fig, axes = plt.subplots(1, len(snaps), figsize=(3.6 * len(snaps) + 1.0, 3.6), squeeze=False,
                                 layout="constrained")
        axes = axes[0]
    fig = axes[0].figure
    mags = [np.linalg.norm(s["particle.capillary_force"], axis=1) for s in snaps]
    vmax = max(float(m.max()) for m in mags) or 1.0
    norm = matplotlib.colors.Normalize(vmin=0.0, vmax=vmax)
    rbar = float(np.mean(snaps[0]["particle.radius"]))
    mm = 1e3
    # the frame is the sample as first saved: a particle that left it (one-way coupling keeps
    # pulling on a particle whose meniscus it outran) is not allowed to shrink the sample
    first = force_snapshots(run)[0]
    lo = (first["particle.position"] - first["particle.radius"][:, None]).min(axis=0) * mm
    hi = (first["particle.position"] + first["particle.radius"][:, None]).max(axis=0) * mm
    for ax, s, mag in zip(axes, snaps, mags):
        pos, rad, f = s["particle.position"], s["particle.radius"], s["particle.capillary_force"]
        sel = slab_mask(pos, rad, normal, thickness)
        discs = PatchCollection([Circle((pos[i, horiz] * mm, pos[i, 2] * mm), rad[i] * mm) for i in np.flatnonzero(sel)],
                                cmap="viridis", norm=norm, edgecolor="0.3", linewidth=0.3)
        discs.set_array(mag[sel])
        ax.add_collection(discs)
        ax.quiver(pos[sel, horiz] * mm, pos[sel, 2] * mm, f[sel, horiz], f[sel, 2], angles="xy", scale_units="xy",
                  scale=vmax / (2 * rbar * mm), color="red", width=0.004)
        ax.set_aspect("equal")
        ax.set_xlim(lo[horiz], hi[horiz])
        ax.set_ylim(lo[2], hi[2])
        ax.set_xlabel(f"{'xyz'[horiz]} [mm]")
        ax.set_ylabel("z [mm]")
        ax.set_title(f"S = {s['saturation']:.2f}, t = {s['time_s']:.3g} s")
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap="viridis"), ax=list(axes),
                 label="capillary force |F| [N]")
    return fig


def shrinkage(runs, axes=None):
    """The mechanical response of coupled runs (coupling.csv): the drying curve S(t), the
    volumetric strain against saturation and against time, one line per run."""
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    else:
        fig = axes[0].figure
    ax_sat, ax_es, ax_et = axes
    for run in _runs(runs):
        c = run["curve"]
        t = c["time_s"] / 3600.0
        label = _label(run)
        ax_sat.plot(t, c["saturation"], label=label)
        ax_es.plot(c["saturation"], 100 * c["volumetric_strain"], label=label)
        ax_et.plot(t, 100 * c["volumetric_strain"], label=label)
    ax_sat.set_xlabel("drying time [h]")
    ax_sat.set_ylabel("saturation S [-]")
    ax_sat.set_title("drying curve")
    ax_es.set_xlabel("saturation S [-]")
    ax_es.invert_xaxis()  # drying goes left to right
    ax_es.set_ylabel("volumetric strain [%]")
    ax_es.set_title("shrinkage against saturation")
    ax_et.set_xlabel("drying time [h]")
    ax_et.set_ylabel("volumetric strain [%]")
    ax_et.set_title("shrinkage against time")
    for ax in axes:
        ax.grid(alpha=0.3)
    if len(runs) > 1:
        ax_sat.legend()
    return fig


def save(fig, out, name):
    """Writes OUT/NAME.png and .pdf, each complete or not at all (a temporary file, renamed),
    and closes the figure."""
    out = Path(out)
    for ext in ("png", "pdf"):
        tmp = out / f".{name}.{ext}.tmp"
        fig.savefig(tmp, dpi=150, format=ext)
        tmp.replace(out / f"{name}.{ext}")
    plt.close(fig)
    print(f"wrote {out / name}.png and .pdf")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="output folders of poredry dry or poredry couple")
    ap.add_argument("--out", default="figures")
    ap.add_argument("--saturations", type=float, nargs="+", default=[0.9, 0.5, 0.2],
                    help="saturations of the force-field panels (nearest saved state)")
    ap.add_argument("--slab", type=float, default=None, metavar="M",
                    help="slab thickness [m] of the force field (default 4 mean radii; 'inf' for all)")
    args = ap.parse_args(argv)
    try:
        runs = [load_run(d) for d in args.runs]
    except PoredryFileError as e:  # a message, not a traceback
        print(f"poredry.plot: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dried = [r for r in runs if r.get("kind") == "dry"]  # coupled runs have no per-jump rate curve
    if dried:
        save(drying_curves(dried), out, "drying_curves")
        save(clusters(dried), out, "clusters")
    coupled = [r for r in runs if r.get("kind") == "couple" and "volumetric_strain" in r.get("curve", {})]
    if coupled:
        save(shrinkage(coupled), out, "shrinkage")
    for run in runs:
        if force_snapshots(run):
            save(force_field(run, args.saturations, thickness=args.slab), out, f"force_field_{run['path'].name}")


if __name__ == "__main__":
    sys.exit(main())
