"""Frozen reference results (after LAMMPS' YAML reference tests): what whole runs on the
committed fixtures give, with a tolerance per quantity and the reason for it. Each case is a
file `tests/reference/cases/NAME.toml`: what it runs (`kind`, `fixture`, `config`,
`max_jumps`), why, and a `[frozen]` table written by this script with the values, their
tolerances and the commit and date they were generated at. A change that shifts a drying
time, an emptied pore, a force or a coupled event fails the suite; when the change is meant,
regenerate and review the diff:

    .venv/bin/python tests/reference/reference.py              # every case
    .venv/bin/python tests/reference/reference.py dry_poly500  # one case
    .venv/bin/python tests/reference/reference.py --same-csv OLD_EXE NEW_EXE
        # every dry case with two executables: their drying.csv must be byte-identical
        # (a change that moves no arithmetic, such as a refactoring)

The tests (tests/python/test_reference.py, and the coupled cases in test_couple_cli.py,
which reuse the runs made there) compute the same quantities and compare them with compare().
"""
import datetime
import filecmp
import json
import platform
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent
CASES = HERE / "cases"
ROOT = HERE.parents[1]
FIXTURES = ROOT / "tests" / "fixtures"
SCRIPT = ROOT / "liggghts_inputs" / "couple.in"

# Tolerance per quantity unless a case says otherwise: ("exact",) for integers and pore ids,
# ("rel", eps) relative to the value, ("abs", eps) absolute, ("scaled", eps) relative to the
# largest magnitude of the array.
TOLERANCE = {
    "n_pores": ("exact",), "n_throats": ("exact",), "n_surface_pores": ("exact",), "closed_throats": ("exact",),
    "n_jumps": ("exact",), "peak_clusters": ("exact",), "first_emptied_pores": ("exact",),
    "events": ("exact",), "force_particle_ids": ("exact",), "n_rebuilds": ("exact",),
    # sums of 10^4 doubles in a fixed order: another compiler's contractions move the last bits
    "porosity": ("rel", 1e-10), "void_volume_m3": ("rel", 1e-10),
    # the exact solver matches the reference mode to 1e-9 (docs/theory.md §6); a run
    # matches itself far closer, so 1e-9 is what any solver change may cost
    "total_drying_time_s": ("rel", 1e-9), "time_at_saturation_s": ("rel", 1e-9),
    "rate_at_saturation": ("abs", 1e-9), "meniscus_temperature_min_K": ("rel", 1e-9),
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
FORCE_STEP = 500
COUPLE_PACK = ["pack", "--preset", "poly", "--particles", 300, "--seed", 2, "--quiet"]


def names():
    return sorted(p.stem for p in CASES.glob("*.toml"))


def load(name):
    path = CASES / f"{name}.toml"
    with open(path, "rb") as f:
        case = tomllib.load(f)
    case["name"] = name
    return case


def run(args, timeout=1800):
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                       env=dict(__import__("os").environ, OMPI_ALLOW_RUN_AS_ROOT="1",
                                OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1"))
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")


def config_args(case, work):
    if not case.get("config"):
        return []
    (work / "c.toml").write_text(case["config"])
    return ["--config", work / "c.toml"]


def network_quantities(net):
    with h5py.File(net) as f:
        return {"n_pores": int(f["pore.volume"].shape[0]), "n_throats": int(f["throat.conns"].shape[0]),
                "n_surface_pores": int(f["pore.surface"][:].astype(bool).sum()),
                "closed_throats": int((f["throat.radius"][:] == 0).sum()),
                "porosity": float(f.attrs["void_volume"] / f.attrs["hull_volume"]),
                "void_volume_m3": float(f.attrs["void_volume"])}


def drying_quantities(out):
    """Of a finished `dry` folder: times, sequence, rates at the SATURATIONS it reached, clusters."""
    s = json.loads((out / "summary.json").read_text())
    c = np.genfromtxt(out / "drying.csv", delimiter=",", names=True)
    sat, t, e = c["saturation"], c["time_s"], c["normalised_rate"]
    reached = [x for x in SATURATIONS if x >= sat.min()]
    # saturation falls with the step: interpolate on the reversed (rising) arrays
    q = {"n_jumps": s["n_jumps"], "total_drying_time_s": s["total_drying_time_s"],
         "peak_clusters": s["peak_clusters"], "first_emptied_pores": [int(p) for p in c["emptied_pore"][:200]],
         "time_at_saturation_s": [float(np.interp(x, sat[::-1], t[::-1])) for x in reached],
         "rate_at_saturation": [float(np.interp(x, sat[::-1], e[::-1])) for x in reached]}
    if "meniscus_temperature_min_K" in c.dtype.names:
        q["meniscus_temperature_min_K"] = [float(np.interp(x, sat[::-1], c["meniscus_temperature_min_K"][::-1]))
                                           for x in reached]
    return q


def dry_run(exe, case, work, out="dry"):
    args = [exe, "dry", FIXTURES / case["fixture"], "--out", work / out, "--quiet", *config_args(case, work)]
    if "max_jumps" in case:
        args += ["--max-jumps", case["max_jumps"]]
    run(args)
    return work / out


def forces_quantities(snapshots, ids=None):
    """Capillary forces after FORCE_STEP jumps: the 20 largest at generation (their ids are
    frozen with them, so a near tie in the ranking cannot change what is compared)."""
    with h5py.File(snapshots) as f:
        g = f[f"step_{FORCE_STEP:06d}"]
        pid, force = g["particle.id"][:], g["particle.capillary_force"][:]
    if ids is None:
        ids = pid[np.argsort(-np.linalg.norm(force, axis=1), kind="stable")[:20]]
    row = {int(i): k for k, i in enumerate(pid)}
    return {"force_particle_ids": [int(i) for i in ids], "capillary_force_N": force[[row[int(i)] for i in ids]].tolist()}


def couple_quantities(out):
    c = np.genfromtxt(out / "coupling.csv", delimiter=",", names=True)
    q = {"events": int(len(c)), "event_time_s": c["time_s"].tolist(), "event_saturation": c["saturation"].tolist(),
         "event_max_force_N": c["max_force_N"].tolist(), "event_volumetric_strain": c["volumetric_strain"].tolist()}
    s = json.loads((out / "summary.json").read_text())
    if s["options"]["coupling"] == "two-way":
        q["n_rebuilds"] = s["network_rebuilds"]
    return q


def compute(exe, case, work):
    """Runs the case with executable `exe` in folder `work`: {quantity: value}."""
    kind = case["kind"]
    if kind == "network":
        run([exe, "network", FIXTURES / case["fixture"], "--out", work / "net.h5", *config_args(case, work)])
        return network_quantities(work / "net.h5")
    if kind == "dry":
        return drying_quantities(dry_run(exe, case, work))
    if kind == "forces":
        run([exe, "dry", FIXTURES / case["fixture"], "--out", work / "f", "--quiet", "--forces",
             "--snapshot-every", FORCE_STEP, "--max-jumps", FORCE_STEP])
        frozen = case.get("frozen", {}).get("values", {})
        return forces_quantities(work / "f" / "snapshots.h5", frozen.get("force_particle_ids"))
    if kind == "couple":
        run([exe, *COUPLE_PACK, "--out", work / "pack"])
        run([exe, "couple", "--in", SCRIPT, *config_args(case, work), "--out", work / "couple", "--var", "pack",
             work / "pack", "--quiet"])
        return couple_quantities(work / "couple")
    raise ValueError(f"{CASES / case['name']}.toml: kind = {kind!r}; expected network, dry, forces or couple")


def tolerance(case, q):
    return tuple(case.get("tolerance", {}).get(q, TOLERANCE[q]))


def compare(name, got):
    """The quantities of `got` that differ from the frozen case `name` beyond their
    tolerance, as readable lines (empty: all agree)."""
    case = load(name)
    frozen = case["frozen"]["values"]
    bad = []
    if sorted(frozen) != sorted(got):
        bad.append(f"quantities {sorted(got)} differ from the frozen {sorted(frozen)}")
    for q in sorted(set(frozen) & set(got)):
        want, have = np.asarray(frozen[q], dtype=float), np.asarray(got[q], dtype=float)
        kind = case["frozen"]["tolerance"][q]  # the file's, reviewed with its values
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


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if np.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    return str(int(v))


def commit():
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return rev + ("+changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write(name, got):
    """Rewrites the case's [frozen] table (the definition above it stays as written)."""
    case = load(name)
    path = CASES / f"{name}.toml"
    text = path.read_text()
    head = text.split("\n[frozen]")[0].rstrip("\n")
    lines = [head, "", "[frozen]  # written by tests/reference/reference.py: review the diff, do not edit",
             f"commit = {toml_value(commit())}",
             f"date = {toml_value(datetime.date.today().isoformat())}",
             f"host = {toml_value(platform.node())}", "", "[frozen.values]"]
    lines += [f"{q} = {toml_value(v)}" for q, v in sorted(got.items())]
    lines += ["", "[frozen.tolerance]"]
    lines += [f"{q} = {toml_value(list(tolerance(case, q)))}" for q in sorted(got)]
    new = "\n".join(lines) + "\n"
    tomllib.loads(new)  # well-formed before it replaces anything
    tmp = path.with_suffix(".toml.tmp")
    tmp.write_text(new)
    tmp.replace(path)


def same_csv(old_exe, new_exe):
    """Every dry case run with both executables: the names of those whose drying.csv differ."""
    differ = []
    for name in names():
        case = load(name)
        if case["kind"] != "dry":
            continue
        with tempfile.TemporaryDirectory() as work:
            work = Path(work)
            a = dry_run(old_exe, case, work, "old") / "drying.csv"
            b = dry_run(new_exe, case, work, "new") / "drying.csv"
            same = filecmp.cmp(a, b, shallow=False)
        print(f"{name}: drying.csv {'byte-identical' if same else 'DIFFERS'}", flush=True)
        if not same:
            differ.append(name)
    return differ


def main(argv):
    if argv[:1] == ["--same-csv"]:
        sys.exit(1 if same_csv(Path(argv[1]), Path(argv[2])) else 0)
    exe = ROOT / "build" / "poredry"
    for name in argv or names():
        case = load(name)
        with tempfile.TemporaryDirectory() as work:
            got = compute(exe, case, Path(work))
        if "frozen" in case:
            changes = compare(name, got)
            print(f"{name}: " + ("unchanged" if not changes else "CHANGED:\n  " + "\n  ".join(changes)), flush=True)
        else:
            print(f"{name}: new", flush=True)
        write(name, got)


if __name__ == "__main__":
    main(sys.argv[1:])
