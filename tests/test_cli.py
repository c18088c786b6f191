"""The CLI through its real entry point: exit codes, one-line errors, no partial files."""

import io
import json
import os

import numpy as np
import pytest
from helpers import refusals, refused
from vlyap_taichi.cli import run_cmd
from vlyap_taichi.cli.common import progress_printer
from vlyap_taichi.cli.main import main

from vlyap_taichi import load, plotting
from vlyap_taichi.params import load_vehicle, vehicle_to_toml

SMALL = ["--nvy", "3", "--nw", "3", "--t-end", "0.5"]


def test_run_writes_result(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", "--road", "low", *SMALL, "--out", str(out), "--no-figure"]) == 0
    cap = capfd.readouterr()
    assert cap.out == ""  # stdout stays clean
    assert "9 points, 0 failed" in cap.err
    r = load(out)
    assert r["lle"].shape == (3, 3) and r.meta["road"] == "low" and r.meta["model"]["dof"] == 2
    assert np.all(np.isfinite(r["lle"]))
    assert r.meta["backend"]["arch"] == "cpu" and "requested" in r.meta["backend"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]  # --no-figure


def test_run_writes_a_nontrivial_png(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--out", str(out), "--lsum-min", "-3"]) == 0
    png = tmp_path / "r.png"
    assert "-> " + str(out) + " + " + str(png) in capfd.readouterr().err
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    from matplotlib.image import imread

    img = imread(png)
    assert img.shape[0] > 400 and img.shape[1] > 1000 and img[..., :3].std() > 0.1
    umask = os.umask(0)
    os.umask(umask)
    assert png.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def test_plot_reproduces_the_runs_figure(tmp_path, capfd, monkeypatch):
    """`vlyap plot` on the saved file draws the same data (and the same PNG bytes) as `vlyap run`."""
    seen = []
    real = plotting.map_data
    spy = lambda *a, **k: seen.append(real(*a, **k)) or seen[-1]
    monkeypatch.setattr(plotting, "map_data", spy)  # what cli/plot.py calls
    monkeypatch.setattr(plotting.maps, "map_data", spy)  # what map_figure(result) calls
    out = tmp_path / "r.npz"
    opts = ["--lle-min", "-1", "--lsum-min", "-3", "--cmap", "magma"]
    assert main(["run", "--dof", "3", *SMALL, "--out", str(out), *opts]) == 0
    assert main(["plot", str(out), "--out", str(tmp_path / "again.png"), *opts]) == 0
    assert len(seen) == 2
    a, b = seen
    assert a.title == b.title and a.unit == b.unit == "1/s"
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.failed, b.failed)
    for pa, pb in zip(a.panels, b.panels, strict=True):
        np.testing.assert_array_equal(pa.values.mask, pb.values.mask)
        np.testing.assert_array_equal(pa.values.filled(np.nan), pb.values.filled(np.nan))
        np.testing.assert_array_equal(pa.hidden, pb.hidden)
    assert a.panels[1].hidden.any()  # the threshold really masked something
    assert (tmp_path / "r.png").read_bytes() == (tmp_path / "again.png").read_bytes()


def test_plot_default_output_and_formats(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--out", str(out), "--no-figure"]) == 0
    assert main(["plot", str(out)]) == 0
    assert (tmp_path / "r.png").stat().st_size > 10_000
    assert main(["plot", str(out), "--out", str(tmp_path / "r.svg")]) == 0
    assert (tmp_path / "r.svg").read_text().lstrip().startswith("<?xml")


def test_points_run_figure(tmp_path, capfd):
    pts = tmp_path / "p.csv"
    pts.write_text("vy,w\n0.5,0.1\n-2,0.3\n4,-0.5\n")
    out = tmp_path / "p.npz"
    assert main(["run", "--dof", "2", "--points", str(pts), "--t-end", "0.5", "--out", str(out)]) == 0
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_show_text_and_json(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--out", str(out), "--no-figure", "--log-base", "2"]) == 0
    capfd.readouterr()
    assert main(["show", str(out)]) == 0
    cap = capfd.readouterr()
    for word in ("2dof", "high", "sedan", "3 x 3 points", "0.5 s", "rk4", "bit/s", "cpu", "LLE", "median", "failed"):
        assert word in cap.out, word
    assert cap.err == ""
    assert main(["show", str(out), "--json"]) == 0
    s = json.loads(capfd.readouterr().out)
    r = load(out)
    assert s["points"] == 9 and s["failed"] == 0 and s["exponent_unit"] == "bit/s"
    assert s["lle"]["max"] == pytest.approx(float(np.max(r["lle"])))
    assert s["lle_negative_share"] == pytest.approx(float(np.mean(r["lle"] < 0)))


def test_show_warns_about_failed_points_on_stderr(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--out", str(out), "--no-figure"]) == 0
    r = load(out)
    r.arrays["status"][0, 0] = 1
    r.arrays["lle"][0, 0] = np.nan
    r.save(out)
    capfd.readouterr()
    assert main(["show", str(out), "--json"]) == 0
    cap = capfd.readouterr()
    assert json.loads(cap.out)["failed"] == 1
    assert "warning: 1 of 9 points failed" in cap.err
    d = plotting.map_data(load(out))
    assert d.n_failed == 1 and d.panels[0].values.mask[0, 0]


def test_params_table_json_and_toml_round_trip(tmp_path, capfd):
    assert main(["params", "--road", "low"]) == 0
    out = capfd.readouterr().out
    assert "front  lateral" in out and "static axle loads" in out and "mu = 0.3" in out
    assert main(["params", "--set", "m=1200", "--toml", str(tmp_path / "v.toml")]) == 0
    assert "wrote" in capfd.readouterr().err
    assert load_vehicle(tmp_path / "v.toml")["m"] == 1200.0
    assert main(["params", "--params", str(tmp_path / "v.toml"), "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["vehicle"]["m"] == 1200.0
    assert main(["params", "--toml", "-"]) == 0
    assert capfd.readouterr().out == vehicle_to_toml(load_vehicle("sedan"))


@pytest.mark.parametrize(
    "args",
    [
        ["--dof", "2", "--nvy", "3", "--nw", "3", "--t-end", "0.5"],
        ["--dof", "2", "--zoom", "--nvy", "3", "--nw", "2", "--t-end", "0.5", "--samples", "20"],
        ["--dof", "3", "--vx-as", "colour", "--nvy", "2", "--nw", "2", "--t-end", "0.5"],
        ["--dof", "3", "--vx-as", "axis", "--nvy", "2", "--nw", "2", "--t-end", "0.5", "--delta", "0.005"],
    ],
)
def test_phase_writes_a_figure(tmp_path, capfd, args):
    out = tmp_path / "ph.png"
    assert main(["phase", *args, "--out", str(out)]) == 0
    assert "trajectories" in capfd.readouterr().err
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 10_000


def test_progress_bar_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    bar = progress_printer(False, "3-DOF high, 9 points", stream=s)
    bar(0.5, 1.0)
    bar(1.0, 1.0)
    text = s.getvalue()
    # rich.progress: label, simulated seconds, percentage and ETA; the finished bar ends its line
    assert "3-DOF high, 9 points" in text and "0.50/1 s" in text and "1.00/1 s" in text and "100%" in text
    assert "ETA" in text and text.rstrip("\x1b[?25h").endswith("\n")
    assert progress_printer(True, "x", stream=s) is None  # --quiet
    assert progress_printer(False, "x", stream=io.StringIO()) is None  # not a terminal


def test_ctrl_c_stops_at_the_next_chunk_and_writes_nothing(tmp_path, capfd, monkeypatch):
    calls = []

    def interrupting(quiet, label, stream=None):
        def cb(t, t_end):
            calls.append(t)
            raise KeyboardInterrupt

        return cb

    monkeypatch.setattr(run_cmd, "progress_printer", interrupting)
    out = tmp_path / "r.npz"
    # 1000 steps = two chunks of 500: the interrupt after the first stops the run there
    assert main(["run", "--dof", "2", "--nvy", "3", "--nw", "3", "--t-end", "10", "--out", str(out)]) == 130
    err = capfd.readouterr().err
    assert "vlyap run: interrupted at t = 5 of 10 s; no result written" in err
    assert calls == [5.0]
    assert list(tmp_path.iterdir()) == []  # neither the result, the figure nor a temporary file


def test_version(capfd):
    assert main(["--version"]) == 0
    assert capfd.readouterr().out.startswith("vlyap ")


@pytest.mark.parametrize("command", ["run", "plot", "show", "phase", "params"])
def test_help_shows_defaults(capfd, command):
    assert main([command, "--help"]) == 0
    out = capfd.readouterr().out
    assert "Usage: vlyap " + command in out
    if command in ("run", "phase", "params"):
        assert "[m/s]" in out and "[default: high]" in out


# ---------------------------------------------------------------------------------------------
# Bad input: one line on stderr, exit code 2, no file
# ---------------------------------------------------------------------------------------------

TOML_BAD = {
    "invalid": ("m = = 3\n", "not valid TOML"),
    "unknown": ('base = "sedan"\n[vehicle]\nmass = 1000.0\n', "unknown parameter 'vehicle.mass'"),
    "missing": ("[vehicle]\nm = 1000.0\n", "missing parameter(s)"),
    "mass": ('base = "sedan"\n[vehicle]\nm = -1.0\n', "m (vehicle mass, kg) must be > 0"),
    "inertia": ('base = "sedan"\n[vehicle]\nIz = 0.0\n', "Iz (yaw moment of inertia, kg*m^2) must be > 0"),
    "length": ('base = "sedan"\n[vehicle]\nlf = -1.2\n', "lf (CG to front axle, m) must be > 0"),
    "radius": ('base = "sedan"\n[vehicle]\nRe = 0.0\n', "Re (effective wheel radius, m) must be > 0"),
}
POINTS_BAD = {
    "empty": ("", "no points in file"),
    "columns": ("1,2,3,4\n", "need 2 (vy,w), 3 (vy,w,vx) or 5 columns, got 4"),
    "ragged": ("1,2\n3,4,5\n", "expected 2 columns, got 3"),
    "text": ("vy,w\n1,2\nabc,def\n", "not a number"),
    "nan": ("1,2\nnan,3\n", "NaN or infinite value"),
}


@pytest.mark.parametrize(
    "args, msg",
    refusals(
        """
        --dof 4                | unknown --dof 4; choose one of: 2, 3, 5
        --dof two              | Invalid value for '--dof': 'two' is not a model; choose one of: 2, 3, 5
        --road ice             | unknown road 'ice'; choose one of: high, low
        --vehicle truck        | unknown vehicle 'truck'; choose one of: sedan, sedan-balanced
        --arch tpu             | unknown --arch 'tpu'; choose one of: cpu, cuda, vulkan, auto
        --threads 0            | --threads must be >= 1
        --nvy 1                | --nvy must be >= 2
        --nw 0                 | --nw must be >= 2
        --nvy 20000 --nw 20000 | exceeds the limit of 100,000,000
        --vy-range 5:-5        | empty or reversed
        --w-range 0.5:0.5      | w range 0.5:0.5 is empty or reversed
        --vy-range a:b         | --vy-range expects LOW:HIGH (two numbers)
        --dt 0                 | --dt must be > 0
        --dt -0.01             | --dt must be > 0
        --dt 2 --t-end 1       | must not exceed --t-end
        --t-end -1             | --t-end must be > 0
        --t-end 0              | --t-end must be > 0
        --renorm 0             | --renorm must be >= 1
        --log-base 10          | log base must be 'e' or '2'
        --dof 2 --vx0 0        | needs --vx0 > 0
        --dof 2 --vx0 -5       | needs --vx0 > 0
        --set mass=3           | unknown parameter 'mass'
        --set m=heavy          | 'heavy' is not a number
        --set m                | --set expects name=value
        --method euler         | unknown method
        --lsum-min nan         | --lsum-min must be a finite number
        --cmap nope            | unknown colour map 'nope'
        --params missing.toml  | parameter file not found
        --points missing.csv   | points file not found
        """
    ),
)
def test_bad_input_one_line_exit_2(tmp_path, capfd, monkeypatch, args, msg):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r.npz"
    refused(capfd, ["run", *SMALL, *args, "--out", str(out)], msg)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", sorted(TOML_BAD))
def test_bad_parameter_files(tmp_path, capfd, case):
    text, msg = TOML_BAD[case]
    pfile = tmp_path / "p.toml"
    pfile.write_text(text)
    out = tmp_path / "r.npz"
    refused(capfd, ["run", *SMALL, "--params", str(pfile), "--out", str(out)], msg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


@pytest.mark.parametrize("case", sorted(POINTS_BAD))
def test_bad_points_files(tmp_path, capfd, case):
    text, msg = POINTS_BAD[case]
    pts = tmp_path / "p.csv"
    pts.write_text(text)
    out = tmp_path / "r.npz"
    refused(capfd, ["run", "--dof", "5", "--t-end", "0.5", "--points", str(pts), "--out", str(out)], msg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv"]


def test_unwritable_output_directory(tmp_path, capfd):
    refused(capfd, ["run", *SMALL, "--out", str(tmp_path / "missing" / "r.npz")], "output directory does not exist")
    (tmp_path / "afile").write_text("x")
    refused(capfd, ["run", *SMALL, "--out", str(tmp_path / "afile" / "r.npz")], "output directory is not a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write to read-only directories")
def test_read_only_output_directory(tmp_path, capfd):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        refused(capfd, ["run", *SMALL, "--out", str(ro / "r.npz")], "cannot write to output directory")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("command", ["plot", "show"])
def test_plot_and_show_refuse_non_results(tmp_path, capfd, command):
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    other = tmp_path / "other.npz"
    np.savez(other, a=np.arange(3))
    for path, msg in (
        (text, "not a vlyap result file"),
        (other, "not a vlyap result file (no 'meta' entry)"),
        (tmp_path / "missing.npz", "result file not found"),
    ):
        refused(capfd, [command, str(path)], msg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.npz", "other.npz"]


def test_plot_bad_options(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--out", str(out), "--no-figure"]) == 0
    capfd.readouterr()
    for args, msg in (
        (["--out", str(tmp_path / "f.xyz")], "unsupported figure format '.xyz'"),
        (["--out", str(tmp_path / "nodir" / "f.png")], "output directory does not exist"),
        (["--cmap", "nope"], "unknown colour map 'nope'"),
        (["--lle-min", "inf"], "--lle-min must be a finite number"),
    ):
        refused(capfd, ["plot", str(out), *args], msg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]


@pytest.mark.parametrize(
    "args, msg",
    refusals(
        """
        --dof 4                 | unknown --dof 4; choose one of: 2, 3, 5
        --dof 2 --vx-as colour  | vx is fixed in the 2-DOF model
        --dof 3 --vx-as rainbow | unknown --vx-as 'rainbow'; choose one of: none, colour, axis
        --samples 1             | --samples must be between 2 and 5000
        --nvy 100 --nw 100      | more than a readable portrait (2500 at most)
        --nw 1                  | --nw must be >= 2
        --road ice              | unknown road 'ice'
        --dof 2 --vx0 0         | needs --vx0 > 0
        --dt 0                  | --dt must be > 0
        --out ph.jpeg           | unsupported figure format '.jpeg'
        """
    ),
)
def test_phase_bad_input(tmp_path, capfd, monkeypatch, args, msg):
    monkeypatch.chdir(tmp_path)
    refused(capfd, ["phase", "--t-end", "0.5", *args], msg)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, msg",
    refusals(
        """
        --vehicle truck     | unknown vehicle 'truck'
        --road ice          | unknown road 'ice'
        --set zz=1          | unknown parameter 'zz'
        --toml nodir/v.toml | output directory does not exist
        """
    ),
)
def test_params_bad_input(tmp_path, capfd, monkeypatch, args, msg):
    monkeypatch.chdir(tmp_path)
    refused(capfd, ["params", *args], msg)
    assert list(tmp_path.iterdir()) == []


def test_backend_fallback_is_warned_and_recorded(tmp_path, capfd, monkeypatch):
    """Taichi falls back to CPU silently when a GPU backend is missing: the CLI says so on stderr."""
    from vlyap_taichi import backend

    monkeypatch.setattr(backend, "init", lambda arch="cpu", threads=None: "cpu")
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", *SMALL, "--arch", "cuda", "--out", str(out), "--no-figure"]) == 0
    err = capfd.readouterr().err
    assert "vlyap run: warning: asked for --arch cuda, Taichi fell back to cpu" in err
    assert load(out).meta["arch"] == "cpu"
    assert (
        main(["phase", "--nvy", "2", "--nw", "2", "--t-end", "0.1", "--arch", "auto", "--out", str(tmp_path / "p.png")])
        == 0
    )
    assert "--arch auto found no GPU backend; running on cpu" in capfd.readouterr().err


def test_converge_no_figure_writes_the_result_alone(tmp_path, capfd):
    out = tmp_path / "c.npz"
    args = ["converge", "--dof", "2", "--nvy", "2", "--nw", "2", "--t-end", "0.2", "--out", str(out)]
    assert main([*args, "--no-figure"]) == 0
    cap = capfd.readouterr()
    assert json.loads(cap.out)["n_points"] == 4 and ".png" not in cap.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.npz"]
    assert main(args) == 0
    assert f"{out} + {out.with_suffix('.png')}" in capfd.readouterr().err
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_progress_counts_cases():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    bar = progress_printer(False, "sweep", stream=s, unit="cases")
    bar(1.5, 3)
    bar(3, 3)
    assert "1.50/3 cases" in s.getvalue() and "3.00/3 cases" in s.getvalue()


def test_a_horizon_that_is_no_whole_number_of_the_default_step_says_whose_step(tmp_path, capfd):
    """The 5-DOF default exp-midpoint steps by 20 ms; 0.05 s is refused naming that step, and a
    sweep over models whose default methods differ must name its method."""
    out = tmp_path / "r.npz"
    refused(capfd, ["run", "--dof", "5", "--t-end", "0.05", "--out", str(out)], "the output step of exp-midpoint")
    refused(capfd, ["sweep", "--dof", "3,5", "--t-end", "1", "--out", str(tmp_path / "s")], "give --method")
    assert list(tmp_path.iterdir()) == []
