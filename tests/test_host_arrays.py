"""The kernel's arrays on the CPU: NumPy memory handed to the kernel (``lyapunov.HOST_ARRAYS``)
gives every bit of a run on Taichi's device arrays, and what a run hands out is a copy."""

import numpy as np
import pytest

from vlyap_taichi import compute, lyapunov
from vlyap_taichi.api import get_integrator, get_model, model_params
from vlyap_taichi.grid import Grid, full_states
from vlyap_taichi.lyapunov import LyapunovRun


def arrays(result):
    """Every array of a result, and its metadata without the clock."""
    meta = {k: v for k, v in result.meta.items() if k not in ("created", "timings")}
    return {k: np.asarray(v) for k, v in result.arrays.items()}, meta


@pytest.mark.parametrize(
    "dof, method, delta",
    [(2, "rk4", 0.0), (3, "rk4-rho", 0.02), (5, "exp-midpoint", 0.0)],
)
def test_numpy_memory_gives_the_bits_of_device_arrays(dof, method, delta, monkeypatch):
    kw = dict(dof=dof, road="low", grid=Grid(nvy=5, nw=4), t_end=0.4, method=method, delta=delta)
    on_host, meta_host = arrays(compute(**kw))
    monkeypatch.setattr(lyapunov, "HOST_ARRAYS", False)
    on_device, meta_device = arrays(compute(**kw))
    assert on_host.keys() == on_device.keys() and meta_host == meta_device
    for k in on_host:
        assert on_host[k].dtype == on_device[k].dtype and on_host[k].tobytes() == on_device[k].tobytes(), k


def test_what_a_run_hands_out_is_a_copy():
    model = get_model(3)
    mp = model_params("sedan", "high")
    x0 = full_states(Grid(nvy=3, nw=2).points(), 3, 30.0, mp)
    run = LyapunovRun(model, x0, mp.vector()[None, :], dt=0.01, integrator=get_integrator("rk4"))
    assert isinstance(run._x, np.ndarray)  # the CPU: NumPy memory, not a device array
    run.advance(3)
    x, status = run.state(), run.status()
    x[:] = np.nan
    status[:] = 7
    assert np.isfinite(run.state()).all() and (run.status() == 0).all()
    run.advance(2)
    assert np.isfinite(run.state()).all() and run.snapshot().t == pytest.approx(0.05)
