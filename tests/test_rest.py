"""The exact propagator at rest (``rk4-rho``'s ``exact_at_rest``): at an equilibrium every output
step's tangent map is e^{J dt} (checked against products of an eigen-decomposition exponential
from the run's own frame), lanes that never rest are unchanged bit for bit, and cars that come
to rest keep their exponents at about half the steps."""

import dataclasses

import numpy as np
import pytest
import taichi as ti
from test_exp_midpoint import eig_expm, rotation

from vlyap_taichi.api import compute, model_params
from vlyap_taichi.engine.expm import make_expm_compact
from vlyap_taichi.lyapunov import LyapunovRun
from vlyap_taichi.models import VEHICLE_MODELS, linear_model
from vlyap_taichi.models.evaluate import evaluate
from vlyap_taichi.steppers import STEPPERS

RK4_RHO = STEPPERS["rk4-rho"]
WITHOUT = dataclasses.replace(RK4_RHO, exact_at_rest=False)


def lane_expm_compact(As: list[np.ndarray]) -> np.ndarray:
    """The compact lane exponential of W matrices (W, n, n)."""
    W, n = len(As), As[0].shape[0]
    expm = make_expm_compact(n, W)
    Ein, Eout = ti.ndarray(ti.f64, (n * n, W)), ti.ndarray(ti.f64, (n * n, W))

    @ti.kernel
    def run(a: ti.types.ndarray(), E: ti.types.ndarray()):
        for _ in range(1):
            Am = ti.Matrix([[a[r, c] for c in ti.static(range(W))] for r in ti.static(range(n * n))], ti.f64)
            Em = expm(Am)
            for r in ti.static(range(n * n)):
                for c in ti.static(range(W)):
                    E[r, c] = Em[r, c]

    Ein.from_numpy(np.stack([A.ravel() for A in As], axis=1))
    run(Ein, Eout)
    return Eout.to_numpy().T.reshape(W, n, n)


def test_compact_expm_against_the_eigen_decomposition():
    """The compact lane exponential of random 3 x 3 matrices of norms 1e-3..1e3 (0 to 12
    squarings, lanes of different squarings side by side) against V e^L V^-1, to 1e-12 relative."""
    n = 3
    rng = np.random.default_rng(5)
    As = [rng.normal(size=(n, n)) * s for s in (1e-3, 0.3, 2.0, 20.0, 1e3, 0.0, 7.0, 0.05)]
    As[4] = As[4] - 1.1e3 * np.eye(n) * np.abs(np.linalg.eigvals(As[4]).real).max() / 1e3  # e^A decays
    As[5] = np.zeros((n, n))
    for A, got in zip(As, lane_expm_compact(As), strict=True):
        ref = eig_expm(A, 1.0) if A.any() else np.eye(n)
        assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.abs(ref).max()) * np.linalg.cond(np.linalg.eig(A)[1])


def exact_log_increments(J: np.ndarray, Q: np.ndarray, h: float, steps: int) -> np.ndarray:
    """sum ln R_jj of Gram-Schmidt over ``steps`` products of e^{J h}, from the frame Q."""
    E = eig_expm(J, h)
    logs = np.zeros(J.shape[0])
    for _ in range(steps):
        Q, R = np.linalg.qr(E @ Q)
        s = np.sign(np.diag(R))
        Q, R = Q * s, (R.T * s).T
        logs += np.log(np.diag(R))
    return logs


def increments_at_rest(model, x0: np.ndarray, p: np.ndarray, h: float, lanes) -> tuple[list, list, LyapunovRun]:
    """Per point, the run's summed logs over output steps 20..120 and the exact propagator's from
    the run's frame at step 20 (J from the model at x0)."""
    run = LyapunovRun(model, x0, p, dt=h, integrator=RK4_RHO, lanes=lanes)
    run.advance(20)
    s1, Q1 = run.snapshot(), run.frame_now().copy()
    run.advance(100)
    s2 = run.snapshot()
    got = s2.spectrum * s2.t - s1.spectrum * s1.t
    _f, J = evaluate(model, x0, np.atleast_2d(p)[0])
    want = [-np.sort(-exact_log_increments(J[i], Q1[i], h, 100)) for i in range(len(x0))]
    return list(got), want, run


@pytest.mark.parametrize("lanes", [None, False])
@pytest.mark.parametrize("normal", [True, False])
def test_linear_system_at_rest_takes_the_exact_propagator(normal, lanes):
    """x' = A x at x = 0 (eigenvalues -1 and -300, h lambda = -3 at h = 0.01: RK4 would take three
    sub-steps of h rho <= 1): after the first output step every step is one exact step, and the
    summed logs over 100 of them equal those of the products of e^{A h} to 1e-10."""
    R = rotation(np.pi / 5)
    core = np.diag([-1.0, -300.0]) if normal else np.array([[-1.0, 30.0], [0.0, -300.0]])
    A = R @ core @ R.T
    x0 = np.zeros((8, 2))
    got, want, run = increments_at_rest(linear_model(2), x0, A.ravel(), 0.01, lanes)
    for g, w in zip(got, want, strict=True):
        assert np.max(np.abs(g - w) / np.abs(w)) <= 1e-10
    d = run.diagnostics()  # RK4 sub-steps until one leaves the state as it was, then exact steps
    assert (d["rest_steps"] >= 119).all() and (d["rk4_steps"] - d["rest_steps"] >= 1).all()
    assert (d["rk4_steps"] - d["rest_steps"] <= 3).all()


def test_car_at_rest_takes_the_exact_propagator():
    """3-DOF cars standing still on the low road (vy = w = 0, vx below 2 m/s: lateral modes of
    -150 to -380 1/s): the summed logs equal those of e^{J h} with the model's J, to 1e-10."""
    model = VEHICLE_MODELS[3]
    p = model_params("sedan", "low").vector()
    x0 = np.column_stack([np.zeros(8), np.zeros(8), np.linspace(0.4, 1.8, 8)])
    got, want, run = increments_at_rest(model, x0, p, 0.01, None)
    for g, w in zip(got, want, strict=True):
        assert np.max(np.abs(g - w) / np.maximum(1.0, np.abs(w))) <= 1e-10
    assert (run.diagnostics()["rest_steps"] >= 119).all()


def test_lanes_never_at_rest_are_unchanged_bit_for_bit():
    """Points moving throughout, mixed with points at rest: with and without the exact propagator
    at rest the moving points' exponents, sums and states are identical."""
    moving = np.array([[2.0, 0.3, 30.0], [-4.0, 0.6, 30.0], [8.0, -0.4, 30.0], [-1.0, -0.2, 30.0]])
    resting = np.column_stack([np.zeros(4), np.zeros(4), np.linspace(0.5, 1.5, 4)])
    x0 = np.concatenate([moving, resting, moving[::-1]])
    out = {}
    for key, stepper in (("with", RK4_RHO), ("without", WITHOUT)):
        r = compute(dof=3, road="low", points=x0, t_end=3.0, method=stepper)
        out[key] = r
    on, off = out["with"], out["without"]
    m = np.r_[0:4, 8:12]
    assert (on["rest_steps"][m] == 0).all() and (off["rest_steps"] == 0).all()
    assert (on["rest_steps"][4:8] > 0).all()
    for k in ("spectrum", "lsum", "trace_mean", "final_state"):
        assert np.array_equal(on[k][m], off[k][m]), k


def test_cars_that_come_to_rest_keep_their_exponents_at_half_the_steps():
    """Two low-road cars that spin and come to rest within 20 s (lateral modes real and distinct
    there, so the frame aligns and the RK4 sub-steps' quadrature is exact too): every exponent
    within 1e-11 (relative to max(1, |lambda|)) of the run without the exact propagator, which
    takes about twice the steps (three sub-steps per output step at rest)."""
    x0 = np.array([[-10.0, 0.4, 30.0], [1.75, -0.32, 30.0]])
    T = 40.0
    on = compute(dof=3, road="low", points=x0, t_end=T)
    off = compute(dof=3, road="low", points=x0, t_end=T, method=WITHOUT)
    assert (on["rest_steps"] > 0.3 * T / 0.01).all() and (off["rest_steps"] == 0).all()
    assert (np.abs(on["final_state"][:, 2]) < 1.0).all()
    assert (on["rk4_steps"] < 0.6 * off["rk4_steps"]).all()
    err = np.abs(on["spectrum"] - off["spectrum"]) / np.maximum(1.0, np.abs(off["spectrum"]))
    assert err.max() <= 1e-11
