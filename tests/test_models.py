"""Each model's Taichi f against the independent NumPy twin, and its J against finite differences."""

import numpy as np
import pytest
from reference.vehicle_numpy import RHS, fd_jacobian

from vlyap_taichi.api import model_params
from vlyap_taichi.models import VEHICLE_MODELS
from vlyap_taichi.models.evaluate import evaluate

N = 1200


def random_states(dof, rng, n=N):
    """Random states covering the grid and beyond, vx of both signs, wheel slip of both signs."""
    vy = rng.uniform(-12, 12, n)
    w = rng.uniform(-1.5, 1.5, n)
    if dof == 2:
        return np.stack([vy, w], axis=1)
    vx = rng.uniform(2.0, 45.0, n) * rng.choice([-1.0, 1.0], n)
    X = [vy, w, vx]
    if dof == 5:
        Re = 0.344
        for _ in range(2):
            X.append(vx / Re * (1.0 + rng.uniform(-0.3, 0.3, n)))
    return np.stack(X, axis=1)


def away_from_kinks(dof, X, mp, margin=1e-3):
    """Drop states within ``margin`` of a sgn/max kink (where J is not defined)."""
    v = mp.vehicle.values
    keep = np.ones(len(X), bool)
    if dof >= 3:
        vxf = X[:, 2] * np.cos(mp.delta) + (X[:, 0] + v["lf"] * X[:, 1]) * np.sin(mp.delta)
        keep &= (np.abs(vxf) > 0.1) & (np.abs(X[:, 2]) > 0.1)
    if dof == 5:
        for k, vv in ((3, vxf), (4, X[:, 2])):
            u = np.abs(X[:, k] * v["Re"])
            keep &= np.abs(u - np.abs(vv)) > margin * np.maximum(u, 1.0)
    return X[keep]


@pytest.mark.parametrize("dof", [2, 3, 5])
@pytest.mark.parametrize("road", ["high", "low"])
@pytest.mark.parametrize("delta", [0.0, 0.04])
def test_rhs_matches_numpy_twin(dof, road, delta):
    mp = model_params("sedan", road, delta=delta, vx=30.0)
    X = random_states(dof, np.random.default_rng(dof * 10 + len(road)))
    F, _ = evaluate(VEHICLE_MODELS[dof], X, mp.vector())
    ref = RHS[dof](X, mp)
    scale = np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max(axis=0))
    assert np.max(np.abs(F - ref) / scale) <= 1e-12


@pytest.mark.parametrize("dof", [2, 3, 5])
@pytest.mark.parametrize("road", ["high", "low"])
def test_jacobian_matches_finite_differences(dof, road):
    mp = model_params("sedan", road, delta=0.03, vx=30.0)
    X = away_from_kinks(dof, random_states(dof, np.random.default_rng(7 + dof), 2000), mp)
    assert len(X) >= 1000
    _, J = evaluate(VEHICLE_MODELS[dof], X, mp.vector())
    Jfd = fd_jacobian(RHS[dof], X, mp)
    # relative to the size of each Jacobian row (entries that are zero by structure stay zero)
    scale = np.maximum(np.abs(Jfd).max(axis=2, keepdims=True), 1e-9)
    err = np.abs(J - Jfd) / scale
    assert np.quantile(err, 1.0) <= 1e-6, np.unravel_index(np.argmax(err), err.shape)


@pytest.mark.parametrize("dof", [2, 3, 5])
@pytest.mark.parametrize("road", ["high", "low"])
def test_declared_jacobian_zeros_are_zero_at_every_state(dof, road):
    """The entries a model declares zero at every state (left out of J Q) are zero in its J and in
    the NumPy twin's finite differences, kinks and low speeds included."""
    model = VEHICLE_MODELS[dof]
    assert bool(model.jacobian_zeros) == (dof == 5)  # the wheels' mutual independence
    mp = model_params("sedan", road, delta=0.03, vx=30.0)
    rng = np.random.default_rng(11 + dof)
    X = np.concatenate([random_states(dof, rng, 1500), 1e-3 * random_states(dof, rng, 500)])
    _, J = evaluate(model, X, mp.vector())
    Jfd = fd_jacobian(RHS[dof], X, mp)
    for a, c in model.jacobian_zeros:
        assert np.all(J[:, a, c] == 0.0) and np.all(Jfd[:, a, c] == 0.0), (a, c)
    assert np.abs(J).max() > 1.0


def test_jacobian_with_low_speed_floor():
    """With v_eps > 0 the Jacobian stays exact below the floor (vx and wheel speeds small)."""
    mp = model_params("sedan", "low", v_eps=0.5, vx=30.0)
    rng = np.random.default_rng(3)
    n = 3000
    vx = rng.uniform(-0.45, 0.45, n)
    X = np.stack(
        [
            rng.uniform(-0.4, 0.4, n),
            rng.uniform(-0.5, 0.5, n),
            vx,
            rng.uniform(-1.2, 1.2, n),
            rng.uniform(-1.2, 1.2, n),
        ],
        axis=1,
    )
    X = X[(np.abs(np.abs(X[:, 2]) - 0.5) > 1e-3) & (np.abs(X[:, 2]) > 1e-3)]
    u = np.abs(X[:, 3:5] * 0.344)
    X = X[np.all(np.abs(u - 0.5) > 1e-3, axis=1)]
    model = VEHICLE_MODELS[5]
    F, J = evaluate(model, X, mp.vector())
    assert np.max(np.abs(F - RHS[5](X, mp)) / np.maximum(np.abs(F), 1.0)) <= 1e-12
    Jfd = fd_jacobian(RHS[5], X, mp, rel=1e-7)
    scale = np.maximum(np.abs(Jfd).max(axis=2, keepdims=True), 1e-9)
    ok = np.abs(J - Jfd) / scale <= 1e-6
    assert ok.mean() >= 0.999  # all but states within one FD step of the max() kinks


def test_straight_driving_is_an_equilibrium():
    for dof, x in ((2, [0.0, 0.0]), (3, [0.0, 0.0, 30.0])):
        mp = model_params("sedan", "high", vx=30.0)
        F, J = evaluate(VEHICLE_MODELS[dof], np.array([x]), mp.vector())
        assert np.all(F == 0.0)
        if dof == 3:  # neutral direction along vx: the third column of J is zero
            assert np.all(J[0, :, 2] == 0.0)
