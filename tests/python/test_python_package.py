"""The `poredry` Python package: loaders against the file contract, plots checked on their
matplotlib artists (data and labels), the plotting command line."""
import numpy as np
import pytest

import poredry
import poredry.plot

from conftest import ROOT, assert_figure, run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("pkg")
    dirs = []
    for name in ("mono500", "poly500"):
        run(["network", ROOT / "tests" / "fixtures" / f"{name}.dump", "--out", out / f"{name}.h5"])
        run(["dry", "--network", out / f"{name}.h5", "--out", out / name, "--snapshot-every", 1000, "--quiet"])
        dirs.append(out / name)
    return out, dirs


def test_load_network_follows_the_contract(runs):
    out, _ = runs
    net = poredry.load_network(out / "poly500.h5")
    n = net["pore.volume"].shape[0]
    assert net["pore.centre"].shape == (n, 3) and net["pore.spheres"].shape == (n, 4)
    assert net["pore.surface"].dtype == bool
    assert net["throat.conns"].shape[1] == 2 and net["throat.conns"].max() < n
    assert net["pore.volume"].sum() == pytest.approx(net["attrs"]["void_volume"], rel=1e-12)
    assert net["attrs"]["option.entry_radius"] == "inscribed"


def test_load_run_reads_curve_summary_and_snapshots(runs):
    _, dirs = runs
    r = poredry.load_run(dirs[1])
    assert r["kind"] == "dry"
    c = r["curve"]
    assert len(c["step"]) == r["summary"]["n_jumps"]
    assert c["time_s"][-1] == pytest.approx(r["summary"]["total_drying_time_s"], rel=1e-15)
    assert np.allclose(c["normalised_rate"], c["evaporation_rate_kg_s"] / r["summary"]["free_surface_rate_kg_s"],
                       rtol=1e-12)
    s = r["snapshots"]
    assert s[0]["step"] == 0 and s[0]["saturation"] == 1.0
    assert s[1]["pore.liquid_volume"].shape == (r["summary"]["n_pores"],)


def test_drying_curve_plot_carries_the_data(runs):
    _, dirs = runs
    rs = [poredry.load_run(d) for d in dirs]
    fig = poredry.plot.drying_curves(rs)
    ax_rate, ax_sat = fig.axes
    assert ax_rate.get_xlabel() == "saturation S [-]"
    assert ax_rate.get_ylabel() == "normalised drying rate E/E0 [-]"
    assert ax_sat.get_xlabel() == "normalised time t / t_dry [-]"
    for line, r in zip(ax_rate.get_lines(), rs):
        np.testing.assert_array_equal(line.get_xdata(), r["curve"]["saturation"])
        np.testing.assert_array_equal(line.get_ydata(), r["curve"]["normalised_rate"])
    for line, r in zip(ax_sat.get_lines(), rs):
        t = line.get_xdata()
        assert t[-1] == pytest.approx(1.0, rel=1e-15) and 0 < t[0] < 0.01
    labels = [t.get_text() for t in ax_rate.get_legend().get_texts()]
    assert labels[0].startswith("mono500 (t_dry = ") and labels[1].startswith("poly500")
    assert ax_rate.xaxis_inverted()  # drying reads from S = 1 to 0


def test_plot_command_writes_figures(runs, tmp_path):
    _, dirs = runs
    poredry.plot.main([str(d) for d in dirs] + ["--out", str(tmp_path)])
    for name in ("drying_curves", "clusters"):
        for ext in ("png", "pdf"):
            assert_figure(tmp_path / f"{name}.{ext}")
