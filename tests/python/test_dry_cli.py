"""`poredry dry` and `poredry config`: the output contract of docs/formats.md, config
errors from the command line, interruption."""
import csv
import json
import signal
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import BIN, ROOT, assert_figure, run
import reference

FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def dried(tmp_path_factory):
    out = tmp_path_factory.mktemp("dry")
    run(["network", FIXTURE, "--out", out / "net.h5"])
    run(["dry", "--network", out / "net.h5", "--out", out / "run", "--snapshot-every", 500, "--quiet"])
    return out


def test_drying_csv_and_summary(dried):
    r = rows(dried / "run" / "drying.csv")
    for col in ["step", "time_s", "saturation", "evaporation_rate_kg_s", "n_clusters", "emptied_pore"]:
        assert col in r[0]
    s = json.loads((dried / "run" / "summary.json").read_text())
    for key in ["total_drying_time_s", "n_pores", "n_jumps", "initial_liquid_mass_kg", "mass_balance_error",
                "wall_time_s", "options"]:
        assert key in s
    assert len(r) == s["n_jumps"]
    t = np.array([float(x["time_s"]) for x in r])
    sat = np.array([float(x["saturation"]) for x in r])
    rate = np.array([float(x["evaporation_rate_kg_s"]) for x in r])
    assert (np.diff(t) > 0).all() and (np.diff(sat) <= 0).all()
    assert t[-1] == pytest.approx(s["total_drying_time_s"], rel=1e-15)
    # the integral of the rate over time is the liquid that left, to round-off
    dt = np.diff(np.concatenate([[0.0], t]))
    evaporated = float(np.sum(rate * dt))
    m0 = s["initial_liquid_mass_kg"]
    assert evaporated + s["remaining_liquid_mass_kg"] == pytest.approx(m0, rel=1e-12)
    assert abs(s["mass_balance_error"]) < 1e-12
    with h5py.File(dried / "net.h5") as f:
        assert s["n_pores"] == f["pore.volume"].shape[0]
        assert m0 == pytest.approx(f["pore.volume"][:].sum() * 998.2, rel=1e-12)


def test_snapshots_hold_the_vapour_problem(dried):
    s = json.loads((dried / "run" / "summary.json").read_text())
    with h5py.File(dried / "run" / "snapshots.h5") as f:
        names = sorted(f)
        assert names[0] == "step_000000" and "step_000500" in names
        g = f["step_000500"]
        n = s["n_pores"]
        assert g["pore.liquid_volume"].shape == (n,) and g["pore.cluster"].shape == (n,)
        nodes = g["vapour.pv"].shape[0]
        assert nodes > n  # boundary-layer nodes after the pores
        conns = g["vapour.conns"][:]
        assert conns.shape[1] == 2 and conns.max() < nodes
        assert g["vapour.conductance"].shape == (conns.shape[0],)
        d = g["vapour.dirichlet"][:]
        assert d.dtype == bool
        pv = g["vapour.pv"][:]
        # wet pores sit at p_v* = 2338 Pa, the gas below it, the boundary layer towards 0
        wet = g["pore.liquid_volume"][:] > 0
        assert np.allclose(pv[:n][wet], s["options"]["vapour_pressure_Pa"], rtol=1e-12)
        assert (pv[n:] < s["options"]["vapour_pressure_Pa"]).all() and (pv[n:] > 0).all()
        assert (d[:n] == wet).all() and not d[n:].any()
        # the solved field balances: net flux into every gas pore is zero
        gas = np.where(~d)[0]
        u = np.log(101325.0 - pv)
        net = np.zeros(nodes)
        gcond = g["vapour.conductance"][:]
        np.add.at(net, conns[:, 0], gcond * (u[conns[:, 1]] - u[conns[:, 0]]))
        np.add.at(net, conns[:, 1], gcond * (u[conns[:, 0]] - u[conns[:, 1]]))
        pore_gas = gas[gas < n]
        scale = np.abs(gcond).max() * np.abs(u).max()
        assert np.abs(net[pore_gas]).max() < 1e-9 * scale


def resolve_snapshot(run_dir, step):
    """The largest difference, over p_v*, between a snapshot's saved vapour field and scipy's
    sparse solve of the problem the file states (conductances, bulk links, fixed values,
    transform)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    with h5py.File(run_dir / "snapshots.h5") as f:
        g = f[step]
        conns, gc = g["vapour.conns"][:], g["vapour.conductance"][:]
        gb, fixed, pv = g["vapour.bulk_conductance"][:], g["vapour.dirichlet"][:], g["vapour.pv"][:]
        P, pinf = float(g.attrs["vapour.pressure_Pa"]), float(g.attrs["vapour.bulk_pv"])
        assert g.attrs["vapour.u"].startswith("ln((P - p_v) / (P - p_v,inf))")
    pstar = json.loads((run_dir / "summary.json").read_text())["options"]["vapour_pressure_Pa"]
    n = pv.shape[0]
    assert gb.shape == (n,) and (gb >= 0).all() and gb.max() > 0 and pinf == 0.0
    u = np.log((P - pv) / (P - pinf))
    # the Laplacian of the links, plus the bulk links on the diagonal (the bulk air at u = 0)
    a = sp.coo_matrix((np.r_[-gc, -gc], (np.r_[conns[:, 0], conns[:, 1]], np.r_[conns[:, 1], conns[:, 0]])),
                      shape=(n, n)).tocsr()
    a = a + sp.diags(-np.asarray(a.sum(axis=1)).ravel() + gb)
    free = np.where(~fixed)[0]
    fix = np.where(fixed)[0]
    u_free = spla.spsolve(a[free][:, free].tocsc(), -a[free][:, fix] @ u[fix])
    pv_free = P - (P - pinf) * np.exp(u_free)
    return np.abs(pv_free - pv[free]).max() / pstar


@pytest.mark.parametrize("step", ["step_000000", "step_000500", "step_001500"])
def test_a_snapshot_is_re_solved_from_the_file_alone(dried, step):
    """docs/formats.md: the vapour problem in snapshots.h5 is complete. From the file's
    conductances, bulk links, fixed values and transform only, scipy's sparse solve gives the
    saved field to 1e-10 of p_v* (measured: 1e-10 Pa, 4e-14 of p_v*). The saved field is
    that of the saved state (after the step's Haines jump), solved for the snapshot; the run
    itself is the one without snapshots (its frozen reference, dry_mono500)."""
    assert resolve_snapshot(dried / "run", step) <= 1e-10
    bad = reference.compare("dry_mono500", reference.drying_quantities(dried / "run"))
    assert not bad, "\n".join(bad)


def test_a_throat_meniscus_snapshot_states_its_shorter_links(tmp_path):
    """With the meniscus in the throat a link's conductance depends on the states of its two
    ends; the snapshot writes each link as the saved state has it, so the file alone still
    re-solves to 1e-10 of p_v* (both grid and column layers)."""
    for model in ("grid", "column"):
        cfg = tmp_path / f"{model}.toml"
        cfg.write_text(f'[vapour]\nmeniscus = "throat"\n[boundary_layer]\nmodel = "{model}"\n')
        out = tmp_path / model
        run(["dry", FIXTURE, "--config", cfg, "--out", out, "--snapshot-every", 700, "--quiet"])
        s = json.loads((out / "summary.json").read_text())
        assert s["options"]["meniscus"] == "throat" and abs(s["mass_balance_error"]) < 1e-12
        for step in ("step_000700", "step_001400"):
            assert resolve_snapshot(out, step) <= 1e-10, (model, step)


def test_the_config_reference_is_the_parsers_key_table():
    """docs/config-keys.md is generated; it must be what the parser documents now, and every
    key of `config --defaults` must be in it."""
    md = run(["config", "--defaults", "--markdown"]).stdout
    assert (ROOT / "docs" / "config-keys.md").read_text() == md, \
        "regenerate: build/poredry config --defaults --markdown > docs/config-keys.md"
    toml_keys = [l.split(" = ")[0].lstrip("# ") for l in run(["config", "--defaults"]).stdout.splitlines()
                 if " = " in l and not l.startswith("# ") or l.startswith("# ") and l.endswith(" = ...")]
    assert len(toml_keys) > 30 and all(f"| `{k}` |" in md for k in toml_keys)


def test_config_defaults_and_errors(tmp_path):
    p = run(["config", "--defaults"])
    (tmp_path / "d.toml").write_text(p.stdout)
    assert "ok" in run(["config", "--check", tmp_path / "d.toml"]).stdout
    for key in ["temperature_K", "relative_humidity", "thickness_m", "diffusivity_m2_s", "mode", "jumps_per_solve"]:
        assert key in p.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[environment]\nrelative_humidty = 0.5\n")
    p = run(["dry", FIXTURE, "--config", bad, "--out", tmp_path / "o"], check=False)
    assert p.returncode == 2
    assert f"{bad}:2: [environment] relative_humidty: unknown key (did you mean 'relative_humidity'?)" in p.stderr
    bad.write_text("[environment]\ntemperature_K = 400.0\n")
    p = run(["dry", FIXTURE, "--config", bad, "--out", tmp_path / "o"], check=False)
    assert p.returncode == 2 and "water boils at" in p.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_keeps_the_results_so_far(tmp_path, sig):
    """Ctrl-C, and SIGTERM (what timeout and batch schedulers send), stop at the next jump with
    the curve, a checkpoint and the summary on disk; exit 128 + signal."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text('[solver]\nmode = "reference"\n')  # slow on purpose: time to interrupt
    proc = subprocess.Popen([str(BIN), "dry", str(FIXTURE), "--config", str(cfg), "--out", str(tmp_path / "o")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # once the curve has begun (the network is built: drying is under way), not after a fixed
    # time that a busy machine might not give it
    deadline = time.monotonic() + 120
    while not (tmp_path / "o" / "drying.csv.tmp").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, out + err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["stop_reason"] == "interrupted"
    r = rows(tmp_path / "o" / "drying.csv")
    assert 0 < len(r) == s["n_jumps"] < s["n_pores"]
    assert not list((tmp_path / "o").glob("*.tmp"))
    # Ctrl-C leaves a checkpoint: --resume needs the same config, then runs to the end
    p = run(["dry", FIXTURE, "--out", tmp_path / "o", "--resume", "--quiet"], check=False)
    assert p.returncode == 2 and 'the run used solver_mode = "reference", this config has "exact"' in p.stderr
    # (a few hundred jumps more: reference mode to the end would take half a minute)
    stop = s["n_jumps"] + 300
    run(["dry", FIXTURE, "--config", cfg, "--out", tmp_path / "o", "--resume", "--max-jumps", stop, "--quiet"])
    full = tmp_path / "full"
    run(["dry", FIXTURE, "--out", full, "--max-jumps", stop, "--quiet"])  # exact: the same sequence as reference
    a, b = rows(tmp_path / "o" / "drying.csv"), rows(full / "drying.csv")
    assert len(a) == len(b) == stop
    assert [x["emptied_pore"] for x in a] == [x["emptied_pore"] for x in b]
    assert all(abs(float(x["time_s"]) / float(y["time_s"]) - 1) < 1e-9 for x, y in zip(a, b))
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["resumed"] is True


@pytest.mark.parametrize("solver", ['mode = "exact"', 'mode = "batched"\njumps_per_solve = 5', 'mode = "compensated"'])
def test_resume_from_a_checkpoint_equals_the_uninterrupted_run(tmp_path, solver):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[solver]\n{solver}\n")
    dump = ROOT / "tests" / "fixtures" / "poly500.dump"
    common = ["--config", cfg, "--snapshot-every", 500, "--quiet"]
    run(["dry", dump, "--out", tmp_path / "full", *common])
    run(["dry", dump, "--out", tmp_path / "part", "--max-jumps", 1000, "--checkpoint-every", 300, *common])
    assert (tmp_path / "part" / "checkpoint.h5").exists()
    first = json.loads((tmp_path / "part" / "summary.json").read_text())
    with h5py.File(tmp_path / "part" / "checkpoint.h5") as f:
        wall_ck, cpu_ck = f.attrs["wall_time_total_s"], f.attrs["cpu_time_total_s"]
    # the checkpoint is written just before the summary: its time is that run's, less the summary's writing
    assert 0 < wall_ck <= first["wall_time_s"] and 0 < cpu_ck <= first["cpu_time_s"]
    assert first["wall_time_total_s"] == first["wall_time_s"]
    run(["dry", dump, "--out", tmp_path / "part", "--resume", *common])
    second = json.loads((tmp_path / "part" / "summary.json").read_text())
    # the run in two parts reports the time of both (each part's own in wall_time_s)
    assert second["wall_time_total_s"] == pytest.approx(wall_ck + second["wall_time_s"], rel=1e-12)
    assert second["cpu_time_total_s"] == pytest.approx(cpu_ck + second["cpu_time_s"], rel=1e-12)
    a, b = rows(tmp_path / "part" / "drying.csv"), rows(tmp_path / "full" / "drying.csv")
    assert len(a) == len(b) > 1000
    assert [x["emptied_pore"] for x in a] == [x["emptied_pore"] for x in b]
    assert a[:1000] == b[:1000]  # the rows before the checkpoint are kept as written
    # afterwards a fresh factor of the same gas region: equal to round-off, accumulated
    # over ~1600 jumps; the saturation is what is left of the pore space after ~2600 partial
    # drains, so its round-off is absolute (measured 1.4e-15 near its end): 1e-13
    for x, y in zip(a[1000:], b[1000:]):
        assert float(x["time_s"]) == pytest.approx(float(y["time_s"]), rel=1e-11)
        assert float(x["saturation"]) == pytest.approx(float(y["saturation"]), rel=1e-11, abs=1e-13)
    sa, sb = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("part", "full"))
    assert sa["n_jumps"] == sb["n_jumps"] and sa["peak_clusters"] == sb["peak_clusters"]
    assert abs(sa["mass_balance_error"]) < 1e-12
    with h5py.File(tmp_path / "part" / "snapshots.h5") as fa, h5py.File(tmp_path / "full" / "snapshots.h5") as fb:
        assert sorted(fa) == sorted(fb)
        for g in fa:
            np.testing.assert_allclose(fa[g]["pore.liquid_volume"][:], fb[g]["pore.liquid_volume"][:], rtol=1e-9,
                                       atol=1e-25)


def test_resume_refuses_another_network_or_no_checkpoint(tmp_path):
    run(["dry", FIXTURE, "--out", tmp_path / "o", "--max-jumps", 10, "--checkpoint-every", 5, "--quiet"])
    other = ROOT / "tests" / "fixtures" / "poly500.dump"
    p = run(["dry", other, "--out", tmp_path / "o", "--resume"], check=False)
    assert p.returncode == 2 and "resume with the same DUMP or --network" in p.stderr
    p = run(["dry", FIXTURE, "--out", tmp_path / "none", "--resume"], check=False)
    assert p.returncode == 2 and "no checkpoint to resume from" in p.stderr


def test_forces_at_snapshots(tmp_path):
    run(["dry", ROOT / "tests" / "fixtures" / "poly500.dump", "--out", tmp_path, "--snapshot-every", 800, "--forces",
         "--quiet"])
    with h5py.File(tmp_path / "snapshots.h5") as f:
        ids = None
        for name in f:
            g = f[name]
            force, wall = g["particle.capillary_force"][:], g["wall.capillary_force"][:]
            assert force.shape == (500, 3) and wall.shape == (6, 3)
            ids = g["particle.id"][:]
            assert sorted(ids.tolist()) == list(range(1, 501))
            assert g["particle.position"].shape == (500, 3) and g["particle.radius"].shape == (500,)
            assert 40e-6 < g["particle.radius"][:].min() and g["particle.radius"][:].max() < 160e-6
            biggest = np.abs(force).max()
            # every liquid body is in equilibrium: particles + walls sum to zero
            assert np.abs(force.sum(axis=0) + wall.sum(axis=0)).max() <= 1e-12 * max(biggest, 1e-30) * 500
            if g.attrs["saturation"] == 0:
                assert biggest == 0
            elif 0.2 < g.attrs["saturation"] < 0.9:
                # suction of order 2 gamma / r_throat (8 kPa) on areas of order R^2 (3e-8 m^2):
                # measured 3.1e-4 N (S = 0.63) and 3.8e-4 N (S = 0.34); a factor 2 either side
                assert 1.5e-4 < biggest < 8e-4
    import poredry.plot  # the Fig. 5 plot takes a `dry --forces` folder as well

    poredry.plot.main([str(tmp_path), "--out", str(tmp_path / "fig"), "--saturations", "0.7", "0.3"])
    assert_figure(tmp_path / "fig" / f"force_field_{tmp_path.name}.png")
    p = run(["dry", "--network", tmp_path / "x.h5", "--out", tmp_path / "o", "--forces", "--snapshot-every", 10],
            check=False)
    assert p.returncode == 2 and "--forces needs the particles" in p.stderr


@pytest.mark.parametrize("held", [0.0, 0.01])
def test_heat_writes_temperatures_and_resumes_as_the_uninterrupted_run(tmp_path, held):
    """[physics] heat: the menisci's mean and least temperature per jump in drying.csv,
    pore.temperature in the snapshots, the energy balance in the summary; a checkpoint
    continues as the uninterrupted run: exact heat (its temperatures solved again from the
    state) and held temperatures (the checkpoint's heat.T and the rate they were solved at)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[physics]\nheat = true\n[heat]\nheld_temperature_tolerance = {held}\n")
    common = ["--config", cfg, "--snapshot-every", 20, "--quiet"]
    run(["dry", FIXTURE, "--out", tmp_path / "full", "--max-jumps", 60, *common])
    run(["dry", FIXTURE, "--out", tmp_path / "part", "--max-jumps", 30, "--checkpoint-every", 30, *common])
    run(["dry", FIXTURE, "--out", tmp_path / "part", "--resume", "--max-jumps", 60, *common])
    a, b = rows(tmp_path / "part" / "drying.csv"), rows(tmp_path / "full" / "drying.csv")
    assert len(a) == len(b) == 60
    assert [x["emptied_pore"] for x in a] == [x["emptied_pore"] for x in b]
    for x, y in zip(a, b):
        assert float(x["time_s"]) == pytest.approx(float(y["time_s"]), rel=1e-11)
        assert float(x["meniscus_temperature_mean_K"]) == pytest.approx(float(y["meniscus_temperature_mean_K"]),
                                                                           rel=1e-11)
    # the first jump: every meniscus at the wet-bulb temperature (docs/theory.md §5.4: 277.93 K)
    assert float(b[0]["meniscus_temperature_min_K"]) == pytest.approx(277.93, abs=0.005)
    assert all(float(x["meniscus_temperature_min_K"]) <= float(x["meniscus_temperature_mean_K"]) < 293.15 for x in b)
    s = json.loads((tmp_path / "full" / "summary.json").read_text())
    assert s["options"]["heat"] is True and s["energy_balance_error_max"] < 1e-10
    # exact: a coupled solve per jump; held: fewer, and the resumed run made the rest of them
    coupled = s["heat"]["coupled_solves"]
    assert (coupled == 60) if held == 0 else (0 < coupled < 30), coupled
    with h5py.File(tmp_path / "part" / "checkpoint.h5") as f:
        assert f["heat.T"].shape == f["vapour.u"].shape and 277.9 < f["heat.T"][()].min()
    with h5py.File(tmp_path / "full" / "snapshots.h5") as f:
        t = f["step_000040"]["pore.temperature"][:]
        assert t.shape == f["step_000040"]["pore.liquid_volume"].shape
        assert 277.9 < t.min() <= t.max() < 293.15


def test_a_step_that_fails_keeps_the_curve_so_far(tmp_path):
    """A heated bottom of 8.5 kW/m^2 under the 500-particle fixture: the wet packing carries it
    off, but as the front recedes towards the plate a meniscus reaches boiling at jump 156 and
    the run must stop (the model has no boiling). What it did stays: drying.csv with the 155
    jumps before, summary.json saying why, the last checkpoint (jump 150) for --resume, and no
    temporary file; the message names all three."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[physics]\nheat = true\n[heat]\nheld_temperature_tolerance = 0.03\nbottom = "flux"\n'
                   'bottom_heat_flux_W_m2 = 8.5e3\n')
    out = tmp_path / "o"
    poly = ROOT / "tests" / "fixtures" / "poly500.dump"
    p = run(["dry", poly, "--config", cfg, "--out", out, "--checkpoint-every", 50, "--quiet"], check=False)
    assert p.returncode == 2 and "where water boils" in p.stderr, p.stderr
    curve = rows(out / "drying.csv")
    assert len(curve) > 50, len(curve)  # mid-run, not at the start
    assert f"(jump {len(curve) + 1}; the {len(curve)} jumps before it are in" in p.stderr
    assert "checkpoint.h5" in p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["stop_reason"].startswith(f"failed at jump {len(curve) + 1}: a meniscus")
    assert s["n_jumps"] == len(curve)
    with h5py.File(out / "checkpoint.h5") as f:
        assert f.attrs["step"] == 50 * (len(curve) // 50)
    assert not list(out.glob("*.tmp"))


@pytest.mark.parametrize("text, message", [
    ("[physics]\nheat = true\n[heat]\nheld_temperature_tolerance = 2\n", "held_temperature_tolerance"),
    ("[physics]\nheat = true\n[liquid]\nvapour_pressure_Pa = 2000\n", "[physics] heat needs p_v*(T)"),
    ("[physics]\nviscosity = true\n[liquid]\nviscosity_Pa_s = -1\n", "viscosity_Pa_s"),
])
def test_physics_options_refuse_what_they_cannot_model(tmp_path, text, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    p = run(["dry", FIXTURE, "--config", cfg, "--out", tmp_path / "o", "--quiet"], check=False)
    assert p.returncode == 2 and message in p.stderr, p.stderr
    assert not (tmp_path / "o" / "drying.csv").exists()


def test_solver_threads_leave_the_run_bit_for_bit_and_the_summary_says_what_the_solver_did(tmp_path):
    """[solver] threads splits the exact solver's backward solve: the drying curve must be the
    same file for one and two threads; the summary records the ordering, the factor and
    where the time went."""
    dump = ROOT / "tests" / "fixtures" / "poly500.dump"
    summaries = {}
    for t in (1, 2):
        cfg = tmp_path / f"t{t}.toml"
        cfg.write_text(f"[solver]\nthreads = {t}\n")
        run(["dry", dump, "--config", cfg, "--out", tmp_path / f"t{t}", "--quiet"])
        summaries[t] = json.loads((tmp_path / f"t{t}" / "summary.json").read_text())
    assert (tmp_path / "t1" / "drying.csv").read_bytes() == (tmp_path / "t2" / "drying.csv").read_bytes()
    for t, s in summaries.items():
        v = s["vapour_solver"]
        assert v["ordering"] == "nesdis"
        assert v["threads"] == t
        assert v["solves"] == s["n_jumps"] + 1  # one per jump, and the one that found nothing left to evaporate
        assert v["updates"] == s["n_jumps"]     # one row-add per emptied pore
        assert s["n_pores"] < v["factor_nonzeros"] < s["n_pores"] ** 2
        assert 0 < v["solve_s"] < s["wall_time_s"] and 0 < v["update_s"] < s["wall_time_s"]
        # CPU time of the drying: the main thread and at most t - 1 helpers, so at most t
        # times the wall time (5 % and 50 ms for the clocks' granularity)
        assert 0 < s["cpu_time_s"] <= t * s["wall_time_s"] * 1.05 + 0.05


AMG = '[solver]\nmode = "compensated"\nheld_flux_tolerance = 0.2\nfull_solver = "amg"\n'


@pytest.fixture(scope="module")
def amg_one_rank(tmp_path_factory):
    """poly500 dried in the compensated mode with amg full solves on one process."""
    d = tmp_path_factory.mktemp("amg1")
    (d / "c.toml").write_text(AMG)
    run(["network", ROOT / "tests" / "fixtures" / "poly500.dump", "--out", d / "net.h5"])
    run(["dry", "--network", d / "net.h5", "--config", d / "c.toml", "--out", d / "run", "--quiet"])
    return d


def test_amg_solves_on_two_ranks_dry_as_on_one(amg_one_rank, tmp_path):
    """amg_ranks = 2 splits each full solve between two processes: Gauss-Seidel within each
    one's rows and Jacobi between them, so the solves end at other fields within the flux
    tolerance, and the drying moves by what that moves. poly500 (measured): the same 2,612
    jumps (260 of them empty another pore of a near tie), drying times 8.9e-5 of themselves
    apart, saturation at equal normalised time 5.3e-5 (5,000 particles: 1.2e-5 and 1.2e-5).
    Bounded here at 5e-4 and 2e-3, 5.6 and 38 times that and below the compensated mode's own
    error against exact (0.6 % and 0.001 at 0.2); the invariants hold as in any drying, and a
    second run on two ranks repeats the first to the last bit."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(AMG + "amg_ranks = 2\n")
    net = amg_one_rank / "net.h5"
    for out in ("a", "b"):
        run(["dry", "--network", net, "--config", cfg, "--out", tmp_path / out, "--quiet"], ranks=2)
    one, two = (json.loads((d / "summary.json").read_text()) for d in (amg_one_rank / "run", tmp_path / "a"))
    assert two["options"]["amg_ranks"] == 2 and one["options"]["amg_ranks"] == 1
    assert two["vapour_solver"]["threads"] == 2 and two["vapour_solver"]["solves"] > 10
    assert two["n_jumps"] == one["n_jumps"]
    assert two["final_saturation"] < 1e-3 and abs(two["mass_balance_error"]) < 1e-12
    a, b = rows(amg_one_rank / "run" / "drying.csv"), rows(tmp_path / "a" / "drying.csv")
    s2 = np.array([float(x["saturation"]) for x in b])
    assert np.all(np.diff(s2) <= 1e-15)
    t1, t2 = float(a[-1]["time_s"]), float(b[-1]["time_s"])
    assert t2 == pytest.approx(t1, rel=5e-4)
    # saturation of each run at the other's times, on the normalised time
    tt1 = np.array([float(x["time_s"]) for x in a]) / t1
    s1 = np.array([float(x["saturation"]) for x in a])
    tt2 = np.array([float(x["time_s"]) for x in b]) / t2
    assert np.max(np.abs(np.interp(tt2, tt1, s1) - s2)) < 2e-3
    assert (tmp_path / "a" / "drying.csv").read_bytes() == (tmp_path / "b" / "drying.csv").read_bytes()


def test_a_two_rank_amg_drying_resumes(amg_one_rank, tmp_path):
    """A checkpoint of a two-process amg drying resumes (the restored drying makes its solver
    again; the serving rank once waited for a graph that came only at the start, and both
    ranks hung) and ends where the uninterrupted run does: the same jumps, the drying time
    within the amg solves' own spread (a fresh hierarchy and start at the checkpoint; measured
    2.0e-4 on poly500, bounded 1e-3, the two-rank test's 5e-4 doubled for the restart)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(AMG + "amg_ranks = 2\n")
    net = amg_one_rank / "net.h5"
    common = ["--network", net, "--config", cfg, "--quiet"]
    run(["dry", *common, "--out", tmp_path / "full"], ranks=2, timeout=180)
    run(["dry", *common, "--out", tmp_path / "part", "--checkpoint-every", 500, "--max-jumps", 1000], ranks=2,
        timeout=180)
    assert (tmp_path / "part" / "checkpoint.h5").exists()
    run(["dry", *common, "--out", tmp_path / "part", "--resume"], ranks=2, timeout=180)
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("part", "full"))
    assert a["resumed"] is True and a["n_jumps"] == b["n_jumps"] == 2612
    assert a["final_saturation"] < 1e-3 and abs(a["mass_balance_error"]) < 1e-12
    assert a["total_drying_time_s"] == pytest.approx(b["total_drying_time_s"], rel=1e-3)
    assert rows(tmp_path / "part" / "drying.csv")[:1000] == rows(tmp_path / "full" / "drying.csv")[:1000]


def test_amg_ranks_without_the_processes_is_refused(amg_one_rank, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(AMG + "amg_ranks = 2\n")
    p = run(["dry", "--network", amg_one_rank / "net.h5", "--config", cfg, "--out", tmp_path / "o"], check=False)
    assert p.returncode == 2
    assert "[solver] amg_ranks = 2" in p.stderr and "mpirun -np 2 poredry dry" in p.stderr
    assert not (tmp_path / "o" / "drying.csv").exists()


def test_amg_ranks_needs_the_amg_solver(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[solver]\nmode = "compensated"\namg_ranks = 2\n')
    p = run(["config", "--check", cfg], check=False)
    assert p.returncode == 2 and 'amg_ranks = 2 splits the amg full solves' in p.stderr
    assert 'full_solver = "amg"' in p.stderr


def test_a_failing_drying_stops_the_ranks_that_serve_its_solves(tmp_path):
    """Rank 0 fails before its drying starts (here: the network file is not there) or during it:
    the ranks waiting to serve its amg solves are told to stop, and the run ends with rank 0's
    error instead of hanging (the test's timeout would say so)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(AMG + "amg_ranks = 2\n")
    p = run(["dry", "--network", tmp_path / "missing.h5", "--config", cfg, "--out", tmp_path / "o"], ranks=2,
            check=False, timeout=120)
    assert p.returncode != 0 and "missing.h5" in p.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text(AMG + "amg_ranks = 2\namg_flux_tolerance = 3\n")
    p = run(["dry", "--network", tmp_path / "missing.h5", "--config", bad, "--out", tmp_path / "o"], ranks=2,
            check=False, timeout=120)
    assert p.returncode != 0 and "amg_flux_tolerance = 3" in p.stderr


def test_amg_on_two_ranks_at_the_exact_end_dries_as_exact(amg_one_rank, tmp_path):
    """The exact limit of the split solves: held_flux_tolerance = 0 (a full solve after every
    jump that held any flux) and amg_flux_tolerance = 0 (each to 1e-6 of the drive) on two
    processes dry as `exact`: the same pores but for ties to the solves' residual, the times
    within 1e-4 (measured on poly500: the same 2,612 pores in the same order, times within
    1.2e-5 of exact's; the one-process amg at the same knobs is tested against the factor in
    tests/cpp/test_drying.cpp, where two ties of 2,612 jumps swap)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[solver]\nmode = "compensated"\nheld_flux_tolerance = 0.0\nfull_solver = "amg"\n'
                   'amg_flux_tolerance = 0.0\namg_ranks = 2\n')
    net = amg_one_rank / "net.h5"
    run(["dry", "--network", net, "--config", cfg, "--out", tmp_path / "split", "--quiet"], ranks=2)
    run(["dry", "--network", net, "--out", tmp_path / "exact", "--quiet"])
    a, b = rows(tmp_path / "split" / "drying.csv"), rows(tmp_path / "exact" / "drying.csv")
    assert len(a) == len(b)
    swapped = sum(x["emptied_pore"] != y["emptied_pore"] for x, y in zip(a, b))
    assert swapped <= 4
    worst = max(abs(float(x["time_s"]) / float(y["time_s"]) - 1) for x, y in zip(a, b))
    assert worst < 1e-4
    s = json.loads((tmp_path / "split" / "summary.json").read_text())
    assert abs(s["mass_balance_error"]) < 1e-12 and s["final_saturation"] < 1e-12
