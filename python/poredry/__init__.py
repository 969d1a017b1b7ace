"""Post-processing of poredry runs: the files of DESIGN.md section 7 as numpy arrays.

Arrays are keyed OpenPNM-style ("pore.volume", "throat.conns", ...), in SI units.
"""
import csv
import json
from pathlib import Path

import h5py
import numpy as np

from .exchange import from_openpnm, to_openpnm

__all__ = ["load_network", "load_run", "to_openpnm", "from_openpnm", "surface_drop", "plateau_rate",
           "semi_constant_rate_end"]


def load_network(path):
    """Reads a network file of `poredry network` (or any tool writing the same contract).

    Returns a dict of numpy arrays ("pore.volume" [m^3], "pore.centre" [m] (N x 3),
    "throat.conns" (M x 2 pore indices), "throat.area" [m^2], "throat.length" [m],
    "throat.entry_pressure" [Pa], ...) plus the file's scalars under "attrs" (hull_volume,
    solid_volume, void_volume [m^3], box_lo, box_hi [m], options).
    """
    with h5py.File(path, "r") as f:
        out = {name: f[name][()] for name in f if isinstance(f[name], h5py.Dataset)}
        out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    return out


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def load_run(directory):
    """Reads the output folder of `poredry dry` or `poredry couple`.

    Returns a dict: "summary" (summary.json), "curve" (drying.csv or coupling.csv as
    columns: time_s [s], saturation [-], evaporation_rate_kg_s [kg/s], normalised_rate
    E/E0 [-], n_clusters, ...), and "snapshots" (list of dicts per saved step or event,
    with "step", "time_s", "saturation" and the datasets of that group, e.g.
    "pore.liquid_volume" [m^3], "particle.capillary_force" [N], if snapshots.h5 or
    events.h5 exists).
    """
    d = Path(directory)
    run = {"summary": json.loads((d / "summary.json").read_text()), "path": d}
    for name in ("drying.csv", "coupling.csv"):
        if (d / name).exists():
            run["curve"] = _read_csv(d / name)
            run["kind"] = "dry" if name == "drying.csv" else "couple"
            break
    snaps = []
    for name in ("snapshots.h5", "events.h5"):
        if (d / name).exists():
            with h5py.File(d / name, "r") as f:
                for key in sorted(f):
                    g = f[key]
                    s = {k: g[k][()] for k in g}
                    s.update({k: g.attrs[k] for k in g.attrs})
                    snaps.append(s)
    run["snapshots"] = snaps
    return run


def surface_drop(curve, fraction=0.9):
    """Saturation S [-] at which the drying rate first falls below `fraction` of its value
    at the first Haines jump, E(S -> 1): the drop when the surface pores empty (S near 0.97
    in dense packings), the usual "critical moisture content" criterion. `curve` is
    run["curve"] of `load_run`; 0.0 when the rate never falls that far.
    """
    rate = np.asarray(curve["evaporation_rate_kg_s"])
    sat = np.asarray(curve["saturation"])
    below = np.flatnonzero(rate < fraction * rate[0])
    return float(sat[below[0]]) if below.size else 0.0


PLATEAU = (0.5, 0.9)  # the saturations of the semi-constant period's plateau


def _windowed_median(sat, rate, at, width):
    m = (sat <= at) & (sat > at - width)
    return float(np.median(rate[m])) if m.any() else np.nan


def plateau_rate(curve):
    """E/E0 of the semi-constant rate period: the median of the normalised rate over the
    jumps with S in PLATEAU (after the surface drop, before the falling-rate period)."""
    sat, rate = np.asarray(curve["saturation"]), np.asarray(curve["normalised_rate"])
    m = (sat >= PLATEAU[0]) & (sat <= PLATEAU[1])
    return float(np.median(rate[m])) if m.any() else float("nan")


def semi_constant_rate_end(curve, fraction=0.75, width=0.05):
    """Saturation S [-] at the end of the semi-constant rate period (the paper's S = 0.4-0.5
    at 2,000 particles): going down from S = PLATEAU[0] in steps of 0.01, the first S where
    the median E/E0 over the jumps in (S - width, S] falls below `fraction` of the plateau
    rate. The median over a window keeps single jumps (a cluster splitting) from ending the
    period. 0.0 when the rate never falls that far.
    """
    sat, rate = np.asarray(curve["saturation"]), np.asarray(curve["normalised_rate"])
    plateau = plateau_rate(curve)
    for at in np.round(np.arange(PLATEAU[0], 0.0, -0.01), 2):
        m = _windowed_median(sat, rate, at, width)
        if m < fraction * plateau:
            return float(at)
    return 0.0
