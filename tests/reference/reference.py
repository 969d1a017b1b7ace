"""Frozen reference results (LAMMPS-style regression data): what whole runs on the committed
fixtures give, with a tolerance per quantity and the reason for it. A change that shifts a
drying time, an emptied pore, a force or a coupled event fails the suite; when the change is
meant, regenerate and review the diff:

    .venv/bin/python tests/reference/reference.py            # every case
    .venv/bin/python tests/reference/reference.py dry_poly500 # one case

Each case is a function of (poredry executable, work folder) returning {quantity: value};
the tests (tests/python/test_reference.py, and the coupled case in test_couple_cli.py,
which reuses its one-way run) compute the same quantities and compare them with
compare(). The JSON files beside this one hold the values.
"""
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FIXTURES = ROOT / "tests" / "fixtures"

# Tolerance per quantity: ("exact",) for integers and pore ids, ("rel", eps) relative to the
# value, ("abs", eps) absolute, ("scaled", eps) relative to the largest magnitude of the array.
TOLERANCE = {
    "n_pores": ("exact",), "n_throats": ("exact",), "n_surface_pores": ("exact",), "closed_throats": ("exact",),
    "n_jumps": ("exact",), "peak_clusters": ("exact",), "first_emptied_pores": ("exact",),
    "events": ("exact",), "force_particle_ids": ("exact",),
    # sums of 10^4 doubles in a fixed order: another compiler's contractions move the last bits
    "porosity": ("rel", 1e-10), "void_volume_m3": ("rel", 1e-10),
    # the exact solver matches the reference mode to 1e-9 (theory.md §6); a run
    # matches itself far closer, so 1e-9 is what any solver change may cost
    "total_drying_time_s": ("rel", 1e-9), "time_at_saturation_s": ("rel", 1e-9),
    "rate_at_saturation": ("abs", 1e-9),
    "capillary_force_N": ("scaled", 1e-9),
    # one-way coupling: the drying is that of the fixed network (1e-9 as above); the strain
    # comes from the DEM, which amplifies round-off in the forces: a solver change that moved
    # the event times by 3e-15 moved the strain by 5e-6 of its largest value after one event
    # and 6.6e-3 after ten (contacts open and close in another order). 2e-2 is three times
    # that, and still fails a change of the mechanics of a few per cent
    "event_time_s": ("rel", 1e-9), "event_saturation": ("abs", 1e-12),
    "event_max_force_N": ("rel", 1e-6), "event_volumetric_strain": ("scaled", 2e-2),
}
SATURATIONS = (0.9, 0.5, 0.2)


def run(args):
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=1200)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")


def network_case(dump):
    def case(exe, work):
        net = work / "net.h5"
        run([exe, "network", dump, "--out", net])
        with h5py.File(net) as f:
            return {"n_pores": int(f["pore.volume"].shape[0]), "n_throats": int(f["throat.conns"].shape[0]),
                    "n_surface_pores": int(f["pore.surface"][:].astype(bool).sum()),
                    "closed_throats": int((f["throat.radius"][:] == 0).sum()),
                    "porosity": float(f.attrs["void_volume"] / f.attrs["hull_volume"]),
                    "void_volume_m3": float(f.attrs["void_volume"])}
    case.command = f"poredry network {dump.relative_to(ROOT)} --out net.h5"
    return case


def drying_quantities(out):
    """Of a finished `dry` folder: times, sequence, rates at SATURATIONS, clusters."""
    s = json.loads((out / "summary.json").read_text())
    c = np.genfromtxt(out / "drying.csv", delimiter=",", names=True)
    sat, t, e = c["saturation"], c["time_s"], c["normalised_rate"]
    # saturation falls with the step: interpolate on the reversed (rising) arrays
    return {"n_jumps": s["n_jumps"], "total_drying_time_s": s["total_drying_time_s"],
            "peak_clusters": s["peak_clusters"], "first_emptied_pores": [int(p) for p in c["emptied_pore"][:200]],
            "time_at_saturation_s": [float(np.interp(x, sat[::-1], t[::-1])) for x in SATURATIONS],
            "rate_at_saturation": [float(np.interp(x, sat[::-1], e[::-1])) for x in SATURATIONS]}


def dry_case(dump):
    def case(exe, work):
        run([exe, "dry", dump, "--out", work / "dry", "--quiet"])
        return drying_quantities(work / "dry")
    case.command = f"poredry dry {dump.relative_to(ROOT)} --out dry"
    return case


FORCE_STEP = 500


def forces_case(exe, work, ids=None):
    """Capillary forces after FORCE_STEP jumps: the 20 largest at generation (their ids are
    frozen with them, so a near tie in the ranking cannot change what is compared)."""
    run([exe, "dry", FIXTURES / "poly500.dump", "--out", work / "f", "--quiet", "--forces",
         "--snapshot-every", FORCE_STEP, "--max-jumps", FORCE_STEP])
    with h5py.File(work / "f" / "snapshots.h5") as f:
        g = f[f"step_{FORCE_STEP:06d}"]
        pid, force = g["particle.id"][:], g["particle.capillary_force"][:]
    if ids is None:
        ids = pid[np.argsort(-np.linalg.norm(force, axis=1), kind="stable")[:20]]
    row = {int(i): k for k, i in enumerate(pid)}
    return {"force_particle_ids": [int(i) for i in ids], "capillary_force_N": force[[row[int(i)] for i in ids]].tolist()}


forces_case.command = (f"poredry dry tests/fixtures/poly500.dump --forces --snapshot-every {FORCE_STEP} "
                       f"--max-jumps {FORCE_STEP}")

# The coupled case is the one-way run of tests/python/test_couple_cli.py (its fixture uses
# these settings, so the suite makes the run once for several tests).
COUPLE_PACK = ["pack", "--preset", "poly", "--particles", 300, "--seed", 2, "--quiet"]
ONE_WAY = '[coupling]\nmode = "one-way"\njumps_per_event = 100\noutput_every = 2\n'
ONE_WAY_EVENTS = 10


def couple_quantities(out):
    c = np.genfromtxt(out / "coupling.csv", delimiter=",", names=True)
    return {"events": int(len(c)), "event_time_s": c["time_s"].tolist(), "event_saturation": c["saturation"].tolist(),
            "event_max_force_N": c["max_force_N"].tolist(), "event_volumetric_strain": c["volumetric_strain"].tolist()}


def couple_case(exe, work):
    run([exe, *COUPLE_PACK, "--out", work / "pack"])
    (work / "c.toml").write_text(ONE_WAY + f"max_events = {ONE_WAY_EVENTS}\n")
    run([exe, "couple", "--in", ROOT / "liggghts_inputs" / "couple.in", "--config", work / "c.toml",
         "--out", work / "couple", "--var", "pack", work / "pack", "--quiet"])
    return couple_quantities(work / "couple")


couple_case.command = (f"poredry {' '.join(map(str, COUPLE_PACK))} --out pack; poredry couple --in "
                       "liggghts_inputs/couple.in --config c.toml (one-way, 100 jumps per event, 10 events)")

CASES = {
    "network_poly500": network_case(FIXTURES / "poly500.dump"),
    "network_mono500": network_case(FIXTURES / "mono500.dump"),
    "dry_poly500": dry_case(FIXTURES / "poly500.dump"),
    "dry_mono500": dry_case(FIXTURES / "mono500.dump"),
    "forces_poly500": forces_case,
    "couple_one_way_poly300": couple_case,
}


def load(name):
    return json.loads((HERE / f"{name}.json").read_text())


def compare(name, got):
    """The quantities of `got` that differ from the frozen case `name` beyond their
    tolerance, as readable lines (empty: all agree)."""
    frozen = load(name)["quantities"]
    bad = []
    if sorted(frozen) != sorted(got):
        bad.append(f"quantities {sorted(got)} differ from the frozen {sorted(frozen)}")
    for q in sorted(set(frozen) & set(got)):
        want, have = np.asarray(frozen[q]["value"], dtype=float), np.asarray(got[q], dtype=float)
        kind = frozen[q]["tolerance"]  # the file's, reviewed with its values
        if want.shape != have.shape:
            bad.append(f"{q}: shape {have.shape}, frozen {want.shape}")
            continue
        diff = np.abs(have - want)
        if kind[0] == "exact":
            limit = np.zeros_like(want)
        elif kind[0] == "rel":
            limit = kind[1] * np.abs(want)
        elif kind[0] == "abs":
            limit = np.full_like(want, kind[1])
        else:
            limit = np.full_like(want, kind[1] * np.abs(want).max())
        if (diff > limit).any():
            k = int(np.argmax(diff - limit))
            bad.append(f"{q}: {have.ravel()[k]!r} where {want.ravel()[k]!r} is frozen (entry {k} of {want.size}, "
                       f"tolerance {kind})")
    return bad


def write(name, got):
    head = {"case": name, "command": CASES[name].command,
            "regenerate": f".venv/bin/python tests/reference/reference.py {name}"}
    # one line per quantity, so that a review reads the diff quantity by quantity
    lines = [f" {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    rows = [f"  {json.dumps(q)}: {json.dumps({'value': v, 'tolerance': list(TOLERANCE[q])})}"
            for q, v in sorted(got.items())]
    text = "{\n" + "\n".join(lines) + '\n "quantities": {\n' + ",\n".join(rows) + "\n }\n}\n"
    json.loads(text)  # well-formed before it replaces anything
    path = HERE / f"{name}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main(argv):
    import tempfile
    exe = Path(ROOT / "build" / "poredry")
    for name in argv or list(CASES):
        with tempfile.TemporaryDirectory() as work:
            got = CASES[name](exe, Path(work))
        if (HERE / f"{name}.json").exists():
            changes = compare(name, got)
            print(f"{name}: " + ("unchanged" if not changes else "CHANGED:\n  " + "\n  ".join(changes)))
        else:
            print(f"{name}: new")
        write(name, got)


if __name__ == "__main__":
    main(sys.argv[1:])
