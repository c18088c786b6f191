"""The integration settings as one value: its record is what a run's meta keeps and what a
sweep's fingerprint is made of, and every field of it shows in the record."""

import dataclasses

import numpy as np
import pytest

from vlyap_taichi import compute
from vlyap_taichi import sweep as sw
from vlyap_taichi._version import __version__
from vlyap_taichi.api import RUN_DEFAULTS, InputError, get_integrator, get_model, run_settings
from vlyap_taichi.grid import Grid
from vlyap_taichi.settings import Settings


def test_record_is_run_meta_and_sweep_settings():
    grid = Grid(nvy=2, nw=2)
    rec = compute(dof=3, grid=grid, t_end=0.1, initial_frame_kind="random").meta["settings"]
    spec = sw.make_spec(dof=3, grid=grid, t_end=0.1, initial_frame="random:0")
    assert rec == spec.run.record({3: get_model(3)})
    assert {k: spec.settings()[k] for k in rec} == rec
    assert rec["integrator"] == get_integrator("rk4-rho").record() and rec["version"] == __version__
    assert rec["initial_frame"] == "random:0" and rec["model"]["3"]["zmax_factor"] == get_model(3).zmax_factor


def test_every_field_shows_in_the_record():
    base = run_settings(**(RUN_DEFAULTS | {"t_end": 1.0}), dofs=3)
    models = {3: get_model(3)}
    other = {
        "t_end": 2.0,
        "dt": 0.02,
        "renorm": 2,
        "integrator": get_integrator("rk4"),
        "log_base": 2.0,
        "frame": ("random", 3),
        "snapshot_times": (0.5,),
        "sum_only": True,
        "saltation": False,
    }
    for f in dataclasses.fields(Settings):
        if f.name == "steps":  # follows from t_end and dt
            continue
        changed = dataclasses.replace(base, **{f.name: other[f.name]})
        assert changed.record(models) != base.record(models), f.name


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"method": "euler"}, "unknown method"),
        ({"dt": 0.0}, "--dt must be > 0"),
        ({"log_base": "10"}, "log base must be"),
        ({"initial_frame": "random:x"}, "initial frame must be"),
        ({"snapshot_times": (5.0,), "t_end": 1.0}, "snapshot time 5 s must lie in"),
    ],
)
def test_run_settings_refuses(kw, msg):
    with pytest.raises(InputError, match=msg):
        run_settings(**(RUN_DEFAULTS | kw), dofs=3)


def test_default_method_and_output_step_follow_the_model():
    """No method given: rk4-rho at 10 ms for the 2-/3-DOF models, exp-midpoint at its own 20 ms
    output step for the 5-DOF model; a given dt or method wins; a sweep over models whose defaults
    differ must name its method."""
    cases = [(2, "rk4-rho", 0.01), (3, "rk4-rho", 0.01), (5, "exp-midpoint", 0.02), ((2, 3), "rk4-rho", 0.01)]
    for dofs, name, dt in cases:
        st = run_settings(**(RUN_DEFAULTS | {"t_end": 1.0}), dofs=dofs)
        assert (st.integrator.name, st.dt, st.steps) == (name, dt, round(1.0 / dt))
    st = run_settings(**(RUN_DEFAULTS | {"t_end": 1.0, "dt": 0.01}), dofs=5)
    assert (st.integrator.name, st.dt) == ("exp-midpoint", 0.01)
    st = run_settings(**(RUN_DEFAULTS | {"t_end": 1.0, "method": "rk4-rho"}), dofs=5)
    assert (st.integrator.name, st.dt) == ("rk4-rho", 0.01)
    with pytest.raises(InputError, match="default methods differ .*give --method"):
        run_settings(**(RUN_DEFAULTS | {"t_end": 1.0}), dofs=(3, 5))
    with pytest.raises(InputError, match="no method given"):
        run_settings(**(RUN_DEFAULTS | {"t_end": 1.0}))
    with pytest.raises(InputError, match=r"not a whole number of steps dt = 0.02 s \(the output step of exp-midpoint"):
        run_settings(**(RUN_DEFAULTS | {"t_end": 0.05}), dofs=5)


def test_a_5dof_run_without_a_method_records_exp_midpoint_at_its_output_step():
    rec = compute(dof=5, points=np.array([[1.0, 0.2]]), t_end=0.04).meta["settings"]
    assert rec["integrator"] == get_integrator("exp-midpoint").record() and rec["dt"] == 0.02
