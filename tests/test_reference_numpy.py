"""The NumPy twin of the whole algorithm (benchmarks' baseline) against f, finite differences and
the Taichi kernel."""

import numpy as np
import pytest
from reference.lyapunov_numpy import lyapunov, rhs_jac
from reference.vehicle_numpy import RHS, fd_jacobian
from test_models import away_from_kinks, random_states

import vlyap_taichi as vl
from vlyap_taichi.api import model_params


@pytest.mark.parametrize("dof", [2, 3, 5])
@pytest.mark.parametrize("road", ["high", "low"])
def test_numpy_jacobian_matches_finite_differences(dof, road):
    mp = model_params("sedan", road, delta=0.03, vx=30.0)
    X = away_from_kinks(dof, random_states(dof, np.random.default_rng(11 + dof), 2000), mp)
    f, J = rhs_jac(dof, X, mp)
    ref = RHS[dof](X, mp)
    assert np.max(np.abs(f - ref) / np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max(axis=0))) <= 1e-12
    Jfd = fd_jacobian(RHS[dof], X, mp)
    scale = np.maximum(np.abs(Jfd).max(axis=2, keepdims=True), 1e-9)
    assert np.max(np.abs(J - Jfd) / scale) <= 1e-6


def test_numpy_jacobian_with_low_speed_floor():
    mp = model_params("sedan", "low", v_eps=0.5, vx=30.0)
    rng = np.random.default_rng(4)
    X = np.stack([rng.uniform(-0.4, 0.4, 500), rng.uniform(-0.5, 0.5, 500), rng.uniform(0.05, 0.45, 500)], axis=1)
    _, J = rhs_jac(3, X, mp)
    Jfd = fd_jacobian(RHS[3], X, mp, rel=1e-7)
    assert np.max(np.abs(J - Jfd) / np.maximum(np.abs(Jfd).max(axis=2, keepdims=True), 1e-9)) <= 1e-6


@pytest.mark.parametrize("dof", [2, 3, 5])
def test_numpy_lyapunov_matches_kernel(dof):
    """Same algorithm, same numbers: well-conditioned points of the high road agree to 1e-9 1/s."""
    pts = np.array([[1.0, 0.1], [-3.0, 0.2], [0.5, -0.05]])
    res = vl.compute(dof=dof, road="high", points=pts, t_end=2.0, dt=0.01, method="rk4")
    x0 = res["x0"]
    spec, trm, _ = lyapunov(dof, x0, model_params("sedan", "high"), 2.0, 0.01)
    assert np.max(np.abs(-np.sort(-spec, axis=1) - res["spectrum"])) <= 1e-9
    assert np.max(np.abs(trm - res["trace_mean"])) <= 1e-9
