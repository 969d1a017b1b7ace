"""Post-processing of poredry runs: the files of docs/formats.md as numpy arrays.

Arrays are keyed OpenPNM-style ("pore.volume", "throat.conns", ...), in SI units.
"""
import csv
import json
import stat
from pathlib import Path

import h5py
import numpy as np

from .exchange import from_openpnm, to_openpnm

__all__ = ["load_network", "load_run", "to_openpnm", "from_openpnm", "surface_drop", "plateau_rate",
           "semi_constant_rate_end", "PoredryFileError"]


class PoredryFileError(ValueError):
    """A file poredry's loaders cannot use: the message names the file and the dataset, row
    or key, and what is wrong with it."""


def regular_file(path, what="file"):
    """The path, if it is a regular file (a FIFO or a device would block the reader forever,
    a folder cannot be read); PoredryFileError otherwise."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise PoredryFileError(f"{p}: no such {what}") from None
    except OSError as e:
        raise PoredryFileError(f"{p}: cannot read the {what}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a regular file"
        raise PoredryFileError(f"{p}: is {kind}; the {what} must be a regular file")
    return p


# The network contract's datasets: (columns, kind); None columns: one value per row.
_NETWORK = {"pore.volume": (None, "f"), "pore.centre": (3, "f"), "throat.conns": (2, "i"), "throat.area": (None, "f"),
            "throat.length": (None, "f"), "throat.entry_pressure": (None, "f")}


def _check_network(path, out):
    for name, (cols, kind) in _NETWORK.items():
        if name not in out:
            raise PoredryFileError(f"{path}: dataset '{name}' missing: not a poredry network file")
        a = out[name]
        shape_ok = a.ndim == 1 if cols is None else (a.ndim == 2 and a.shape[1] == cols)
        if not shape_ok:
            want = "N" if cols is None else f"N x {cols}"
            raise PoredryFileError(f"{path}: dataset '{name}' has shape {a.shape}, expected {want}")
        if kind == "i" and a.dtype.kind not in "iu":
            raise PoredryFileError(f"{path}: dataset '{name}' holds {a.dtype}, expected integers")
        if kind == "f" and (a.dtype.kind not in "fiu" or not np.all(np.isfinite(a))):
            bad = np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1))[:1] if a.dtype.kind in "fiu" else [0]
            raise PoredryFileError(f"{path}: dataset '{name}' row {int(bad[0]) if len(bad) else 0}: not a finite number")
    n_pores = len(out["pore.volume"])
    for name in ("pore.centre",):
        if len(out[name]) != n_pores:
            raise PoredryFileError(f"{path}: dataset '{name}' has {len(out[name])} rows, pore.volume has {n_pores}")
    n_throats = len(out["throat.conns"])
    for name in ("throat.area", "throat.length", "throat.entry_pressure"):
        if len(out[name]) != n_throats:
            raise PoredryFileError(f"{path}: dataset '{name}' has {len(out[name])} rows, throat.conns has {n_throats}")
    bad = np.flatnonzero((out["throat.conns"] < 0).any(axis=1) | (out["throat.conns"] >= n_pores).any(axis=1))
    if len(bad):
        raise PoredryFileError(f"{path}: dataset 'throat.conns' row {bad[0]}: {out['throat.conns'][bad[0]].tolist()} "
                               f"names no pore (the network has {n_pores})")
    bad = np.flatnonzero(out["pore.volume"] <= 0)
    if len(bad):
        raise PoredryFileError(f"{path}: dataset 'pore.volume' row {bad[0]}: {out['pore.volume'][bad[0]]} m^3, "
                               "must be positive")


def load_network(path):
    """Reads a network file of `poredry network` (or any tool writing the same contract).

    Returns a dict of numpy arrays ("pore.volume" [m^3], "pore.centre" [m] (N x 3),
    "throat.conns" (M x 2 pore indices), "throat.area" [m^2], "throat.length" [m],
    "throat.entry_pressure" [Pa], ...) plus the file's scalars under "attrs" (hull_volume,
    solid_volume, void_volume [m^3], box_lo, box_hi [m], options).
    """
    path = regular_file(path, "network file")
    try:
        with h5py.File(path, "r") as f:
            out = {name: f[name][()] for name in f if isinstance(f[name], h5py.Dataset)}
            out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    except OSError as e:
        raise PoredryFileError(f"{path}: not a readable HDF5 file ({e})") from None
    _check_network(path, out)
    return out


def _read_csv(path):
    """A run's curve as columns of finite numbers; PoredryFileError names the file and row."""
    path = regular_file(path, "curve")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if not header:
                return {}
            cols = {k: [] for k in header}
            if len(cols) != len(header):
                raise PoredryFileError(f"{path}: line 1: a column name appears twice")
            for line, row in enumerate(reader, start=2):
                if len(row) != len(header):
                    raise PoredryFileError(f"{path}: line {line}: {len(row)} fields, the header has {len(header)}")
                for k, v in zip(header, row):
                    try:
                        x = float(v)
                    except ValueError:
                        raise PoredryFileError(f"{path}: line {line}, column '{k}': '{v}' is not a number") from None
                    if not np.isfinite(x):
                        raise PoredryFileError(f"{path}: line {line}, column '{k}': {v} is not finite")
                    cols[k].append(x)
    except UnicodeDecodeError as e:
        raise PoredryFileError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    return {k: np.array(v) for k, v in cols.items()}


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
    if not d.is_dir():
        raise PoredryFileError(f"{d}: not a folder: give the --out folder of a poredry dry or couple run")
    summary = regular_file(d / "summary.json", "run summary")
    try:
        doc = json.loads(summary.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PoredryFileError(f"{summary}: not the JSON poredry writes ({e})") from None
    if not isinstance(doc, dict):
        raise PoredryFileError(f"{summary}: holds a JSON {type(doc).__name__}, expected an object")
    run = {"summary": doc, "path": d}
    for name in ("drying.csv", "coupling.csv"):
        if (d / name).exists() or (d / name).is_symlink():
            run["curve"] = _read_csv(d / name)
            run["kind"] = "dry" if name == "drying.csv" else "couple"
            for col in ("time_s", "saturation"):
                if run["curve"] and col not in run["curve"]:
                    raise PoredryFileError(f"{d / name}: line 1: no column '{col}'")
            break
    snaps = []
    for name in ("snapshots.h5", "events.h5"):
        if (d / name).exists() or (d / name).is_symlink():
            path = regular_file(d / name, "snapshot file")
            try:
                with h5py.File(path, "r") as f:
                    for key in sorted(f):
                        g = f[key]
                        if not isinstance(g, h5py.Group):
                            raise PoredryFileError(f"{path}: '{key}' is not a group of one saved state")
                        s = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
                        s.update({k: g.attrs[k] for k in g.attrs})
                        for k in ("step", "time_s", "saturation"):
                            if k not in s or not np.all(np.isfinite(np.asarray(s[k], dtype=float))):
                                raise PoredryFileError(f"{path}: group '{key}' attribute '{k}' missing or not finite")
                        snaps.append(s)
            except OSError as e:
                raise PoredryFileError(f"{path}: not a readable HDF5 file ({e})") from None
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
