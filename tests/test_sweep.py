"""Sweeps: value parsing, one launch over cases x points equal to separate runs, metrics, resume
bit for bit, refusal of a changed parameter set, the CLI, figures, NetCDF and the GPU (Dask: test_sweep_cluster.py)."""

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import refusals, refused
from vlyap_taichi.cli.main import main

import vlyap_taichi
import vlyap_taichi._version
import vlyap_taichi.study  # noqa: F401  (the CLI's error path imports it; loaded before a test patches the version it binds)
from vlyap_taichi import compute
from vlyap_taichi import sweep as sw
from vlyap_taichi.api import InputError, get_integrator, get_model
from vlyap_taichi.grid import Grid
from vlyap_taichi.models import VEHICLE_MODELS
from vlyap_taichi.sweep import run as sweep_run

TINY = Grid(nvy=4, nw=3)
TINY_CLI = ["--nvy", "4", "--nw", "3", "--t-end", "0.5"]


def small_spec(**kw):
    args = dict(dof=3, road="high", vx0="20,30", delta="0:0.02:2", grid=TINY, t_end=0.5)
    args.update(kw)
    return sw.make_spec(**args)


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# -- parsing ------------------------------------------------------------------------------------


def test_parse_values():
    assert sw.parse_values("0:0.08:5", "delta") == pytest.approx((0.0, 0.02, 0.04, 0.06, 0.08))
    assert sw.parse_values("20, 30,40", "vx0") == (20.0, 30.0, 40.0)
    assert sw.parse_values("0.01", "delta") == (0.01,)
    assert sw.parse_values("0.01:0.01:1", "delta") == (0.01,)
    assert sw.parse_values([1, 2], "vx0") == (1.0, 2.0)
    assert sw.parse_dofs("2,5") == (2, 5) and sw.parse_names("high, low", "road") == ("high", "low")


@pytest.mark.parametrize(
    "text, msg",
    [
        ("", "is empty"),
        ("0:1", "START:STOP:COUNT"),
        ("0:1:2:3", "START:STOP:COUNT"),
        ("0:1:0", "COUNT must be >= 1"),
        ("0:1:-2", "COUNT must be >= 1"),
        ("0:1:x", "COUNT must be a whole number"),
        ("0:1:2.5", "COUNT must be a whole number"),
        ("0:1:1", "COUNT 1"),
        ("0.1:0.1:3", "empty range"),
        ("a:1:3", "'a' is not a number"),
        ("1,,2", "empty item"),
        ("1,x", "'x' is not a number"),
        ("1,1", "twice"),
        ("nan", "finite"),
    ],
)
def test_parse_values_refuses(text, msg):
    with pytest.raises(sw.SweepError, match=msg):
        sw.parse_values(text, "delta")


# -- numerics -----------------------------------------------------------------------------------


def test_one_launch_equals_separate_runs_bit_for_bit(tmp_path):
    """Each case of a batched launch is bit-identical to `compute` on that case alone."""
    spec = small_spec()
    res = sw.run_sweep(spec, tmp_path / "s")
    assert res.chunk_cases == {3: 4} and res.computed == [0, 1, 2, 3]
    ds = res.dataset
    assert ds["lle"].shape == (1, 1, 1, 2, 2, 4, 3) and ds["spectrum"].shape == (1, 1, 1, 2, 2, 4, 3, 3)
    assert ds.meta["dims"]["spectrum"] == ["vehicle", "dof", "road", "vx0", "delta", "vy", "w", "exponent"]
    assert ds.meta["swept"] == ["vx0", "delta"]
    assert np.array_equal(ds["delta"], [0.0, 0.02]) and np.array_equal(ds["vx0"], [20.0, 30.0])
    for c in spec.cases:
        one = compute(dof=3, road="high", vx0=c.vx0, delta=c.delta, grid=TINY, t_end=0.5)
        keys = ("spectrum", "lle", "lsum", "status", "trace_mean", "x0", "final_state", "outcome", "rk4_steps")
        for key in (*keys, "lle_slope", "lle_intercept", "neutral", "came_to_rest"):
            assert np.array_equal(ds[key][c.pos], one[key], equal_nan=True), (c, key)
        for k in ("stable_area", "stable_fraction", "n_stable"):
            assert ds[k][c.pos] == one.meta["regions"][k]
    assert sw.load_sweep(tmp_path / "s").meta == json.loads(json.dumps(ds.meta))


def test_mixed_dofs_grouped_and_padded(tmp_path):
    """2- and 5-DOF in one sweep: one launch per DOF; vector arrays padded with NaN."""
    with pytest.raises(InputError, match="default methods differ"):  # rk4-rho and exp-midpoint
        sw.make_spec(dof="2,5", road="low", vx0=25, delta="0,0.01", grid=TINY, t_end=0.02, dt=0.001)
    spec = sw.make_spec(
        dof="2,5", road="low", vx0=25, delta="0,0.01", grid=TINY, t_end=0.02, dt=0.001, method="rk4-rho"
    )
    assert sw.plan_chunks(spec, range(4), 8) == [[0, 1], [2, 3]]
    ds = sw.run_sweep(spec, tmp_path / "m", chunk_cases=8).dataset
    spec2 = ds["spectrum"][0]  # (dof, road, vx0, delta, vy, w, 5)
    assert np.all(np.isnan(spec2[0, ..., 2:])) and np.all(np.isfinite(spec2[0, ..., :2]))
    assert np.all(np.isfinite(spec2[1]))
    one = compute(dof=5, road="low", vx0=25, delta=0.01, grid=TINY, t_end=0.02, dt=0.001, method="rk4-rho")
    assert np.array_equal(ds["spectrum"][0, 1, 0, 0, 1], one["spectrum"])
    assert np.array_equal(ds["x0"][0, 1, 0, 0, 1], one["x0"])  # free-rolling wheels follow delta


def test_chunk_size_bounded_by_memory():
    assert sw.auto_chunk_cases(4131, 3, "cpu", memory=16 << 30) == 65_536 // 4131  # 15 paper grids per launch
    assert sw.auto_chunk_cases(4131, 3, "cuda", memory=16 << 30) == 4_194_304 // 4131
    small = 40 * 4131 * sw.bytes_per_point(5)  # a quarter of it holds 10 cases
    assert sw.auto_chunk_cases(4131, 5, "cuda", memory=small) == 10
    assert sw.auto_chunk_cases(4131, 5, "cuda", memory=1000) == 1  # never less than one case
    spec = small_spec()
    assert sw.plan_chunks(spec, [0, 1, 2, 3], 3) == [[0, 1, 2], [3]]


def test_vanishing_delta():
    assert sw.vanishing_delta([0.0, 0.01, 0.02, 0.03], [50, 10, 0, 0]) == (0.02, 0.01)
    assert sw.vanishing_delta([0.03, 0.0, 0.02, 0.01], [0, 50, 0, 10]) == (0.02, 0.01)  # any order
    assert all(np.isnan(sw.vanishing_delta([0.0, 0.01], [5, 3])))
    assert all(np.isnan(sw.vanishing_delta([0.0, 0.01], [0, 0])))


def test_metrics_inside_outside(tmp_path):
    spec = sw.make_spec(dof=2, road="high", vx0=30, delta="0,0.03", grid=Grid(nvy=9, nw=5), t_end=20.0)
    ds = sw.run_sweep(spec, tmp_path / "d").dataset
    n = ds["n_stable"][0, 0, 0, 0]
    assert 0 < n[0] < 45 and n[1] == 0  # stable region at delta = 0, gone by 0.03 rad
    assert ds["delta_vanish"][0, 0, 0, 0] == 0.03 and ds["delta_last_stable"][0, 0, 0, 0] == 0.0
    assert ds["stable_area"][0, 0, 0, 0, 0] == pytest.approx(n[0] * spec.grid.cell_area)
    lle, lab = ds["lle"][0, 0, 0, 0, 0], ds["outcome"][0, 0, 0, 0, 0]
    assert ds["lle_median_stable"][0, 0, 0, 0, 0] == np.median(lle[lab == 0])
    assert ds["lle_median_stable"][0, 0, 0, 0, 0] < 0 < ds["lle_median_unstable"][0, 0, 0, 0, 0]
    assert np.isnan(ds["lle_median_stable"][0, 0, 0, 0, 1])


# -- resume -------------------------------------------------------------------------------------


def test_resume_after_interruption_is_bit_identical(tmp_path):
    spec = small_spec()
    full = sw.run_sweep(spec, tmp_path / "full", chunk_cases=2)
    calls = []

    def interrupt(done, total):
        calls.append(done)
        if done > 2:  # inside the second chunk, before it is stored
            raise KeyboardInterrupt

    out = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(spec, out, chunk_cases=2, progress=interrupt)
    assert sorted(p.name for p in (out / "cases").iterdir()) == ["c00000.npz", "c00001.npz"]
    assert not (out / "sweep.npz").exists()
    man = json.loads((out / "manifest.json").read_text())
    assert [c["done"] for c in man["cases"]] == [True, True, False, False]
    # a killed writer leaves a temporary file; a damaged case file is recomputed
    (out / "cases" / ".c00002.npz.abc.tmp").write_bytes(b"partial")
    (out / "cases" / "c00001.npz").write_bytes(b"damaged")
    again = sw.run_sweep(spec, out, chunk_cases=3)
    assert again.reused == [0] and again.computed == [1, 2, 3]
    assert sha(out / "sweep.npz") == sha(full.path)
    # once complete, a rerun computes nothing and rewrites the same bytes
    third = sw.run_sweep(spec, out)
    assert third.computed == [] and sha(out / "sweep.npz") == sha(full.path)
    assert json.loads((out / "manifest.json").read_text())["complete"] is True


def test_changed_parameters_refused(tmp_path):
    out = tmp_path / "s"
    sw.run_sweep(small_spec(), out)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    with pytest.raises(sw.SweepError, match=r"was started with delta = \[0.0, 0.02\]; this run has \[0.0, 0.04\]"):
        sw.SweepDir.open(out, small_spec(delta="0:0.04:2"))
    with pytest.raises(sw.SweepError, match="was started with t_end = 0.5; this run has 1.0"):
        sw.SweepDir.open(out, small_spec(t_end=1.0))
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("x")
    with pytest.raises(sw.SweepError, match="not empty and holds no sweep"):
        sw.SweepDir.open(tmp_path / "other", small_spec())


def _snapshot(directory):
    """Every file under ``directory`` with its bytes and modification time."""
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(directory.rglob("*")) if p.is_file()}


def _changed(value):
    """A different value of the same type (for each Integrator field)."""
    if isinstance(value, str):
        return value + "-x"
    if isinstance(value, bool):  # pragma: no cover - no bool field today
        return not value
    return value * 2 + 1


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """A finished 3 x 3-point, 0.1 s sweep with the default method and its spec."""
    spec = sw.make_spec(dof=3, vx0=30, delta=0, grid=Grid(nvy=3, nw=3), t_end=0.1)
    out = tmp_path_factory.mktemp("fp") / "s"
    sw.run_sweep(spec, out)
    return spec, out


def test_fingerprint_has_every_integrator_field(tiny_sweep):
    """Each field of the integrator, changed alone, changes the fingerprint; resuming is refused
    with that field's dotted key and its old and new value; nothing in DIR changes."""
    spec, out = tiny_sweep
    base = spec.run.integrator
    before = _snapshot(out)
    fields = dataclasses.fields(base)
    assert {f.name for f in fields} <= set(spec.settings()["integrator"])
    for f in fields:
        old = getattr(base, f.name)
        changed = dataclasses.replace(base, **{f.name: _changed(old)})
        other = dataclasses.replace(spec, run=dataclasses.replace(spec.run, integrator=changed))
        assert other.settings()["integrator"][f.name] == _changed(old), f.name
        assert other.fingerprint() != spec.fingerprint(), f.name
        with pytest.raises(sw.SweepError) as exc:
            sw.SweepDir.open(out, other)
        msg = str(exc.value)
        assert f"was started with integrator.{f.name} = " in msg and "(use --restart to discard it)" in msg, msg
        assert len(msg.splitlines()) == 1 and " and vlyap " not in msg  # same version: not named
    assert _snapshot(out) == before
    sw.SweepDir.open(out, dataclasses.replace(spec, run=dataclasses.replace(spec.run, integrator=base)))  # resumes


def test_refusal_names_key_values_and_versions(tiny_sweep, monkeypatch):
    spec, out = tiny_sweep
    base = spec.run.integrator
    monkeypatch.setattr(vlyap_taichi._version, "__version__", "9.9.9")
    slower = dataclasses.replace(
        spec, run=dataclasses.replace(spec.run, integrator=dataclasses.replace(base, v_slow=1.5))
    )
    with pytest.raises(sw.SweepError) as exc:
        sw.SweepDir.open(out, slower)
    assert str(exc.value) == (
        f"sweep {out} was started with integrator.v_slow = {base.v_slow} and vlyap {vlyap_taichi.__version__}; "
        "this run has 1.5 and 9.9.9 (use --restart to discard it)"
    )
    with pytest.raises(sw.SweepError, match=r"started with vlyap \S+; this run has 9.9.9 \(use --restart"):
        sw.SweepDir.open(out, spec)  # the version alone
    monkeypatch.undo()
    two = dataclasses.replace(
        spec, run=dataclasses.replace(spec.run, t_end=0.2, integrator=dataclasses.replace(base, t_cross=3.0))
    )
    both = r"with t_end = 0.1 and integrator.t_cross = 1.0; this run has t_end = 0.2 and integrator.t_cross = 3.0 \("
    with pytest.raises(sw.SweepError, match=both):
        sw.SweepDir.open(out, two)


@pytest.mark.parametrize("name", ["zmax_factor", "rho_min"])
def test_fingerprint_has_model_numbers(tiny_sweep, monkeypatch, name):
    spec, out = tiny_sweep
    model = get_model(3)
    assert spec.settings()["model"]["3"][name] == getattr(model, name)
    fp = spec.fingerprint()
    monkeypatch.setitem(VEHICLE_MODELS, 3, dataclasses.replace(model, **{name: getattr(model, name) + 0.25}))
    assert spec.fingerprint() != fp
    with pytest.raises(sw.SweepError, match=rf"was started with model\.3\.{name} = "):
        sw.SweepDir.open(out, spec)


def test_setting_differences_dotted_keys():
    old = {"vehicle": [{"label": "sedan", "values": {"m": 1.0, "a": 2.0}}], "vx0": [20.0], "road": [{"name": "high"}]}
    new = {
        "vehicle": [{"label": "sedan", "values": {"m": 1.5, "a": 2.0}}],
        "vx0": [20.0, 30.0],
        "road": [{"name": "low"}],
    }
    assert sw.setting_differences(old, new) == [
        ("vehicle.sedan.values.m", 1.0, 1.5),
        ("vx0", [20.0], [20.0, 30.0]),
        ("road", [{"name": "high"}], [{"name": "low"}]),
    ]
    msg = sw.mismatch_message(Path("D"), old | {"version": "1"}, new | {"version": "1"})
    assert 'road = ["high"]' in msg and 'road = ["low"]' in msg and " vlyap " not in msg


def test_cli_resume_refused_then_restart(tmp_path, capfd, monkeypatch):
    """`vlyap sweep` on a DIR started by another version: one line, exit 2, DIR untouched;
    `--restart` discards the old sweep's files (only those) and computes every case again."""
    out = tmp_path / "s"
    args = ["sweep", "--vx0", "30", "--delta", "0,0.01", "--nvy", "3", "--nw", "3", "--t-end", "0.1", "--out", str(out)]
    assert main(args) == 0
    mine = [out / "notes.txt", out / "cases" / "keep.txt", out / "figures" / "keep.png"]
    for p in mine:
        p.write_text("mine")
    capfd.readouterr()
    before = _snapshot(out)
    old_version = vlyap_taichi.__version__
    monkeypatch.setattr(vlyap_taichi._version, "__version__", "9.9.9")
    assert main(args) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert err == [
        f"vlyap: error: sweep {out} was started with vlyap {old_version}; this run has 9.9.9 "
        "(use --restart to discard it)"
    ]
    assert _snapshot(out) == before
    (out / "cases" / ".c00001.npz.abc.tmp").write_bytes(b"partial")
    assert main([*args, "--restart", "--no-figures"]) == 0
    assert "2 cases (2 computed, 0 reused)" in capfd.readouterr().err
    assert all(p.read_text() == "mine" for p in mine)
    left = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert left == {"notes.txt", "cases/keep.txt", "figures/keep.png", "manifest.json", "sweep.npz"} | {
        "cases/c00000.npz",
        "cases/c00001.npz",
    }
    assert sw.load_sweep(out).meta["settings"]["version"] == "9.9.9"
    assert json.loads((out / "manifest.json").read_text())["version"] == "9.9.9"
    # the same settings again with --restart: nothing reused (and so from Python)
    assert main([*args, "--restart", "--no-figures"]) == 0
    assert "(2 computed, 0 reused)" in capfd.readouterr().err
    digest = sha(out / "sweep.npz")
    spec = sw.make_spec(dof=3, vx0=30, delta="0,0.01", grid=Grid(nvy=3, nw=3), t_end=0.1)
    assert sw.run_sweep(spec, out, restart=True).computed == [0, 1] and sha(out / "sweep.npz") == digest
    # --restart never clears a directory that holds no sweep
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "sweep.npz").write_text("not ours")
    assert main([*args[:-1], str(tmp_path / "other"), "--restart"]) == 2
    assert "holds no sweep" in capfd.readouterr().err
    assert (tmp_path / "other" / "sweep.npz").read_text() == "not ours"


# -- CLI ----------------------------------------------------------------------------------------


def test_cli_sweep_table_dataset_figures(tmp_path, capfd):
    out = tmp_path / "study"
    common = ["sweep", "--dof", "2", "--road", "high,low", "--vx0", "30", *TINY_CLI, "--out", str(out)]
    args = [*common, "--delta", "0:0.03:2"]
    assert main(args) == 0
    cap = capfd.readouterr()
    lines = cap.out.strip().splitlines()
    assert lines[0].split()[:5] == ["vehicle", "dof", "road", "vx0", "delta"] and "m/s*rad/s" in lines[1]
    assert len([ln for ln in lines if ln.startswith("sedan")]) == 4
    assert "2-DOF 4 case(s) = 48 points" in cap.err and "4 cases (4 computed, 0 reused)" in cap.err
    ds = sw.load_sweep(out)
    assert ds["lle"].shape == (1, 1, 2, 1, 2, 4, 3) and list(ds["road"]) == ["high", "low"]
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert figs == ["lle-maps-sedan-2dof-high.png", "lle-maps-sedan-2dof-low.png", "stable-area.png"]
    assert all((out / "figures" / f).read_bytes()[:4] == b"\x89PNG" for f in figs)
    # rerun: nothing to compute, same dataset
    digest = sha(out / "sweep.npz")
    assert main([*args, "--no-figures"]) == 0
    assert "(0 computed, 4 reused)" in capfd.readouterr().err and sha(out / "sweep.npz") == digest
    # a different parameter set under the same DIR: one line, exit 2, nothing touched
    assert main([*common, "--delta", "0:0.05:2"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was started with delta = [0.0, 0.03]; this run has [0.0, 0.05]" in err[0]
    assert sha(out / "sweep.npz") == digest


@pytest.mark.parametrize(
    "args, msg",
    refusals(
        """
        --delta 0:0.1      | START:STOP:COUNT
        --delta 0:0.1:0    | COUNT must be >= 1
        --delta ''         | is empty
        --vx0 20,,30       | empty item
        --vx0 fast         | not a number
        --dof 2,4          | unknown --dof 4
        --dof two          | not a whole number
        --road high,ice    | unknown road 'ice'
        --road high,high   | twice
        --vehicle truck    | unknown vehicle 'truck'
        --delta 0,1.6      | |delta| < pi/2
        --dof 2 --vx0 0,10 | needs --vx0 > 0
        --set delta=0.1    | not allowed in a sweep
        --nvy 1            | --nvy must be >= 2
        --dt 0             | --dt must be > 0
        --chunk-cases 0    | --chunk-cases must be >= 1
        --arch tpu         | unknown --arch
        --method euler     | unknown method
        """
    ),
)
def test_cli_bad_input_one_line_exit_2(tmp_path, capfd, args, msg):
    out = tmp_path / "s"
    refused(capfd, ["sweep", *TINY_CLI, *args, "--out", str(out)], msg)
    assert list(tmp_path.iterdir()) == []


def test_cli_unwritable_out(tmp_path, capfd):
    assert main(["sweep", *TINY_CLI, "--out", str(tmp_path / "missing" / "s")]) == 2
    assert "parent does not exist" in capfd.readouterr().err
    (tmp_path / "f").write_text("")
    assert main(["sweep", *TINY_CLI, "--out", str(tmp_path / "f")]) == 2
    assert "is not a directory" in capfd.readouterr().err
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        assert main(["sweep", *TINY_CLI, "--out", str(ro / "s")]) == 2
        assert "permission denied" in capfd.readouterr().err


def test_cli_interrupt_exit_130_keeps_finished_cases(tmp_path, capfd, monkeypatch):
    real = sweep_run.compute_cases
    calls = []

    def flaky(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_run, "compute_cases", flaky)
    out = tmp_path / "s"
    args = ["sweep", "--delta", "0,0.01,0.02", *TINY_CLI, "--chunk-cases", "1", "--no-figures", "--out", str(out)]
    assert main(args) == 130
    assert "1 of 3 cases are stored" in capfd.readouterr().err
    monkeypatch.setattr(sweep_run, "compute_cases", real)
    assert main(args) == 0
    assert "(2 computed, 1 reused)" in capfd.readouterr().err


# -- optional extras ----------------------------------------------------------------------------


def test_netcdf_round_trip(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("netCDF4")
    res = sw.run_sweep(small_spec(), tmp_path / "s", netcdf=True)
    ds = xr.open_dataset(tmp_path / "s" / "sweep.nc")
    assert ds["lle"].dims == ("vehicle", "dof", "road", "vx0", "delta", "vy", "w")
    assert np.array_equal(ds["lle"].values, res.dataset["lle"], equal_nan=True)
    assert ds["stable_area"].attrs["units"] == "m/s*rad/s"
    assert json.loads(ds.attrs["meta"])["format"] == "vlyap-sweep"
    ds.close()


_GPU_SCRIPT = """
import sys
from vlyap_taichi import backend, sweep as sw
from vlyap_taichi.grid import Grid
if backend.init("cuda") != "cuda":
    sys.exit(77)
spec = sw.make_spec(dof="2,3", road="high", vx0="20,30", delta="0:0.02:3", grid=Grid(nvy=9, nw=7), t_end=5.0)
sw.run_sweep(spec, sys.argv[1], arch="cuda")
"""


@pytest.mark.gpu
@pytest.mark.skipif(shutil.which("nvidia-smi") is None, reason="needs an NVIDIA GPU")
def test_cuda_sweep_matches_cpu(tmp_path):
    """`--arch cuda` on a small sweep agrees with the CPU to 1e-9 relative (float64)."""
    proc = subprocess.run([sys.executable, "-c", _GPU_SCRIPT, str(tmp_path / "gpu")], capture_output=True, text=True)
    if proc.returncode == 77:
        pytest.skip("Taichi could not start on CUDA")
    assert proc.returncode == 0, proc.stderr
    spec = sw.make_spec(dof="2,3", road="high", vx0="20,30", delta="0:0.02:3", grid=Grid(nvy=9, nw=7), t_end=5.0)
    cpu = sw.run_sweep(spec, tmp_path / "cpu").dataset
    gpu = sw.load_sweep(tmp_path / "gpu")
    assert gpu.meta["arch"] == ["cuda"]
    for key in ("spectrum", "lsum", "trace_mean", "final_state"):
        a, b = cpu[key], gpu[key]
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        ok = np.isfinite(a)
        assert np.all(np.abs(a[ok] - b[ok]) <= 1e-9 * np.maximum(np.abs(a[ok]), 1.0)), key
    assert np.array_equal(cpu["outcome"], gpu["outcome"])


def test_refusal_of_another_method_names_the_method_only(tiny_sweep):
    """Another method differs in every parameter of the old one: the line names the method alone."""
    spec, out = tiny_sweep
    other = dataclasses.replace(spec, run=dataclasses.replace(spec.run, integrator=get_integrator("rk4")))
    with pytest.raises(sw.SweepError) as exc:
        sw.SweepDir.open(out, other)
    assert (
        str(exc.value)
        == f"sweep {out} was started with integrator.name = rk4-rho; this run has rk4 (use --restart to discard it)"
    )


def test_dataset_bytes_do_not_depend_on_the_hash_seed(tmp_path):
    """Every JSON document is written with sorted keys: two processes whose dicts iterate in
    different orders (another PYTHONHASHSEED) write byte-identical datasets and run files."""
    code = (
        "import sys; from vlyap_taichi.cli.main import main; "
        "sys.exit(main(['sweep', '--dof', '2', '--delta', '0,0.01', '--nvy', '3', '--nw', '3', '--t-end', '0.5', "
        "'--no-figures', '--quiet', '--out', sys.argv[1]]) or main(['run', '--dof', '3', '--nvy', '3', '--nw', '3', "
        "'--t-end', '0.5', '--no-figure', '--quiet', '--out', sys.argv[1] + '.npz']))"
    )
    digests = []
    for seed in ("1", "2"):
        out = tmp_path / f"s{seed}"
        env = dict(os.environ, PYTHONHASHSEED=seed)
        # cwd outside the checkout: `-c` puts the cwd first on sys.path, where the source tree has no vlyap_taichi.cli
        p = subprocess.run(
            [sys.executable, "-c", code, str(out)], env=env, cwd=tmp_path, capture_output=True, text=True
        )
        assert p.returncode == 0, p.stderr[-2000:]
        raw = str(np.load(str(out) + ".npz")["meta"])  # a run file has its creation time: keys sorted
        assert raw == json.dumps(json.loads(raw), sort_keys=True)
        digests.append(hashlib.sha256((out / "sweep.npz").read_bytes()).hexdigest())
    assert digests[0] == digests[1]
