"""The trajectory-recording kernel (phase portraits) against the Lyapunov kernel's own states."""

import numpy as np
import pytest

from vlyap_taichi.api import model_params
from vlyap_taichi.grid import full_states
from vlyap_taichi.lyapunov import LyapunovRun
from vlyap_taichi.models import DOF2, DOF3, DOF5
from vlyap_taichi.models.evaluate import evaluate
from vlyap_taichi.trajectory import equilibrium_2dof, trajectories


@pytest.mark.parametrize("model", [DOF2, DOF3, DOF5], ids=["2dof", "3dof", "5dof"])
def test_same_states_as_the_lyapunov_kernel(model):
    """Both use the same RK4 step: recorded states equal the Lyapunov run's states at the same times
    (fixed steps in both; the sub-step rule is the rk4_step's own, tested with the kernels)."""
    mp = model_params("sedan", "high", vx=30.0)
    x0 = full_states(np.array([[1.0, 0.1], [-4.0, 0.6], [7.0, -0.8]]), model.n, 30.0, mp)
    dt = 0.002 if model is DOF5 else 0.01
    tr = trajectories(model, x0, mp.vector(), t_end=0.2, dt=dt, every=5, zmax=0.0)
    assert tr.states.shape == (3, round(0.2 / dt) // 5 + 1, model.n) and np.all(tr.status == 0)
    np.testing.assert_allclose(tr.t, np.arange(tr.states.shape[1]) * 5 * dt)
    np.testing.assert_array_equal(tr.states[:, 0], x0)
    run = LyapunovRun(model, x0, mp.vector()[None, :], dt=dt)
    for k in range(1, tr.states.shape[1]):
        run.advance(5)
        np.testing.assert_allclose(tr.states[:, k], run.state(), rtol=1e-13, atol=1e-12)


def test_escape_stops_the_trajectory_with_nan():
    mp = model_params("sedan", "high", vx=30.0)
    x0 = np.array([[10.0, -1.0], [0.5, 0.05]])  # the first diverges (Fig. 6a), the second converges
    tr = trajectories(DOF2, x0, mp.vector(), t_end=5.0, dt=0.01, every=10, escape=100.0)
    assert list(tr.status) == [1, 0]
    assert np.isnan(tr.states[0, -1]).all() and np.isfinite(tr.states[1]).all()
    last = tr.states[0][np.isfinite(tr.states[0, :, 0])][-1]
    assert 50.0 < np.abs(last).max() <= 100.0  # stopped at the last state inside the escape bound
    assert np.abs(tr.states[1, -1]).max() < 1e-3


def test_equilibrium_2dof():
    mp = model_params("sedan", "high", vx=30.0)
    np.testing.assert_allclose(equilibrium_2dof(mp.vector()), [0.0, 0.0], atol=1e-12)
    turn = model_params("sedan", "high", vx=30.0, delta=0.005)
    eq = equilibrium_2dof(turn.vector())
    f, _ = evaluate(DOF2, eq[None, :], turn.vector())
    assert np.abs(f).max() < 1e-8 and eq[1] > 0.01  # a left turn: positive yaw rate
    # trajectories started nearby settle there (a stable steady turn)
    tr = trajectories(DOF2, eq[None, :] + [[0.2, 0.02]], turn.vector(), t_end=10.0, dt=0.01, every=100)
    np.testing.assert_allclose(tr.states[0, -1], eq, atol=1e-6)
    # past the saddle-node (paper, Ono et al.): no steady turn
    assert equilibrium_2dof(model_params("sedan", "high", vx=30.0, delta=0.05).vector()) is None
