"""Ensemble studies: pack and dry a set of scenes, spread over MPI ranks, one table at the end.

    mpirun -np N python -m poredry.study [STUDY.toml] [--out DIR] [--bin PATH]

Without STUDY.toml the default study runs: the paper's four aggregates mono, bi30, bi70 and
poly at the same particle count and box (2,000 particles, r_v = 107.7 um, solid fraction
0.62), each packed by LIGGGHTS, turned into a pore network and dried with the default
config. A study file looks like

    [study]
    out = "runs/study"        # results: OUT/NAME/{pack,network.h5,dry}, OUT/study.csv, OUT/figures
    particles = 2000          # defaults for every scene
    seed = 1
    replicates = 3            # packings per preset scene, seeds seed, seed + 1, ...
    config = "dry.toml"       # drying config for every scene (relative to the study file)

    [[scene]]
    name = "mono"
    preset = "mono"           # or dump = "packing.dump" to dry an existing packing

A scene with replicates = N > 1 runs N packings (OUT/NAME/r1 .. rN, seeds seed + k); the
table has a row per packing, and OUT/ensemble.csv one row per scene with the mean and the
95 % confidence interval of the mean (Student's t, N - 1 degrees of freedom) of the drying
time, the plateau rate, the end of the semi-constant period, the surface drop and the peak
clusters; OUT/figures/ensemble.png shows them as error bars.

Scheduling is dynamic: a rank that is free takes the next scene. Rank 0 hands out the scenes
and, between its requests, works on scenes itself, so N ranks run N scenes at a time. Each
scene runs the `poredry` executable (serially) as a child process. A scene that fails is
recorded with its error and does not stop the others; rank 0 writes OUT/study.csv (one row
per scene) and the comparison plots in OUT/figures.
"""
import argparse
import concurrent.futures
import csv
import difflib
import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from . import PoredryFileError, load_network, load_run, plateau_rate, regular_file, semi_constant_rate_end, surface_drop

ROOT = Path(__file__).resolve().parents[2]
STUDY_KEYS = {"out", "particles", "seed", "radius_m", "solid_fraction", "config", "name", "replicates"}
SCENE_KEYS = {"name", "preset", "dump", "particles", "seed", "radius_m", "solid_fraction", "config", "replicates"}
DEFAULT_BIN = os.environ.get("POREDRY_BIN", str(ROOT / "build" / "poredry"))
COLUMNS = ["scene", "group", "replicate", "status", "preset", "particles", "seed", "porosity", "n_pores", "n_throats",
           "surface_pores", "total_drying_time_s", "plateau_rate_normalised", "saturation_end_of_semi_constant_rate",
           "saturation_surface_drop", "initial_rate_normalised", "n_jumps", "peak_clusters", "final_saturation",
           "mass_balance_error", "pack_wall_s", "network_wall_s", "dry_wall_s", "rank", "error"]
# what the ensemble table averages over the replicates of a scene
ENSEMBLE = ["total_drying_time_s", "plateau_rate_normalised", "saturation_end_of_semi_constant_rate",
            "saturation_surface_drop", "peak_clusters"]


class StudyError(Exception):
    """A study file that cannot be run; the message names the file and key."""


def presets(bin=DEFAULT_BIN):
    """The preset names `poredry pack` knows (its --presets list: the C++ table is the one source)."""
    try:
        out = subprocess.run([str(bin), "pack", "--presets"], capture_output=True, text=True, check=True,
                             env=_child_env()).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise StudyError(f"{bin}: cannot list the presets ({e}); build it: bash scripts/setup.sh, or pass --bin") from None
    return tuple(line.split()[0] for line in out.splitlines() if line.strip())


def default_study(preset_names):
    """The paper's four aggregates at 2,000 particles each, three packings each (seeds 1-3)."""
    return {"study": {"out": "runs/study", "particles": 2000, "seed": 1, "replicates": 3},
            "scene": [{"name": p, "preset": p} for p in preset_names]}


def _check_keys(table, allowed, where):
    for key in table:
        if key not in allowed:
            hint = difflib.get_close_matches(key, sorted(allowed), n=1)
            raise StudyError(f"{where}: unknown key '{key}'" + (f"; did you mean '{hint[0]}'?" if hint else
                             f"; allowed keys: {', '.join(sorted(allowed))}"))


def read_study(path=None, bin=DEFAULT_BIN):
    """Reads and validates a study file (TOML); returns (study options, list of scenes).

    Every scene gets the [study] values it does not set itself; paths (config, dump) are
    resolved relative to the study file; presets are checked against those of `bin`.
    Raises StudyError naming the file and key.
    """
    known = presets(bin)
    if path is None:
        doc, base, where = default_study(known), Path.cwd(), "default study"
    else:
        path = Path(path)
        try:
            text = regular_file(path, "study file").read_text(encoding="utf-8")
            doc = tomllib.loads(text)
        except PoredryFileError as e:
            raise StudyError(str(e)) from None
        except UnicodeDecodeError as e:
            raise StudyError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
        except tomllib.TOMLDecodeError as e:
            raise StudyError(f"{path}: not valid TOML: {e}") from None
        base, where = path.parent, str(path)
    # the line of each table, for the messages (tomllib gives none)
    lines = text.splitlines() if path is not None else []
    headers = [i + 1 for i, l in enumerate(lines) if l.strip().startswith("[[scene]]")]
    study_line = next((i + 1 for i, l in enumerate(lines) if l.strip().startswith("[study]")), None)
    _check_keys(doc, {"study", "scene"}, where)
    if not isinstance(doc.get("study", {}), dict):
        raise StudyError(f"{where}: 'study' must be a table ([study]), got {type(doc['study']).__name__}")
    if not isinstance(doc.get("scene", []), list) or not all(isinstance(t, dict) for t in doc.get("scene", [])):
        raise StudyError(f"{where}: 'scene' must be an array of tables ([[scene]])")
    study = dict(doc.get("study", {}))
    _check_keys(study, STUDY_KEYS, f"{where}:{study_line} [study]" if study_line else f"{where} [study]")
    scenes = doc.get("scene", [])
    if not scenes:
        raise StudyError(f"{where}: no [[scene]] tables; add at least one with a name and a preset or dump")
    names = set()
    out = []
    for k, sc in enumerate(scenes):
        w = f"{where}:{headers[k]} [[scene]] #{k + 1}" if k < len(headers) else f"{where} [[scene]] #{k + 1}"
        _check_keys(sc, SCENE_KEYS, w)
        s = {key: study[key] for key in ("particles", "seed", "radius_m", "solid_fraction", "config", "replicates")
             if key in study}
        s.update(sc)
        if "name" not in s:
            raise StudyError(f"{w}: missing key 'name'")
        # a name is a folder of the study's out: one plain component, never a path that leads
        # outside it or into another scene's folder (replicates get NAME/rK)
        if not isinstance(s["name"], str) or not s["name"] or s["name"] in (".", "..") or \
                any(c in s["name"] for c in "/\\\0") or s["name"] != s["name"].strip():
            raise StudyError(f"{w}: name {s['name']!r}: must be a non-empty string without '/', '\\' or "
                             "surrounding spaces, and not '.' or '..' (it names the scene's folder in the study's out)")
        if s["name"] in names:
            raise StudyError(f"{w}: scene name '{s['name']}' used twice")
        names.add(s["name"])
        if ("preset" in s) == ("dump" in s):
            raise StudyError(f"{w} ('{s['name']}'): give exactly one of 'preset' (pack a new aggregate) or 'dump'")
        if "preset" in s and s["preset"] not in known:
            hint = difflib.get_close_matches(str(s["preset"]), known, n=1)
            raise StudyError(f"{w}: unknown preset '{s['preset']}'" + (f"; did you mean '{hint[0]}'?" if hint else
                             f"; presets: {', '.join(known)}"))
        for key in ("particles", "seed", "replicates"):
            if key in s and (not isinstance(s[key], int) or isinstance(s[key], bool) or s[key] < (0 if key == "seed" else 1)):
                raise StudyError(f"{w}: '{key}' must be a {'non-negative' if key == 'seed' else 'positive'} integer, got {s[key]!r}")
        if "radius_m" in s and (isinstance(s["radius_m"], bool) or not isinstance(s["radius_m"], (int, float))
                                or not 0 < s["radius_m"] < float("inf")):
            raise StudyError(f"{w}: 'radius_m' must be a positive length in metres, got {s['radius_m']!r}")
        if "solid_fraction" in s and (isinstance(s["solid_fraction"], bool)
                                      or not isinstance(s["solid_fraction"], (int, float))
                                      or not 0 < s["solid_fraction"] < 1):
            raise StudyError(f"{w}: 'solid_fraction' must be a number in (0, 1), got {s['solid_fraction']!r}")
        if "preset" in s and s.get("particles", 50) < 50 and not isinstance(s.get("particles"), bool):
            raise StudyError(f"{w}: 'particles' = {s['particles']}: poredry pack needs at least 50 (fewer leave a box "
                             "a few of its largest grains across)")
        replicates = s.pop("replicates", 1)
        if "dump" in s and replicates > 1 and "replicates" in sc:
            raise StudyError(f"{w} ('{s['name']}'): replicates = {replicates} needs a preset: a dump is one packing")
        if "dump" in s:
            replicates = 1  # a [study] default does not apply to a given packing
        for key in ("config", "dump"):
            if key in s:
                if not isinstance(s[key], str):
                    raise StudyError(f"{w}: '{key}' must be a file name, got {s[key]!r}")
                p = (base / s[key]).resolve()
                if not p.exists():
                    raise StudyError(f"{w}: {key} file '{s[key]}' not found (looked for {p})")
                try:
                    regular_file(p, f"{key} file")
                except PoredryFileError as e:
                    raise StudyError(f"{w}: {e}") from None
                s[key] = str(p)
        if replicates == 1:
            out.append(s | {"group": s["name"], "replicate": 1})
        else:  # seeds derived from the scene's: seed, seed + 1, ... (the pack default is 1)
            seed0 = s.get("seed", 1)
            out += [s | {"name": f"{s['name']}/r{k + 1}", "group": s["name"], "replicate": k + 1, "seed": seed0 + k}
                    for k in range(replicates)]
    study.setdefault("out", "runs/study")
    return study, out


def _child_env():
    # the child is a serial MPI program of its own: without the launcher's variables it would
    # try to join this rank's MPI job
    drop = ("OMPI_", "PMIX_", "PRTE_", "OPAL_", "HYDRA_", "PMI_")
    return {k: v for k, v in os.environ.items() if not k.startswith(drop)}


def _run(cmd, log):
    t = time.perf_counter()
    with open(log, "a") as f:
        f.write("$ " + " ".join(map(str, cmd)) + "\n")
        f.flush()
        proc = subprocess.run(list(map(str, cmd)), stdout=f, stderr=subprocess.STDOUT, env=_child_env())
    if proc.returncode != 0:
        lines = [l for l in Path(log).read_text().splitlines() if l.strip()]
        raise RuntimeError(f"{Path(cmd[0]).name} {cmd[1]} exited with {proc.returncode}: {lines[-1] if lines else ''}")
    return time.perf_counter() - t


def run_scene(scene, out, exe):
    """Packs (unless the scene gives a dump), builds the network and dries one scene into
    OUT/NAME; returns its row of the study table (status "ok" or "failed" with the error)."""
    d = Path(out) / scene["name"]
    d.mkdir(parents=True, exist_ok=True)
    log = d / "study.log"
    log.write_text("")
    row = {"scene": scene["name"], "group": scene.get("group", scene["name"]), "replicate": scene.get("replicate", 1),
           "preset": scene.get("preset", ""), "particles": scene.get("particles", ""),
           "seed": scene.get("seed", "") if "preset" in scene else "",  # a dump's seed is not ours to tell
           "status": "failed", "error": ""}
    try:
        if "preset" in scene:
            cmd = [exe, "pack", "--preset", scene["preset"], "--out", d / "pack", "--quiet"]
            for key, opt in (("particles", "--particles"), ("seed", "--seed"), ("radius_m", "--radius"),
                             ("solid_fraction", "--solid-fraction")):
                if key in scene:
                    cmd += [opt, scene[key]]
            row["pack_wall_s"] = _run(cmd, log)
            dump = d / "pack" / "packing.dump"
        else:
            dump = scene["dump"]
        # the network and the drying read the same config: its entry-radius method and surface
        # tension are the network's (a network file refuses a config that says otherwise)
        config = ["--config", scene["config"]] if "config" in scene else []
        row["network_wall_s"] = _run([exe, "network", dump, "--out", d / "network.h5", *config], log)
        row["dry_wall_s"] = _run([exe, "dry", "--network", d / "network.h5", "--out", d / "dry", "--quiet", *config],
                                 log)
        row.update(scene_figures(d))
        row["status"] = "ok"
    except Exception as e:  # a failed scene is a row of the table, not the end of the study
        row["error"] = str(e)
    return row


def scene_figures(d):
    """The table columns of a finished scene folder (network.h5 and dry/)."""
    net = load_network(d / "network.h5")
    run = load_run(d / "dry")
    s, a = run["summary"], net["attrs"]
    c = run["curve"]
    return {"porosity": a["void_volume"] / a["hull_volume"], "n_pores": s["n_pores"],
            "n_throats": int(net["throat.conns"].shape[0]), "surface_pores": int(np.sum(net["pore.surface"])),
            "total_drying_time_s": s["total_drying_time_s"],
            "plateau_rate_normalised": plateau_rate(c),
            "saturation_end_of_semi_constant_rate": semi_constant_rate_end(c),
            "saturation_surface_drop": surface_drop(c),
            "initial_rate_normalised": float(c["normalised_rate"][0]), "n_jumps": s["n_jumps"],
            "peak_clusters": s["peak_clusters"], "final_saturation": s["final_saturation"],
            "mass_balance_error": s["mass_balance_error"]}


def write_table(rows, path):
    """Writes the study table (one row per scene, COLUMNS) atomically."""
    path = Path(path)
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})
    os.replace(tmp, path)


def ensemble_rows(rows):
    """One row per scene group: replicates that finished, and for each ENSEMBLE quantity its
    mean and the half-width of the 95 % confidence interval of the mean (Student's t with
    n - 1 degrees of freedom; empty for a single packing)."""
    from scipy import stats

    groups = list(dict.fromkeys(r["group"] for r in rows))
    out = []
    for g in groups:
        ok = [r for r in rows if r["group"] == g and r["status"] == "ok"]
        row = {"scene": g, "replicates": len([r for r in rows if r["group"] == g]), "finished": len(ok)}
        for q in ENSEMBLE:
            x = np.array([float(r[q]) for r in ok])
            row[f"{q}_mean"] = float(x.mean()) if x.size else ""
            row[f"{q}_ci95"] = (float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
                                if x.size > 1 else "")
        out.append(row)
    return out


def write_ensemble(rows, path):
    path = Path(path)
    keys = ["scene", "replicates", "finished"] + [f"{q}_{k}" for q in ENSEMBLE for k in ("mean", "ci95")]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


ENSEMBLE_TITLES = {"total_drying_time_s": "total drying time [s]",
                   "plateau_rate_normalised": "plateau rate E/E0 (S = 0.5-0.9)",
                   "saturation_end_of_semi_constant_rate": "S at the end of the semi-constant rate",
                   "saturation_surface_drop": "S at the surface drop",
                   "peak_clusters": "peak number of liquid clusters"}


def ensemble_plot(out, ens):
    """Mean +- 95 % CI per scene of every ENSEMBLE quantity: the comparison of aggregates
    with its uncertainty. With two packings Student's t is 12.7: the interval is wide and
    itself uncertain, and the title says so."""
    from . import plot

    shown = [r for r in ens if r["finished"]]
    if not shown:
        return
    fig, axes = plot.plt.subplots(1, len(ENSEMBLE), figsize=(4 * len(ENSEMBLE), 3.6))
    labels = [r["scene"] for r in shown]
    for ax, q in zip(axes, ENSEMBLE):
        title = ENSEMBLE_TITLES[q]
        mean = [r[f"{q}_mean"] for r in shown]
        ci = [r[f"{q}_ci95"] if r[f"{q}_ci95"] != "" else 0.0 for r in shown]
        ax.errorbar(range(len(shown)), mean, yerr=ci, fmt="o", capsize=4)
        ax.set_xticks(range(len(shown)), labels)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    n = ", ".join(f"{r['scene']} {r['finished']}" for r in shown)
    few = min(r["finished"] for r in shown)
    caution = ("; no interval from one packing" if few == 1 else
               "; from 2 packings the interval is wide and rough (t = 12.7): use 3 or more" if few == 2 else "")
    fig.suptitle(f"mean and 95 % confidence interval over the packings ({n}){caution}", fontsize=10)
    fig.tight_layout()
    fig_dir = Path(out) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    plot.save(fig, fig_dir, "ensemble")


def comparison_plots(out, rows):
    """Fig. 4 overlay (drying curves, clusters) of the scenes that finished."""
    from . import plot

    runs = [load_run(Path(out) / r["scene"] / "dry") for r in rows if r["status"] == "ok"]
    if not runs:
        return
    for run, r in zip(runs, [r for r in rows if r["status"] == "ok"]):
        run["path"] = Path(r["scene"])  # legend by scene name
    fig_dir = Path(out) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    plot.save(plot.drying_curves(runs), fig_dir, "drying_curves")
    plot.save(plot.clusters(runs), fig_dir, "clusters")


WORK, RESULT = 1, 2


def schedule(comm, scenes, out, exe, log=print):
    """Dynamic scheduling: rank 0 answers requests for work and, while it waits, runs scenes
    itself in a helper thread (only the main thread calls MPI). Returns the rows on rank 0
    (in scene order), None elsewhere."""
    from mpi4py import MPI

    rank, size = comm.Get_rank(), comm.Get_size()
    if rank != 0:
        result = None
        while True:
            comm.send(result, dest=0, tag=RESULT)
            k = comm.recv(source=0, tag=WORK)
            if k is None:
                return None
            result = (k, run_scene(scenes[k], out, exe) | {"rank": rank})
    pending = list(range(len(scenes)))
    rows = [None] * len(scenes)
    workers = size - 1
    t0 = time.perf_counter()

    def done(k, row):
        rows[k] = row
        n = sum(r is not None for r in rows)
        msg = row["error"] if row["status"] != "ok" else f"drying time {row['total_drying_time_s']:.4g} s"
        elapsed = time.perf_counter() - t0
        left = elapsed * (len(scenes) - n) / n
        log(f"[study] {n}/{len(scenes)} scene '{row['scene']}' {row['status']} on rank {row['rank']} "
            f"({msg}), elapsed {elapsed:.0f} s, about {left:.0f} s left")

    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        own = None
        status = MPI.Status()
        while workers > 0 or own is not None or pending:
            while comm.Iprobe(source=MPI.ANY_SOURCE, tag=RESULT, status=status):
                src = status.Get_source()
                result = comm.recv(source=src, tag=RESULT)
                if result is not None:
                    done(*result)
                if pending:
                    comm.send(pending.pop(0), dest=src, tag=WORK)
                else:
                    comm.send(None, dest=src, tag=WORK)
                    workers -= 1
            if own is not None and own[1].done():
                done(own[0], own[1].result() | {"rank": 0})
                own = None
            if own is None and pending:
                k = pending.pop(0)
                own = (k, pool.submit(run_scene, scenes[k], out, exe))
            time.sleep(0.05)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?", help="study file (TOML); default: the paper's four aggregates")
    ap.add_argument("--out", help="output folder (overrides [study] out)")
    ap.add_argument("--bin", default=DEFAULT_BIN,
                    help="the poredry executable")
    args = ap.parse_args(argv)
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    error = None
    study = scenes = None
    if rank == 0:
        try:
            if not Path(args.bin).exists():
                raise StudyError(f"{args.bin}: no poredry executable (build it: bash scripts/setup.sh, or pass --bin)")
            study, scenes = read_study(args.study, args.bin)
            out_dir = Path(args.out or study["out"])
            if out_dir.exists() and not out_dir.is_dir():
                raise StudyError(f"--out {out_dir}: is a file; the study writes a folder of scene folders there")
        except StudyError as e:
            error = str(e)
        except Exception as e:  # whatever it is, rank 1 must hear of it, not wait in bcast
            error = f"{args.study or 'default study'}: {type(e).__name__}: {e}"
    error = comm.bcast(error, root=0)
    if error:
        if rank == 0:
            print(f"[study] error: {error}", file=sys.stderr)
        return 2
    study, scenes = comm.bcast((study, scenes), root=0)
    out = Path(args.out or study["out"])
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        print(f"[study] {len(scenes)} scene(s) on {comm.Get_size()} rank(s) into {out}", flush=True)
    t0 = time.perf_counter()
    rows = schedule(comm, scenes, out, args.bin, log=lambda m: print(m, flush=True))
    if rank != 0:
        return 0
    write_table(rows, out / "study.csv")
    ens = ensemble_rows(rows)
    write_ensemble(ens, out / "ensemble.csv")
    comparison_plots(out, rows)
    ensemble_plot(out, ens)
    for r in ens:
        if r["finished"]:
            ci = lambda q, fmt: (f" +- {r[q + '_ci95']:{fmt}}" if r[q + "_ci95"] != "" else "")
            print(f"[study] {r['scene']}: {r['finished']} of {r['replicates']} packing(s): drying time "
                  f"{r['total_drying_time_s_mean']:.4g}{ci('total_drying_time_s', '.2g')} s, plateau E/E0 "
                  f"{r['plateau_rate_normalised_mean']:.3f}{ci('plateau_rate_normalised', '.2g')}, semi-constant "
                  f"period to S = {r['saturation_end_of_semi_constant_rate_mean']:.2f}"
                  f"{ci('saturation_end_of_semi_constant_rate', '.2g')} (95 % CI)")
            if r["finished"] == 2:
                print(f"[study]   {r['scene']}: two packings give a wide, rough interval (Student's t = 12.7); "
                      "use replicates = 3 or more to compare aggregates")
    failed = [r for r in rows if r["status"] != "ok"]
    wall = time.perf_counter() - t0
    (out / "study.json").write_text(json.dumps({"scenes": len(rows), "failed": len(failed), "ranks": comm.Get_size(),
                                                "wall_time_s": wall}, indent=2) + "\n")
    print(f"[study] {len(rows) - len(failed)} of {len(rows)} scene(s) done, {len(failed)} failed, "
          f"{wall:.0f} s on {comm.Get_size()} rank(s); tables {out / 'study.csv'} and {out / 'ensemble.csv'}, "
          f"figures {out / 'figures'}")
    for r in failed:
        print(f"[study] '{r['scene']}' failed: {r['error']}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
