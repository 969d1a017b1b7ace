"""Writes the bad-network corpus: damaged copies of a good network file, each with what the
error must say (or, for a repaired case, that it reads like the original). Run by
tests/python/test_bad_networks.py on a network made from a fixture; not committed as binaries
because this script makes them.

    python make_bad_networks.py GOOD.h5 OUT_DIR     -> OUT_DIR/*.h5 and OUT_DIR/expected.tsv

expected.tsv: name <TAB> stage <TAB> fragment. stage "read": reading the file fails with the
fragment; "dry": the file reads, `poredry dry` refuses it with the fragment; "same": the file
reads and dries exactly like GOOD (a documented repair, e.g. a boolean stored at another width).
"""
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np


def cases():
    """(name, stage, fragment, edit(h5py.File))"""

    def replace(name, data, dtype=None):
        def edit(f):
            del f[name]
            f.create_dataset(name, data=data, dtype=dtype)
        return edit

    def set_value(name, index, value):
        def edit(f):
            d = f[name][()]
            d[index] = value
            del f[name]
            f[name] = d
        return edit

    def enum_of(name, base):
        def edit(f):
            d = f[name][()].astype(base)
            values = {int(v): int(v) for v in np.unique(d)}
            t = h5py.enum_dtype({f"V{k}": v for k, v in values.items()}, basetype=base)
            del f[name]
            f.create_dataset(name, data=d, dtype=t)
        return edit

    def attr(name, value):
        def edit(f):
            if value is None:
                del f.attrs[name]
            else:
                f.attrs[name] = value
        return edit

    def drop(name):
        def edit(f):
            del f[name]
        return edit

    def throat_rows(rows):
        """every throat.* dataset re-indexed by rows (a repeated or dropped throat)"""
        def edit(f):
            for k in [k for k in f if k.startswith("throat.")]:
                d = f[k][()][rows]
                del f[k]
                f[k] = d
        return edit

    def scale(name, factor):
        def edit(f):
            d = f[name][()] * factor
            del f[name]
            f[name] = d
        return edit

    return [
        # HDF5 datatypes the reader must convert or refuse (the ASan crash class)
        ("surface_enum_int32", "same", "", enum_of("pore.surface", np.int32)),
        ("surface_enum_int64", "same", "", enum_of("pore.surface", np.int64)),
        ("walls_enum_int64", "same", "", enum_of("pore.walls", np.int64)),
        ("surface_int32", "same", "", lambda f: replace("pore.surface", f["pore.surface"][()].astype(np.int32))(f)),
        ("volume_enum_int8", "read", "dataset 'pore.volume' is stored as an enum; expected floating-point numbers",
         lambda f: replace("pore.volume", np.zeros(f["pore.volume"].shape, np.int8),
                           h5py.enum_dtype({"A": 0, "B": 1}, basetype=np.int8))(f)),
        ("volume_strings", "read", "dataset 'pore.volume' is stored as strings",
         lambda f: replace("pore.volume", np.array([b"1e-12"] * f["pore.volume"].shape[0]))(f)),
        ("conns_float", "read", "dataset 'throat.conns' is stored as floating-point numbers; expected integers",
         lambda f: replace("throat.conns", f["throat.conns"][()].astype(float))(f)),
        ("surface_float", "read", "dataset 'pore.surface' is stored as floating-point numbers; expected integers or booleans",
         lambda f: replace("pore.surface", f["pore.surface"][()].astype(float))(f)),
        ("surface_two", "read", "dataset 'pore.surface' row 3 = 2: must be 0 or 1",
         lambda f: replace("pore.surface", np.where(np.arange(f["pore.surface"].shape[0]) == 3, 2,
                                                    f["pore.surface"][()].astype(np.int8)).astype(np.int8))(f)),
        ("walls_too_large", "read", "dataset 'pore.walls' row 0 = 200: must be a 6-bit mask",
         set_value("pore.walls", 0, 200)),
        ("centre_two_columns", "read", "dataset 'pore.centre' has shape",
         lambda f: replace("pore.centre", f["pore.centre"][()][:, :2])(f)),
        ("volume_scalar", "read", "dataset 'pore.volume' has shape ()", replace("pore.volume", 1e-12)),
        ("area_short", "read", "dataset 'throat.area' has",
         lambda f: replace("throat.area", f["throat.area"][()][:-1])(f)),
        # silently wrong results: each refused with the dataset and the index
        ("self_loop", "read", "throat.conns row 0 joins pore",
         lambda f: set_value("throat.conns", (0, 1), f["throat.conns"][0, 0])(f)),
        ("duplicate_throat", "read", "both join pores",
         lambda f: throat_rows(np.r_[np.arange(f["throat.conns"].shape[0]), 0])(f)),
        ("conns_out_of_range", "read", "throat.conns row 2 names pore 99999999", set_value("throat.conns", (2, 1), 99999999)),
        ("infinite_length", "read", "throat.length[5] = inf", set_value("throat.length", 5, np.inf)),
        ("nan_area", "read", "throat.area[1] = nan", set_value("throat.area", 1, np.nan)),
        ("negative_radius", "read", "throat.radius[4] = -1e-06", set_value("throat.radius", 4, -1e-6)),
        ("nan_entry_pressure", "read", "throat.entry_pressure[0] = nan", set_value("throat.entry_pressure", 0, np.nan)),
        ("nan_surface_area", "read", "pore.surface_area[7] = nan", set_value("pore.surface_area", 7, np.nan)),
        ("negative_surface_distance", "read", "pore.surface_distance[2] = -1",
         set_value("pore.surface_distance", 2, -1.0)),
        ("negative_volume", "read", "pore.volume[9] = -1e-12", set_value("pore.volume", 9, -1e-12)),
        ("nan_centre", "read", "pore.centre[6] = nan", set_value("pore.centre", (6, 2), np.nan)),
        # a pore of another box: E0, the top distance and the height would be silently wrong
        ("centre_outside_box", "read", "dataset 'pore.centre' row 6: z = 1 m lies outside the box",
         set_value("pore.centre", (6, 2), 1.0)),
        ("all_volumes_zero", "read", "every pore.volume is 0",
         lambda f: (replace("pore.volume", np.zeros(f["pore.volume"].shape))(f), attr("void_volume", 0.0)(f))),
        ("void_volume_disagrees", "read", "attribute void_volume = ",
         lambda f: attr("void_volume", 2 * float(f.attrs["void_volume"]))(f)),
        ("inverted_box", "read", "the box (attributes box_lo, box_hi) is empty or not finite along x",
         lambda f: attr("box_hi", np.array([-1.0, 1.0, 1.0]))(f)),
        ("nan_box", "read", "empty or not finite along y",
         lambda f: attr("box_lo", np.array([0.0, np.nan, 0.0]))(f)),
        ("missing_box", "read", "attribute 'box_lo' is missing", attr("box_lo", None)),
        ("box_two_numbers", "read", "attribute 'box_hi' must hold 3 numbers", attr("box_hi", np.array([1.0, 1.0]))),
        ("hidden_spheres_text", "read", "attribute 'hidden_spheres' must be one number", attr("hidden_spheres", "many")),
        ("missing_throat_radius", "read", "dataset 'throat.radius' is missing", drop("throat.radius")),
        ("missing_volume", "read", "dataset 'pore.volume' is missing", drop("pore.volume")),
        ("volume_is_a_group", "read", "'pore.volume' is not a dataset",
         lambda f: (drop("pore.volume")(f), f.create_group("pore.volume"))),
        # a resource bound: a 1 km box would ask the boundary-layer grid for 1e13 nodes
        ("kilometre_box", "dry", "more than the limit",
         lambda f: attr("box_hi", np.asarray(f.attrs["box_lo"]) + np.array([1000.0, 1000.0, 1.0]))(f)),
    ]


def main(good, out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, stage, fragment, edit in cases():
        path = out / f"{name}.h5"
        shutil.copyfile(good, path)
        with h5py.File(path, "r+") as f:
            edit(f)
        rows.append(f"{name}.h5\t{stage}\t{fragment}")
    # bytes that are not HDF5, a signature with junk behind it, and an HDF5 file cut in half
    (out / "not_hdf5.h5").write_bytes(bytes(range(256)) * 4)
    rows.append("not_hdf5.h5\tread\tnot an HDF5 file")
    (out / "signature_then_junk.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 4)
    rows.append("signature_then_junk.h5\tread\tcannot open the HDF5 file (damaged or truncated?)")
    data = Path(good).read_bytes()
    (out / "truncated.h5").write_bytes(data[: len(data) // 2])
    rows.append("truncated.h5\tread\t")
    (out / "expected.tsv").write_text("\n".join(rows) + "\n")
    print(f"wrote {len(rows)} bad networks to {out}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
