"""What the command line says about what it was given: keys that do nothing in the chosen
mode, unknown options, the physics model = "auto" chose, and the few cases that used to end
in an unclear message or none."""
import h5py
import numpy as np
import pytest

from conftest import ROOT, run

FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"


@pytest.fixture(scope="module")
def network(tmp_path_factory):
    d = tmp_path_factory.mktemp("net")
    run(["network", FIXTURE, "--out", d / "net.h5"])
    return d / "net.h5"


@pytest.mark.parametrize("text, line, words", [
    ('[solver]\nmode = "exact"\nheld_flux_tolerance = 0.3\n', 3,
     '[solver] held_flux_tolerance has no effect here: only mode = "compensated" reads it'),
    ('[solver]\nmode = "compensated"\nfull_solve_every = 4\n', 3, "[solver] full_solve_every has no effect here"),
    ('[solver]\nmode = "compensated"\namg_flux_tolerance = 0.2\n', 3,
     '[solver] amg_flux_tolerance has no effect here: only full_solver = "amg" reads it'),
    ('[physics]\nheat = true\n[heat]\nbottom_temperature_K = 300\n', 4,
     '[heat] bottom_temperature_K has no effect here: only [heat] bottom = "temperature"'),
    ('[boundary_layer]\nmodel = "column"\ncell_size_m = 1e-4\n', 3, "[boundary_layer] cell_size_m has no effect here"),
])
def test_a_key_the_mode_never_reads_is_named(tmp_path, network, text, line, words):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    p = run(["config", "--check", cfg])
    assert f"warning: {cfg}:{line}: {words}" in p.stdout and p.stdout.rstrip().endswith(f"{cfg}: ok")
    p = run(["dry", "--network", network, "--config", cfg, "--out", tmp_path / "o", "--max-jumps", 3])
    assert f"{cfg}:{line}: {words}" in p.stdout + p.stderr


def test_keys_the_mode_reads_give_no_warning(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[solver]\nmode = "compensated"\nheld_flux_tolerance = 0.3\nfull_solver = "amg"\n'
                   'amg_flux_tolerance = 0.2\n')
    assert "warning" not in run(["config", "--check", cfg]).stdout


def test_an_unknown_option_gets_a_did_you_mean(network, tmp_path):
    p = run(["dry", "--netwrk", network, "--out", tmp_path / "o"], check=False)
    assert p.returncode == 2 and "poredry dry: unknown option --netwrk; did you mean --network?" in p.stderr


def test_model_auto_says_what_it_turned_on(network, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[physics]\nmodel = "auto"\n')
    p = run(["dry", "--network", network, "--config", cfg, "--out", tmp_path / "o", "--max-jumps", 3])
    # dry air at 20 C: evaporative cooling matters and nothing else does (poredry scene)
    assert 'model = "auto" turned kelvin off, gravity off, viscosity off, heat on for this scene' in p.stdout + p.stderr


def test_a_folder_under_an_output_name_is_refused_at_the_start(network, tmp_path):
    out = tmp_path / "o"
    (out / "summary.json").mkdir(parents=True)
    p = run(["dry", "--network", network, "--out", out], check=False)
    assert p.returncode == 2 and "summary.json there is a folder" in p.stderr  # was "internal error" at the end
    assert not (out / "drying.csv").exists()


def test_vtk_folder_with_a_slash_is_printed_once(tmp_path):
    vtk = f"{tmp_path / 'vtk'}/"
    p = run(["network", FIXTURE, "--out", tmp_path / "n.h5", "--vtk", vtk])
    log = p.stdout + p.stderr
    assert f"{tmp_path / 'vtk'}/{{pores,throats,particles}}.vtp" in log and "vtk//" not in log


def test_scene_refuses_a_network_without_open_throats(network, tmp_path):
    closed = tmp_path / "closed.h5"
    closed.write_bytes(network.read_bytes())
    with h5py.File(closed, "r+") as f:
        for name, value in (("throat.radius", 0.0), ("throat.entry_pressure", np.inf), ("throat.area", 0.0)):
            f[name][...] = value
    p = run(["scene", "--network", closed], check=False)
    assert p.returncode == 2 and "the network has no open throat" in p.stderr  # printed inf and advised gravity


def test_the_config_takes_the_limits_the_docs_call_tested(tmp_path, network):
    """docs/dry.md: mu = 1e-20 Pa s gives the inviscid run; conductivities 1e12 times the real
    ones (air 0.0257 -> 2.57e10 W/(m K)) the isothermal one. The ranges refused both."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[physics]\nviscosity = true\nheat = true\n[liquid]\nviscosity_Pa_s = 1e-20\n'
                   '[heat]\nair_conductivity_W_m_K = 2.57e10\nsolid_conductivity_W_m_K = 1e12\n'
                   'liquid_conductivity_W_m_K = 5.98e11\n')
    assert run(["config", "--check", cfg]).stdout.strip() == f"{cfg}: ok"
