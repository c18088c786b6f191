import json

import numpy as np
import pytest

from vlyap_taichi import compute, load
from vlyap_taichi.grid import Grid, GridError, read_points
from vlyap_taichi.result import ResultError


@pytest.fixture(scope="module")
def small_result():
    return compute(dof=3, road="high", grid=Grid(nvy=4, nw=3), t_end=2.0, snapshot_times=[1.0, 2.0])


def test_schema_shapes(small_result):
    r = small_result
    assert r["spectrum"].shape == (4, 3, 3)
    for k in ("lle", "lsum", "status", "trace_mean", "min_abs_vx", "rk4_steps"):
        assert r[k].shape == (4, 3), k
    assert r["x0"].shape == r["final_state"].shape == (4, 3, 3)
    assert np.array_equal(r["vy"], np.linspace(-10, 10, 4)) and np.array_equal(r["w"], np.linspace(-1, 1, 3))
    assert np.array_equal(r["lle"], r["spectrum"][..., 0])
    assert np.allclose(r["lsum"], r["spectrum"].sum(-1))
    assert np.all(np.diff(r["spectrum"], axis=-1) <= 0)  # descending
    k = len(r["snapshot_t"])
    assert {1.0, 2.0} <= set(r["snapshot_t"].tolist()) and r["snapshot_t"][-1] == 2.0
    assert r["snapshot_spectrum"].shape == (k, 4, 3, 3)
    assert np.array_equal(r["snapshot_spectrum"][-1], r["spectrum"])
    for key in ("lle_slope", "lle_intercept", "neutral"):
        assert r[key].shape == (4, 3), key


def test_meta_records_everything(small_result):
    m = small_result.meta
    for key in (
        "parameters",
        "integrator",
        "dt",
        "t_end",
        "renorm",
        "log_base",
        "arch",
        "version",
        "timings",
        "status_codes",
        "v_eps",
        "initial_frame",
        "model",
        "road",
        "vehicle",
    ):
        assert key in m, key
    assert m["parameters"]["vehicle"]["m"] == pytest.approx(1093.295)
    json.dumps(m)


def test_round_trip(tmp_path, small_result):
    p = small_result.save(tmp_path / "r.npz")
    back = load(p)
    assert back.meta == json.loads(json.dumps(small_result.meta))
    for k, v in small_result.arrays.items():
        assert np.array_equal(back[k], v, equal_nan=True), k
    assert [f.name for f in tmp_path.iterdir()] == ["r.npz"]  # no temporary left behind


def test_points_run_keeps_file_order(tmp_path):
    f = tmp_path / "pts.csv"
    f.write_text("vy,w\n1.0,0.1\n-2.0,0.3\n0.5,-0.2\n")
    r = compute(dof=3, points=f, t_end=1.0)
    assert r["lle"].shape == (3,) and r["x0"][:, :2].tolist() == [[1.0, 0.1], [-2.0, 0.3], [0.5, -0.2]]
    assert np.all(r["x0"][:, 2] == 30.0)


def test_5dof_free_rolling_initial_wheels():
    r = compute(dof=5, points=np.array([[1.0, 0.2]]), t_end=0.01, dt=0.01)
    x = r["x0"][0]
    assert x[3] == pytest.approx(30.0 / 0.344) and x[4] == pytest.approx(30.0 / 0.344)


@pytest.mark.parametrize(
    "text, msg",
    [("", "no points"), ("vy,w\n1,2,3\n", "expected 2 columns"), ("1,2\nfoo,3\n", "not a number"), ("1,nan\n", "NaN")],
)
def test_bad_points_files(tmp_path, text, msg):
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(GridError, match=msg):
        read_points(f)


def test_not_a_result(tmp_path):
    p = tmp_path / "other.npz"
    np.savez(p, a=np.arange(3))
    with pytest.raises(ResultError, match="not a vlyap result"):
        load(p)
    q = tmp_path / "text.npz"
    q.write_text("hello")
    with pytest.raises(ResultError, match="not a vlyap result"):
        load(q)


def test_outcome_labels_and_region_metrics():
    """2-DOF on the high road (sedan, limit oversteer): a stable core around straight driving and a
    diverged outer region; 3-DOF: the same core recovers, outer points spin round (vx < 0)."""
    from vlyap_taichi.regions import OUTCOME_DIVERGED, OUTCOME_SPUN, OUTCOME_STABLE

    pts = np.array([[0.5, 0.05], [-1.0, -0.1], [-10.0, 1.0], [10.0, -1.0]])
    r2 = compute(dof=2, points=pts, t_end=20.0)
    assert r2["outcome"].tolist() == [OUTCOME_STABLE, OUTCOME_STABLE, OUTCOME_DIVERGED, OUTCOME_DIVERGED]
    assert np.all(r2["lle"][:2] < 0) and np.all(r2["lle"][2:] > 0)
    r3 = compute(dof=3, points=pts, t_end=20.0)
    assert r3["outcome"].tolist() == [OUTCOME_STABLE, OUTCOME_STABLE, OUTCOME_SPUN, OUTCOME_SPUN]
    assert np.all(r3["final_state"][2:, 2] < 0)
    assert r3.meta["regions"]["n_stable"] == 2 and r3.meta["regions"]["stable_area"] is None
    g = compute(dof=2, grid=Grid(nvy=5, nw=3), t_end=5.0)
    m = g.meta["regions"]
    assert m["stable_area"] == pytest.approx(m["n_stable"] * 5.0 * 1.0)


def test_every_json_writer_is_key_order_independent(tmp_path):
    """The same settings built in two orders (overrides given the other way round) give the same
    bytes from every writer: a run's result file, a sweep's case files, manifest settings and
    sweep.npz, and the JSON encoder itself."""
    from vlyap_taichi import sweep as sw
    from vlyap_taichi.result import json_bytes, npz_bytes

    forward = {"m": 1500.0, "Iz": 2800.0, "lf": 1.2}
    backward = dict(reversed(list(forward.items())))
    assert list(forward) != list(backward)
    assert json_bytes({"b": 1, "a": forward}) == json_bytes({"a": backward, "b": 1})
    assert npz_bytes({}, {"b": 1, "a": forward}) == npz_bytes({}, {"a": backward, "b": 1})

    def run_file(overrides, name):
        r = compute(dof=3, grid=Grid(nvy=3, nw=3), t_end=0.5, overrides=overrides)
        r.meta.update(created="fixed", timings={})
        return r.save(tmp_path / name).read_bytes()

    assert run_file(forward, "f.npz") == run_file(backward, "b.npz")
    dirs = []
    for name, ov in (("f", forward), ("b", backward)):
        spec = sw.make_spec(dof=2, delta="0,0.01", grid=Grid(nvy=3, nw=3), t_end=0.5, overrides=ov)
        dirs.append(sw.run_sweep(spec, tmp_path / name).path.parent)
    f, b = dirs
    assert (f / "sweep.npz").read_bytes() == (b / "sweep.npz").read_bytes()
    assert (f / "cases" / "c00001.npz").read_bytes() == (b / "cases" / "c00001.npz").read_bytes()
    raw = [(d / "manifest.json").read_bytes() for d in dirs]
    assert all(r == json_bytes(json.loads(r)) for r in raw)  # written with sorted keys
    assert json.loads(raw[0])["settings"] == json.loads(raw[1])["settings"]
