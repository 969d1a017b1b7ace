"""A short fuzz run (fixed seed, bounded time): random bytes and random mutations of a good
dump, config and network through the CLI. Every case must end by itself (a hang fails by the
timeout), with exit 0 or 2 (never a signal, never an internal error), and a run that exits 0
must have written only finite numbers."""
import json
import random
import shutil

import h5py
import numpy as np
import pytest

from conftest import ROOT, run

SEED = 20261216
FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"
EXTREMES = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "5e-324", "1e-300", "99999999999999999999",
            "-0", "1e20", "abc", "", "0x10", "3.5"]


def mutate_text(rng, text):
    lines = text.splitlines()
    for _ in range(rng.randint(1, 4)):
        k = rng.randrange(len(lines))
        op = rng.randrange(6)
        if op == 0:  # a field replaced by an extreme value
            f = lines[k].split()
            if f:
                f[rng.randrange(len(f))] = rng.choice(EXTREMES)
                lines[k] = " ".join(f)
        elif op == 1:
            del lines[k]
        elif op == 2:
            lines.insert(k, lines[rng.randrange(len(lines))])
        elif op == 3:  # a line cut short
            lines[k] = lines[k][: rng.randrange(len(lines[k]) + 1)]
        elif op == 4:  # random bytes in a line
            lines[k] = "".join(chr(rng.randrange(1, 256)) for _ in range(rng.randrange(1, 30)))
        else:  # the file cut here
            lines = lines[:k]
            break
    return "\n".join(lines) + ("\n" if rng.random() < 0.8 else "")


def check(p, out_files):
    assert p.returncode in (0, 2), (p.returncode, p.stderr[-2000:])
    assert "internal error" not in p.stderr and "HDF5-DIAG" not in p.stderr, p.stderr[-2000:]
    if p.returncode == 0:
        for f in out_files:
            if f.suffix == ".h5" and f.exists():
                with h5py.File(f) as h:
                    for k in h:
                        if isinstance(h[k], h5py.Dataset) and h[k].dtype.kind == "f":
                            v = h[k][()]
                            ok = np.isfinite(v) | (np.isposinf(v) & ("entry_pressure" in k))  # closed: +inf
                            assert ok.all(), (f, k)
            if f.suffix == ".json" and f.exists():
                text = f.read_text()
                assert "NaN" not in text and "Infinity" not in text and "null" not in text.replace(
                    '"resumed": null', ""), (f, text[:500])


def test_fuzz_dumps(tmp_path):
    rng = random.Random(SEED)
    good = FIXTURE.read_text()
    for i in range(50):
        f = tmp_path / f"case{i}.dump"
        if i % 10 == 0:
            f.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 4000))))
        else:
            f.write_text(mutate_text(rng, good), errors="surrogateescape")
        out = tmp_path / f"net{i}.h5"
        p = run(["network", f, "--out", out], check=False, timeout=60)
        check(p, [out])
        out.unlink(missing_ok=True)


def test_fuzz_configs(tmp_path):
    rng = random.Random(SEED + 1)
    keys = [l for l in run(["config", "--defaults"]).stdout.splitlines() if "=" in l and not l.startswith("#")]
    tables = {}
    current = None
    for l in run(["config", "--defaults"]).stdout.splitlines():
        if l.startswith("["):
            current = l
        elif "=" in l and not l.startswith("#"):
            tables.setdefault(current, []).append(l.split("=")[0].strip())
    values = EXTREMES[:12] + ['"grid"', '"x"', "true", "[1, 2]", "{a = 1}", "1_000", "2.0", "4294967296"]
    for i in range(100):
        f = tmp_path / f"c{i}.toml"
        if i % 15 == 0:
            f.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
        else:
            parts = []
            for _ in range(rng.randint(1, 4)):
                t = rng.choice(list(tables))
                parts.append(f"{t}\n{rng.choice(tables[t])} = {rng.choice(values)}\n")
            f.write_text("".join(parts))
        p = run(["config", "--check", f], check=False, timeout=30)
        check(p, [])
    assert keys


def test_fuzz_networks(tmp_path):
    rng = np.random.default_rng(SEED + 2)
    good = tmp_path / "good.h5"
    run(["network", FIXTURE, "--out", good])
    with h5py.File(good) as h:
        names = [k for k in h if isinstance(h[k], h5py.Dataset)]
    bad_values = [np.nan, np.inf, -np.inf, -1.0, 0.0, 1e308, 5e-324, 2.0 ** 63, -(2.0 ** 63)]
    for i in range(25):
        f = tmp_path / f"n{i}.h5"
        shutil.copy(good, f)
        with h5py.File(f, "r+") as h:
            for _ in range(int(rng.integers(1, 4))):
                k = names[int(rng.integers(len(names)))]
                d = h[k][()]
                op = int(rng.integers(4))
                if op == 0 and d.size:  # one value replaced by an extreme
                    flat = d.reshape(-1).astype(float if d.dtype.kind == "f" else d.dtype)
                    j = int(rng.integers(flat.size))
                    v = bad_values[int(rng.integers(len(bad_values)))]
                    flat[j] = v if d.dtype.kind == "f" else (int(np.clip(v, -2 ** 62, 2 ** 62)) if np.isfinite(v) else 7)
                    d = flat.reshape(d.shape)
                elif op == 1:  # another type
                    d = d.astype(rng.choice([np.int8, np.float32, np.int64, np.uint16]))
                elif op == 2:  # rows dropped or repeated
                    d = d[: max(0, len(d) - int(rng.integers(1, 5)))] if rng.random() < 0.5 else np.concatenate([d, d[:3]])
                else:  # shuffled
                    d = d[rng.permutation(len(d))]
                del h[k]
                h[k] = d
        out = tmp_path / f"o{i}"
        p = run(["dry", "--network", f, "--out", out, "--max-jumps", 30, "--quiet"], check=False, timeout=60)
        check(p, [out / "summary.json"])
        if p.returncode == 0:
            s = json.loads((out / "summary.json").read_text())
            assert np.isfinite(s["total_drying_time_s"]) and np.isfinite(s["mass_balance_error"]), s


def test_fuzz_checkpoints(tmp_path):
    """Mutated datasets and attributes of a dry checkpoint, resumed: refused (2) or resumed
    (0), never a crash, a hang or an internal error."""
    rng = np.random.default_rng(SEED + 3)
    net = tmp_path / "net.h5"
    run(["network", FIXTURE, "--out", net])
    base = tmp_path / "base"
    run(["dry", "--network", net, "--out", base, "--max-jumps", 300, "--checkpoint-every", 100, "--quiet"])
    with h5py.File(base / "checkpoint.h5") as h:
        datasets = [k for k in h if isinstance(h[k], h5py.Dataset)]
        attrs = [k for k in h.attrs if np.asarray(h.attrs[k]).dtype.kind in "fiu"]
    bad_values = [np.nan, np.inf, -np.inf, -1.0, 0.0, 1e308, 5e-324, 2.0 ** 63, 1e-300]
    for i in range(30):
        out = tmp_path / f"r{i}"
        shutil.copytree(base, out)
        with h5py.File(out / "checkpoint.h5", "r+") as h:
            for _ in range(int(rng.integers(1, 3))):
                if rng.random() < 0.5:
                    k = attrs[int(rng.integers(len(attrs)))]
                    h.attrs[k] = bad_values[int(rng.integers(len(bad_values)))]
                else:
                    k = datasets[int(rng.integers(len(datasets)))]
                    d = h[k][()]
                    if rng.random() < 0.5 and d.size:
                        flat = d.reshape(-1).astype(float)
                        flat[int(rng.integers(flat.size))] = bad_values[int(rng.integers(len(bad_values)))]
                        d = flat.reshape(d.shape) if d.dtype.kind == "f" else np.nan_to_num(flat).clip(-2 ** 62, 2 ** 62).astype(np.int64).reshape(d.shape)
                    else:
                        d = d[: max(0, len(d) - int(rng.integers(1, 5)))]
                    del h[k]
                    h[k] = d
        p = run(["dry", "--network", net, "--out", out, "--resume", "--max-jumps", 400, "--quiet"], check=False,
                timeout=60)
        check(p, [out / "summary.json"])


def test_fuzz_study_files(tmp_path):
    """Mutated study files: read_study returns the scenes or raises StudyError naming the
    file, never another exception (a traceback, or rank 1 waiting for rank 0 forever)."""
    import poredry.study as study

    rng = random.Random(SEED + 4)
    good = (f'[study]\nout = "{tmp_path / "o"}"\nparticles = 120\nseed = 5\nreplicates = 2\n'
            '[[scene]]\nname = "poly"\npreset = "poly"\n'
            f'[[scene]]\nname = "fixture"\ndump = "{FIXTURE}"\n')
    study_values = ['"x"', "-1", "0", "1e400", "nan", "true", "[1, 2]", "{a = 1}", '"../x"', '"/tmp/y"', '"a/r1"',
                    '"."', "3.5", '""']
    for i in range(60):
        f = tmp_path / f"s{i}.toml"
        if i % 12 == 0:
            f.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
        elif i % 3 == 0:
            lines = good.splitlines()
            k = rng.randrange(len(lines))
            if "=" in lines[k]:
                lines[k] = lines[k].split("=")[0] + "= " + rng.choice(study_values)
            f.write_text("\n".join(lines) + "\n")
        else:
            f.write_text(mutate_text(rng, good), errors="surrogateescape")
        try:
            study.read_study(f)
        except study.StudyError as e:
            assert str(e).startswith(str(f)), e  # every refusal names the file (and its line or key)
