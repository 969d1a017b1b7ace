"""Inputs reached through links, links planted under the outputs' temporary names, paths that
LIGGGHTS would parse, and files the Python loaders read: each refused with a message that
names the file, nothing written through a link, nothing hung."""
import os
import shutil

import h5py
import numpy as np
import pytest

import poredry
from conftest import ROOT, run

FIXTURE = ROOT / "tests" / "fixtures" / "mono500.dump"
SCRIPT = ROOT / "liggghts_inputs" / "couple.in"


def error_line(p):
    errors = [l for l in p.stderr.splitlines() if l.startswith("poredry: error: ")]
    assert p.returncode == 2 and len(errors) == 1, (p.returncode, p.stderr)
    return errors[0]


@pytest.fixture(scope="module")
def network(tmp_path_factory):
    d = tmp_path_factory.mktemp("net")
    run(["network", FIXTURE, "--out", d / "net.h5"])
    return d / "net.h5"


@pytest.mark.parametrize("option", ["--network", "--config", "dump"])
def test_an_input_linked_from_outside_into_out_is_refused(tmp_path, network, option):
    """The input is a link elsewhere to a file inside --out: its target, not the link's folder,
    decides (the target was once replaced by the run's outputs)."""
    out = tmp_path / "o"
    out.mkdir()
    source = {"--network": network, "--config": None, "dump": FIXTURE}[option]
    target = out / "drying.csv"  # an output's name: the run would replace it
    if source is None:
        target.write_text("[solver]\nmode = \"exact\"\n")
    else:
        shutil.copy(source, target)
    before = target.read_bytes()
    link = tmp_path / "elsewhere" / "input"
    link.parent.mkdir()
    link.symlink_to(target)
    args = {"--network": ["--network", link], "--config": [FIXTURE, "--config", link], "dump": [link]}[option]
    p = run(["dry", *args, "--out", out, "--quiet"], check=False)
    assert f"holds the input {link} (a link to {target})" in error_line(p)
    assert target.read_bytes() == before


@pytest.mark.parametrize("name", ["summary.json.tmp", "drying.csv.tmp.new", "snapshots.h5.tmp", "checkpoint.h5.tmp"])
def test_a_link_planted_under_a_temporary_name_is_not_written_through(tmp_path, network, name):
    out = tmp_path / "o"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    (out / name).symlink_to(victim)
    run(["dry", "--network", network, "--out", out, "--snapshot-every", 1000, "--checkpoint-every", 1000,
         "--max-jumps", 2000, "--quiet"])
    assert victim.read_text() == "keep me\n"
    for final in ("summary.json", "drying.csv", "snapshots.h5", "checkpoint.h5"):
        assert (out / final).is_file() and not (out / final).is_symlink()


def test_network_vtk_does_not_replace_an_input(tmp_path):
    vtk = tmp_path / "vtk"
    vtk.mkdir()
    dump = vtk / "particles.vtp"  # a dump under the name of one of --vtk's files
    shutil.copy(FIXTURE, dump)
    p = run(["network", dump, "--out", tmp_path / "n.h5", "--vtk", vtk], check=False)
    assert f"its particles.vtp would replace {dump}" in error_line(p)
    assert dump.read_bytes() == FIXTURE.read_bytes() and not (tmp_path / "n.h5").exists()


@pytest.mark.parametrize("out, char", [("res#2", "#"), ("x${pack}y", "$"), ("with space", " "), ('q"uote', '"')])
def test_couple_refuses_an_out_that_liggghts_would_parse(tmp_path, out, char):
    """--out is handed to LIGGGHTS' write_restart: '#' began a comment there (`res#2` wrote
    `res`), '$' substituted a variable (a path outside --out), a space split it."""
    beside = tmp_path / "res"
    beside.write_text("keep me\n")
    p = run(["couple", "--in", SCRIPT, "--out", tmp_path / out, "--var", "pack", tmp_path], check=False, timeout=60)
    assert f"--out '{tmp_path / out}': LIGGGHTS would read the character '{char}'" in error_line(p)
    assert beside.read_text() == "keep me\n" and not (tmp_path / out).exists()


def test_couple_refuses_a_pack_restart_it_cannot_check(tmp_path):
    """A truncated restart in a pack folder without the summary that records its fingerprint:
    LIGGGHTS would read it blindly and both ranks spin."""
    pack = tmp_path / "pack"
    pack.mkdir()
    (pack / "packing.restart").write_bytes(b"LammpS RestartT" + bytes(40))
    p = run(["couple", "--in", SCRIPT, "--out", tmp_path / "o", "--var", "pack", pack], ranks=2, check=False,
            timeout=120)
    assert p.returncode != 0
    assert "no restart_fingerprint in" in p.stderr and "poredry pack --out" in p.stderr


@pytest.mark.parametrize("n", [4, 27])
def test_pack_refuses_too_few_particles_before_liggghts(tmp_path, n):
    p = run(["pack", "--particles", n, "--out", tmp_path / "a"], check=False)  # an unclear LIGGGHTS error, exit 1
    assert f"--particles {n}: a packing needs at least 50 particles" in error_line(p)


def test_pack_refuses_a_negative_seed_and_a_fifo_script(tmp_path):
    p = run(["pack", "--particles", 50, "--seed", -1, "--out", tmp_path / "a"], check=False)
    assert "--seed -1: choose a seed from 0 to 1,000,000" in error_line(p)  # was the packing of seed 1
    fifo = tmp_path / "pipe.in"
    os.mkfifo(fifo)
    p = run(["pack", "--particles", 50, "--script", fifo, "--out", tmp_path / "b"], check=False, timeout=60)
    assert "is a FIFO (named pipe), not a LIGGGHTS packing script" in error_line(p)


@pytest.mark.parametrize("case", ["missing config", "bad key", "missing network", "damaged network"])
def test_a_refused_run_leaves_no_new_out_folder(tmp_path, case):
    out = tmp_path / "new"
    (tmp_path / "bad.toml").write_text("[solver]\nmod = 1\n")
    (tmp_path / "bad.h5").write_bytes(b"not hdf5")
    args = {"missing config": [FIXTURE, "--config", tmp_path / "missing.toml"],
            "bad key": [FIXTURE, "--config", tmp_path / "bad.toml"],
            "missing network": ["--network", tmp_path / "missing.h5"],
            "damaged network": ["--network", tmp_path / "bad.h5"]}[case]
    p = run(["dry", *args, "--out", out], check=False)
    assert p.returncode == 2 and not out.exists(), p.stderr


# ---- the Python loaders ---------------------------------------------------------------------

def test_loaders_refuse_fifos_and_folders(tmp_path):
    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    with pytest.raises(poredry.PoredryFileError, match="is a FIFO; the network file must be a regular file"):
        poredry.load_network(fifo)  # once blocked forever
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "summary.json").write_text("{}\n")
    os.mkfifo(run_dir / "drying.csv")
    with pytest.raises(poredry.PoredryFileError, match=r"drying.csv: is a FIFO; the curve must be a regular file"):
        poredry.load_run(run_dir)
    with pytest.raises(poredry.PoredryFileError, match="is a folder; the network file must be a regular file"):
        poredry.load_network(tmp_path)


def damaged_copy(tmp_path, network, name, value):
    out = tmp_path / "damaged.h5"
    shutil.copy(network, out)
    with h5py.File(out, "r+") as f:
        data = f[name][()]
        del f[name]
        f[name] = value(data)
    return out


@pytest.mark.parametrize("name, value, message", [
    ("throat.conns", lambda a: np.where(a == a.max(), 10**6, a), "dataset 'throat.conns' row"),
    ("pore.volume", lambda a: np.where(np.arange(len(a)) == 7, np.nan, a), "dataset 'pore.volume' row 7: not a finite"),
    ("pore.volume", lambda a: -a, "dataset 'pore.volume' row 0"),
    ("pore.centre", lambda a: a[:, :2], "dataset 'pore.centre' has shape"),
    ("throat.area", lambda a: a[:-1], "dataset 'throat.area' has"),
    ("throat.conns", lambda a: a.astype(float), "dataset 'throat.conns' holds float64, expected integers"),
])
def test_load_network_names_the_damaged_dataset(tmp_path, network, name, value, message):
    bad = damaged_copy(tmp_path, network, name, value)
    with pytest.raises(poredry.PoredryFileError) as e:
        poredry.load_network(bad)
    assert str(e.value).startswith(f"{bad}: ") and message in str(e.value)


@pytest.mark.parametrize("text, message", [
    ("step,time_s,saturation\n1,2.0,0.9\n2,x,0.8\n", "line 3, column 'time_s': 'x' is not a number"),
    ("step,time_s,saturation\n1,2.0\n", "line 2: 2 fields, the header has 3"),
    ("step,time_s,saturation\n1,inf,0.9\n", "line 2, column 'time_s': inf is not finite"),
    ("step,saturation\n1,0.9\n", "line 1: no column 'time_s'"),
])
def test_load_run_names_the_damaged_row(tmp_path, text, message):
    d = tmp_path / "run"
    d.mkdir()
    (d / "summary.json").write_text("{}\n")
    (d / "drying.csv").write_text(text)
    with pytest.raises(poredry.PoredryFileError) as e:
        poredry.load_run(d)
    assert f"{d / 'drying.csv'}: {message}" in str(e.value)
    (d / "drying.csv").unlink()
    (d / "summary.json").write_text("[1, 2]\n")
    with pytest.raises(poredry.PoredryFileError, match="holds a JSON list, expected an object"):
        poredry.load_run(d)


def test_plots_take_run_folders_and_say_what_is_missing(tmp_path, network):
    import poredry.plot

    run(["dry", "--network", network, "--out", tmp_path / "r", "--quiet"])
    fig = poredry.plot.drying_curves([tmp_path / "r"])  # a folder, not load_run's dict: a bare TypeError before
    assert len(fig.axes[0].lines) == 1
    empty = tmp_path / "e"
    empty.mkdir()
    (empty / "summary.json").write_text('{"total_drying_time_s": 1.0}\n')
    with pytest.raises(poredry.PoredryFileError, match=f"{empty}: no curve"):
        poredry.plot.drying_curves([empty])
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "poredry.plot", str(tmp_path / "missing"), "--out", str(tmp_path / "f")],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "poredry.plot: error:" in p.stderr and "Traceback" not in p.stderr


def test_dry_of_a_dump_keeps_its_network(tmp_path):
    """The snapshots number the pores of the network dry built from the DUMP: it is kept in
    --out, the same file `poredry network` writes."""
    run(["dry", FIXTURE, "--out", tmp_path / "o", "--snapshot-every", 500, "--max-jumps", 600, "--quiet"])
    run(["network", FIXTURE, "--out", tmp_path / "n.h5"])
    kept, built = poredry.load_network(tmp_path / "o" / "network.h5"), poredry.load_network(tmp_path / "n.h5")
    for name in ("pore.volume", "throat.conns", "throat.entry_pressure"):
        np.testing.assert_array_equal(kept[name], built[name])
    with h5py.File(tmp_path / "o" / "snapshots.h5") as f:
        assert all(len(f[g]["pore.liquid_volume"]) == len(kept["pore.volume"]) for g in f)


def test_dry_writes_the_pore_states_for_paraview(tmp_path, network):
    """--vtk with --snapshot-every: every saved state's pores (saturation = liquid / volume,
    cluster) as vtk/pores_NNNNNN.vtp, the same numbers as snapshots.h5, and vtk/pores.pvd
    listing them in jump order; a fresh run into the folder does not list an older run's."""
    import xml.etree.ElementTree as ET

    out = tmp_path / "o"
    (out / "vtk").mkdir(parents=True)
    (out / "vtk" / "pores_999999.vtp").write_text("an older run's state\n")
    run(["dry", "--network", network, "--out", out, "--snapshot-every", 500, "--vtk", "--quiet"])
    series = [(int(d.get("timestep")), d.get("file"))
              for d in ET.parse(out / "vtk" / "pores.pvd").getroot().iter("DataSet")]
    with h5py.File(out / "snapshots.h5") as f:
        steps = sorted(int(f[g].attrs["step"]) for g in f)
        assert [t for t, _ in series] == steps and len(steps) >= 5
        g = next(g for g in f if int(f[g].attrs["step"]) == steps[2])
        liquid, cluster = f[g]["pore.liquid_volume"][:], f[g]["pore.cluster"][:]
    piece = ET.parse(out / "vtk" / series[2][1]).getroot().find("PolyData/Piece")
    arrays = {d.get("Name"): np.array(d.text.split(), float) for d in piece.iter("DataArray")}
    volume = poredry.load_network(network)["pore.volume"]
    np.testing.assert_allclose(arrays["saturation"], liquid / volume, rtol=1e-15)
    np.testing.assert_array_equal(arrays["cluster"], cluster)
    assert not (out / "vtk" / "pores_999999.vtp").exists()
    p = run(["dry", "--network", network, "--out", tmp_path / "x", "--vtk"], check=False)
    assert "--vtk writes the pores of every snapshot: add --snapshot-every K" in error_line(p)


def test_a_frame_claiming_more_atoms_than_the_file_holds_is_refused_while_indexing(tmp_path):
    """The claim is checked as the frames are indexed (a 3e8-atom claim in a 2.4 GB file was
    found only after reading it whole): here the first frame's, although the last frame (the
    one read by default) is whole."""
    text = FIXTURE.read_text()
    lines = text.splitlines()
    lines[3] = "300000000"
    bad = tmp_path / "two_frames.dump"
    bad.write_text("\n".join(lines) + "\n" + text)
    p = run(["network", bad, "--out", tmp_path / "n.h5"], check=False)
    assert f"{bad}:4: the header claims 300000000 atoms, but only" in error_line(p)
    assert not (tmp_path / "n.h5").exists()
