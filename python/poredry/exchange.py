"""Networks both ways between poredry's network file (docs/formats.md) and OpenPNM 3.

The file's names are OpenPNM-style already; where OpenPNM has a name of its own for the
same quantity, or uses the file's name for another one, the network gets OpenPNM's
(FILE_TO_OPENPNM below). OpenPNM's `pore.surface` labels every pore on a domain face and
its `pore.surface_area` is a pore's wall area, so poredry's pores open to the air above the
top face become the label `pore.top` (OpenPNM's name for the z-max face) and their open
faces `pore.top_*`. The file's attributes (the box, the volumes, the options the entry
pressures were computed with) travel in `network.params` as "poredry.NAME".
"""
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np

# file dataset -> OpenPNM property; one table for both directions
FILE_TO_OPENPNM = {
    "pore.centre": "pore.coords",
    "pore.volume": "pore.volume",
    "pore.surface": "pore.top",
    "pore.surface_area": "pore.top_open_area",
    "pore.surface_distance": "pore.top_distance",
    "pore.surface_entry_pressure": "pore.top_entry_pressure",
    "pore.spheres": "pore.spheres",
    "pore.walls": "pore.walls",
    "throat.conns": "throat.conns",
    "throat.area": "throat.cross_sectional_area",
    "throat.facet_void_area": "throat.facet_void_area",
    "throat.radius": "throat.radius",
    "throat.centre_to_facet": "throat.centre_to_facet",
    "throat.length": "throat.length",
    "throat.entry_pressure": "throat.entry_pressure",
}

# what each required OpenPNM property is, for the message when one is missing
REQUIRED = {
    "pore.coords": "pore centres [m], N x 3",
    "throat.conns": "the two pores of each throat, M x 2",
    "pore.volume": "void volume of each pore [m^3]",
    "throat.cross_sectional_area": "vapour cross-section of each throat [m^2]",
    "throat.length": "vapour path length of each throat [m] (centre to centre)",
    "throat.entry_pressure": "capillary entry pressure of each throat [Pa], e.g. 2 * gamma / radius",
    "pore.top": "label of the pores open to the air above the top face (bool)",
    "pore.top_open_area": "open area of a top pore's face to the air [m^2] (0 elsewhere)",
    "pore.top_distance": "distance of a top pore's centre to the top face [m], e.g. box_hi[2] - z",
    "pore.top_entry_pressure": "entry pressure of a top pore's open face [Pa] (inf elsewhere)",
}

# pore.walls bit -> OpenPNM's label of that face (x: left/right, y: front/back, z: bottom);
# the z-max face's label, pore.top, is poredry's pores open to the air
FACE_LABELS = {0: "left", 1: "right", 2: "front", 3: "back", 4: "bottom"}

LENGTHS = ("centre_to_centre", "conduit")

OPTIONAL_FILE_ATTRS = ("hull_volume", "solid_volume", "void_volume", "hidden_spheres")


def to_openpnm(network):
    """An OpenPNM Network from `load_network(path)`: the arrays under OpenPNM's names
    (FILE_TO_OPENPNM; `throat.diameter` = 2 x radius as well), the attributes in
    `params["poredry.NAME"]`. Needs OpenPNM (pip `openpnm`)."""
    import openpnm as op

    pn = op.network.Network(coords=network["pore.centre"], conns=network["throat.conns"])
    for name, value in network.items():
        if name in ("pore.centre", "throat.conns") or not name.startswith(("pore.", "throat.")):
            continue
        key = FILE_TO_OPENPNM.get(name, name)
        pn[key] = value.astype(bool) if key == "pore.top" else value
    pn["throat.diameter"] = 2.0 * network["throat.radius"]
    # a closed throat (no open area between its discs: infinite entry pressure) carries no
    # vapour in poredry; a zero cross-section keeps OpenPNM's transport the same without a mask
    closed = ~np.isfinite(network["throat.entry_pressure"])
    pn["throat.closed"] = closed
    pn["throat.cross_sectional_area"] = np.where(closed, 0.0, network["throat.area"])
    # OpenPNM's pore size: the diameter of the sphere of the pore's volume
    pn["pore.diameter"] = np.cbrt(6.0 * network["pore.volume"] / np.pi)
    # OpenPNM's face labels from the cells' wall vertices (bit f = 2 axis + side); its
    # pore.surface is every pore on a face. pore.top stays poredry's open pores.
    if "pore.walls" in network:
        walls = np.asarray(network["pore.walls"]).astype(np.int64)
        for bit, label in FACE_LABELS.items():
            pn["pore." + label] = (walls >> bit) & 1 == 1
        pn["pore.surface"] = (walls != 0) | pn["pore.top"]
    for name, value in network.get("attrs", {}).items():
        pn.params["poredry." + name] = value
    return pn


def _array(pn, key, rows, cols=None, dtype=float):
    a = np.asarray(pn[key])
    shape = (rows,) if cols is None else (rows, cols)
    if a.shape != shape:
        raise ValueError(f"OpenPNM network: {key} has shape {a.shape}, expected {shape}")
    if dtype is float:
        a = a.astype(np.float64)
        finite_ok = key in ("throat.entry_pressure", "pore.top_entry_pressure")  # inf: closed
        if np.isnan(a).any() or (not finite_ok and not np.isfinite(a).all()):
            raise ValueError(f"OpenPNM network: {key} holds NaN or infinite values; {REQUIRED.get(key, '')}")
        if (a < 0).any() and key != "pore.coords":
            raise ValueError(f"OpenPNM network: {key} holds negative values (first at row "
                             f"{int(np.flatnonzero(a.reshape(rows, -1).min(axis=1) < 0)[0])})")
    return a


def _param(pn, name, given):
    if given is not None:
        return given
    return pn.params.get("poredry." + name) if hasattr(pn, "params") else None


def from_openpnm(pn, path, *, box_lo=None, box_hi=None, length=None, throat_volume=None):
    """Writes an OpenPNM network as a poredry network file that `poredry dry --network`
    reads. It needs the properties of REQUIRED (a missing one is refused, naming it and what
    it is) and the sample box, from `box_lo`/`box_hi` [m] or `params["poredry.box_lo"]`/
    `["poredry.box_hi"]` (as `to_openpnm` leaves them), which must hold every pore. The
    throat radius is `throat.radius`, else half `throat.diameter`. Without a recorded
    `params["poredry.option.entry_radius"]` the entry pressures are taken as given (the dry
    summary says "network file (not recorded)").

    length: what `throat.length` is. poredry's vapour links run from pore centre to pore
      centre; OpenPNM's geometry models make `throat.length` the conduit's throat part only,
      between the pore bodies (a cubic network dries 36 % faster if that is taken for the
      distance). "centre_to_centre": the property is the distance between the pores;
      "conduit": it is OpenPNM's, and the distance between the two `pore.coords` is used.
      Default: "centre_to_centre" for a network from `to_openpnm`, refused otherwise.
    throat_volume: poredry's pores hold all the liquid; a `throat.volume` (40 % of the void
      of OpenPNM's cubic geometry) is either added to the pores, half to each end
      ("to_pores"), or refused (the default, when any is positive).

    The file is written completely or not at all; an existing file at `path` is replaced
    only by a complete one.
    """
    missing = [k for k in REQUIRED if k not in pn.keys()]
    if "throat.radius" not in pn.keys() and "throat.diameter" not in pn.keys():
        missing.append("throat.radius")
    if missing:
        lines = "\n".join(f"  {k}: {REQUIRED.get(k, 'entry radius of each throat [m] (or throat.diameter)')}"
                          for k in missing)
        raise ValueError(f"OpenPNM network: missing properties for a poredry network file:\n{lines}")
    lo, hi = _param(pn, "box_lo", box_lo), _param(pn, "box_hi", box_hi)
    if lo is None or hi is None:
        raise ValueError("OpenPNM network: the sample box is not known: pass box_lo and box_hi [m] "
                         "(the top face, z = box_hi[2], is the one open to the air)")
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not (hi > lo).all():
        raise ValueError(f"OpenPNM network: box_lo {lo} and box_hi {hi} must be 3 numbers each with hi > lo")

    from_poredry = hasattr(pn, "params") and "poredry.box_lo" in pn.params
    if length is None and from_poredry:
        length = "centre_to_centre"
    if length not in LENGTHS:
        raise ValueError(f"OpenPNM network: length={length!r}: say what throat.length is, length=\"conduit\" "
                         "(OpenPNM's geometry models: the throat between the pore bodies; poredry then takes the "
                         "distance between the pore centres) or length=\"centre_to_centre\" (it is that distance)")
    if throat_volume not in (None, "to_pores"):
        raise ValueError(f"OpenPNM network: throat_volume={throat_volume!r}: None (refuse a positive "
                         "throat.volume) or \"to_pores\" (add half of it to each of its pores)")

    n_pores, n_throats = len(pn["pore.coords"]), len(pn["throat.conns"])
    out = {}
    out["pore.centre"] = _array(pn, "pore.coords", n_pores, 3)
    tol = 1e-9 * (hi - lo)
    outside = np.flatnonzero(((out["pore.centre"] < lo - tol) | (out["pore.centre"] > hi + tol)).any(axis=1))
    if outside.size:
        i = int(outside[0])
        raise ValueError(f"OpenPNM network: {outside.size} pore(s) outside the box {lo} .. {hi} [m], the first pore "
                         f"{i} at {out['pore.centre'][i]}: give the box that holds the sample (box_lo, box_hi)")
    out["pore.volume"] = _array(pn, "pore.volume", n_pores)
    out["pore.surface"] = np.asarray(pn["pore.top"]).astype(np.uint8)
    if out["pore.surface"].shape != (n_pores,):
        raise ValueError(f"OpenPNM network: pore.top has shape {out['pore.surface'].shape}, expected ({n_pores},)")
    for fname in ("pore.surface_area", "pore.surface_distance", "pore.surface_entry_pressure"):
        out[fname] = _array(pn, FILE_TO_OPENPNM[fname], n_pores)
    conns = np.asarray(pn["throat.conns"])
    if conns.shape != (n_throats, 2) or not np.issubdtype(conns.dtype, np.integer):
        raise ValueError(f"OpenPNM network: throat.conns must be M x 2 integers, not {conns.shape} {conns.dtype}")
    out["throat.conns"] = conns.astype(np.int64)
    if ((conns < 0) | (conns >= n_pores)).any():
        raise ValueError(f"OpenPNM network: throat.conns names pores outside 0..{n_pores - 1}")
    top = out["pore.surface"].astype(bool)
    open_top = top & (out["pore.surface_area"] > 0)
    if not open_top.any():
        raise ValueError("OpenPNM network: no pore is open to the air: label the pores of the top face in pore.top "
                         "and give them a pore.top_open_area > 0 (nothing could evaporate)")
    bad = np.flatnonzero(open_top & ~(out["pore.surface_distance"] > 0))
    if bad.size:
        raise ValueError(f"OpenPNM network: pore.top_distance must be positive for the open top pores (the "
                         f"distance of the pore centre to the top face, m); pore {int(bad[0])} has "
                         f"{out['pore.surface_distance'][bad[0]]!r}")
    out["throat.area"] = _array(pn, "throat.cross_sectional_area", n_throats)
    out["throat.length"] = _array(pn, "throat.length", n_throats)
    if length == "conduit":
        out["throat.length"] = np.linalg.norm(out["pore.centre"][conns[:, 1]] - out["pore.centre"][conns[:, 0]], axis=1)
    bad = np.flatnonzero(~(out["throat.length"] > 0))
    if bad.size:
        raise ValueError(f"OpenPNM network: throat {int(bad[0])} has length {out['throat.length'][bad[0]]!r} "
                         f"({'between its pore centres' if length == 'conduit' else 'throat.length'}): two pores "
                         "at one place")
    if "throat.volume" in pn.keys():
        tv = _array(pn, "throat.volume", n_throats)
        if (tv > 0).any():
            if throat_volume != "to_pores":
                raise ValueError(f"OpenPNM network: throat.volume holds {tv.sum():.4g} m^3 "
                                 f"({tv.sum() / (tv.sum() + out['pore.volume'].sum()):.0%} of the void), which "
                                 "poredry's pores would not hold: pass throat_volume=\"to_pores\" to add half of "
                                 "each throat's volume to each of its pores")
            out["pore.volume"] = out["pore.volume"] + np.bincount(conns.ravel(), weights=np.repeat(0.5 * tv, 2),
                                                                  minlength=n_pores)
    out["throat.entry_pressure"] = _array(pn, "throat.entry_pressure", n_throats)
    out["throat.radius"] = (_array(pn, "throat.radius", n_throats) if "throat.radius" in pn.keys()
                            else 0.5 * _array(pn, "throat.diameter", n_throats))
    if "pore.spheres" in pn.keys():
        out["pore.spheres"] = np.asarray(pn["pore.spheres"]).astype(np.int64)
    if "pore.walls" in pn.keys():
        out["pore.walls"] = np.asarray(pn["pore.walls"]).astype(np.uint8)
    if "throat.facet_void_area" in pn.keys():
        out["throat.facet_void_area"] = _array(pn, "throat.facet_void_area", n_throats)
    if "throat.centre_to_facet" in pn.keys():  # where a meniscus in the throat sits
        out["throat.centre_to_facet"] = _array(pn, "throat.centre_to_facet", n_throats, 2)

    attrs = {"box_lo": lo, "box_hi": hi, "units": "SI (m, m^2, m^3, Pa)"}
    params = pn.params if hasattr(pn, "params") else {}
    for name in OPTIONAL_FILE_ATTRS:
        if "poredry." + name in params:
            attrs[name] = params["poredry." + name]
    for key in params:
        if key.startswith("poredry.option."):
            attrs[key[len("poredry."):]] = str(params[key])

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            for name, value in out.items():
                f.create_dataset(name, data=value)
            for name, value in attrs.items():
                f.attrs[name] = value
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path
