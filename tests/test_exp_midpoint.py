"""The exponential stepper ``exp-midpoint``: exact frozen-mode exponents at steps where
h lambda = -100, the Lorenz spectrum beside a decoupled -1e4 mode, the trace identity on the 5-DOF model, its
tangent against finite differences of its own state map, lanes against one point, and its
exponential against an independent one."""

import dataclasses

import numpy as np
import pytest
import taichi as ti
from test_lanes import _compare, _points, _run

from vlyap_taichi.api import model_params, refined_settings
from vlyap_taichi.engine import kernel as K
from vlyap_taichi.engine.expm import make_expm, taylor_remainder
from vlyap_taichi.engine.lanes import lanes_for
from vlyap_taichi.grid import Grid, full_states
from vlyap_taichi.lyapunov import LyapunovRun, lyapunov_spectrum
from vlyap_taichi.models import LORENZ, VEHICLE_MODELS, linear_model
from vlyap_taichi.models.base import Model
from vlyap_taichi.steppers import STEPPERS

EXPM = STEPPERS["exp-midpoint"]
#: without error control: sub-steps of h_max (Lorenz at tol 1e-8 would take ~20 per output step)
FIXED_H = dataclasses.replace(EXPM, tol=float("inf"))
LORENZ_SPECTRUM = np.array([0.9056, 0.0, -14.5723])
LORENZ_P = np.array([10.0, 28.0, 8.0 / 3.0])
STIFF = -1e4


def rotation(theta: float) -> np.ndarray:
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def eig_expm(A: np.ndarray, t: float) -> np.ndarray:
    """e^{A t} of a diagonalisable A from its eigen-decomposition (independent of the stepper)."""
    lam, V = np.linalg.eig(A)
    return (V @ np.diag(np.exp(lam * t)) @ np.linalg.inv(V)).real


def exact_finite_time(A: np.ndarray, h: float, steps: int) -> np.ndarray:
    """Finite-time exponents of x' = A x (2 x 2) from the identity frame: lambda_1 from Gram-Schmidt
    of the products of e^{A h}; lambda_2 = tr A - lambda_1, since the Gram-Schmidt norms multiply to
    |det e^{A T}| = e^{T tr A} (the second norm itself is below the rounding of the first when
    h lambda_2 = -100, in the reference as in any product formed in double precision)."""
    E = eig_expm(A, h)
    q, log1 = np.array([1.0, 0.0]), 0.0
    for _ in range(steps):
        q = E @ q
        nrm = np.linalg.norm(q)
        log1 += np.log(nrm)
        q /= nrm
    lam1 = log1 / (steps * h)
    return np.array([lam1, np.trace(A) - lam1])


@pytest.mark.parametrize("normal", [True, False])
def test_stiff_linear_system_gives_the_exact_propagators_exponents(normal):
    """x' = A x with eigenvalues -1 and -1e4 (rotated diagonal, and a non-normal one), h = 0.01 so
    h lambda = -100: the finite-T exponents equal those of the exact propagator to 1e-6 (relative
    to max(1, |lambda|)); over a window after the frame has aligned, those of the normal one are
    the eigenvalues."""
    R = rotation(np.pi / 5)
    core = np.diag([-1.0, STIFF]) if normal else np.array([[-1.0, 300.0], [0.0, STIFF]])
    A = R @ core @ R.T
    h, T = 0.01, 10.0
    run, snap, snaps = lyapunov_spectrum(
        linear_model(2), np.ones((1, 2)), A.ravel(), t_end=T, dt=h, integrator=EXPM, snapshot_times=[5.0]
    )
    assert snap.status[0] == 0
    exact = exact_finite_time(A, h, round(T / h))
    assert np.max(np.abs(snap.spectrum[0] - exact) / np.maximum(1.0, np.abs(exact))) <= 1e-6
    if normal:
        window = (snap.spectrum[0] * T - snaps[5.0].spectrum[0] * 5.0) / (T - 5.0)
        assert np.max(np.abs(window - np.array([-1.0, STIFF])) / np.array([1.0, 1e4])) <= 1e-6


def lorenz_stiff_model() -> Model:
    """Lorenz (sigma, rho, beta) with an appended decoupled mode u' = STIFF u (the Lorenz block as
    in :mod:`vlyap_taichi.models.lorenz`)."""

    @ti.func
    def rhs(X: ti.template(), p: ti.template()):
        """f and J of Lorenz plus u' = -1e4 u for W lanes; p = [sigma, rho, beta]."""
        x, y, z, u = X[0, :], X[1, :], X[2, :], X[3, :]
        s, r, b = p[0, :], p[1, :], p[2, :]
        o = ti.Vector.zero(ti.f64, X.m)
        one = ti.Vector.one(ti.f64, X.m)
        F = ti.Matrix.rows([s * (y - x), x * (r - z) - y, x * y - b * z, STIFF * u])
        JJ = ti.Matrix.rows([-s, s, o, o, r - z, -one, -x, o, y, x, -b, o, o, o, o, STIFF * one])
        return F, JJ

    return Model(
        name="lorenz-stiff", n=4, n_params=3, state_names=("x", "y", "z", "u"), state_units=("-",) * 4,
        rhs_jac_lanes=rhs,
    )  # fmt: skip


def test_lorenz_with_a_stiff_mode_at_a_step_rk4_cannot_take():
    """h = 0.01 (no error control), h lambda = -100 for the decoupled mode (RK4 is unstable beyond |h lambda| = 2.79):
    over [50, 1050] the Lorenz exponents within 0.03 of the reference spectrum (as for the other
    steppers), the stiff one -1e4 to 1e-6 relative, and the sum -(sigma + 1 + beta) - 1e4."""
    model = lorenz_stiff_model()
    x0 = np.array([[1.0, 1.0, 1.0, 1.0], [-3.0, 2.0, 20.0, -2.0], [5.0, -5.0, 30.0, 0.5]])
    t0, t1 = 50.0, 1050.0
    _, snap, snaps = lyapunov_spectrum(
        model, x0, LORENZ_P, t_end=t1, dt=0.01, integrator=FIXED_H, snapshot_times=[t0], chunk_steps=100_000
    )
    assert np.all(snap.status == 0)
    spec = (snap.spectrum * t1 - snaps[t0].spectrum * t0) / (t1 - t0)
    assert np.max(np.abs(spec[:, :3] - LORENZ_SPECTRUM)) <= 0.03, spec
    assert np.max(np.abs(spec[:, 3] - STIFF)) <= 1e-6 * 1e4
    assert np.max(np.abs(snap.spectrum.sum(axis=1) - (-(10 + 1 + 8 / 3) + STIFF))) <= 1e-9 * 1e4


@pytest.mark.parametrize("road", ["high", "low"])
def test_trace_identity_on_the_5dof_model(road):
    """The exponent sum equals the time average of tr J: the frame step's determinant is
    e^{h tr J(midpoint)}, the trace integral the engine accumulates (rounding only)."""
    model = VEHICLE_MODELS[5]
    mp = model_params("sedan", road)
    pts = Grid(nvy=3, nw=3).points()
    x0 = full_states(pts, 5, 30.0, mp)
    _, snap, _ = lyapunov_spectrum(model, x0, mp.vector(), t_end=5.0, dt=0.01, integrator=EXPM)
    assert np.all(snap.status == 0)
    s = snap.spectrum.sum(axis=1)
    assert np.max(np.abs(s - snap.trace_mean) / np.maximum(1.0, np.abs(s))) <= 1e-10


def one_step(model: Model, x0: np.ndarray, p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """States after one step h and the first tangent column (e^{hJ} e_1: frame column times its norm)."""
    one = dataclasses.replace(EXPM, kink_bisections=0, tol=np.inf)  # one sub-step: no error control
    run = LyapunovRun(model, x0, p, dt=h, integrator=one, lanes=False)
    run.advance(1)
    first_log = run._from_kernel(run._facc)[:, K.block(model.n, K.F_GS)]  # ln of the first Gram-Schmidt norm
    return run.state(), run.frame_now()[:, :, 0] * np.exp(first_log)[:, None]


def fd_column(model: Model, x: np.ndarray, p: np.ndarray, h: float, eps: float = 1e-6) -> np.ndarray:
    """Central finite difference of the stepper's state map along e_1."""
    e = np.zeros_like(x)
    e[0] = eps
    xp, _ = one_step(model, (x + e)[None], p, h)
    xm, _ = one_step(model, (x - e)[None], p, h)
    return (xp[0] - xm[0]) / (2 * eps)


def test_tangent_is_the_derivative_of_the_state_map_on_a_linear_system():
    """x' = A x: the state map is e^{hA} x exactly (the linearisation is the system), and the
    tangent e^{hA} is its derivative."""
    A = rotation(0.3) @ np.array([[-1.0, 300.0], [0.0, -2000.0]]) @ rotation(0.3).T
    x = np.array([1.0, -2.0])
    _, col = one_step(linear_model(2), x[None], A.ravel(), 0.01)
    fd = fd_column(linear_model(2), x, A.ravel(), 0.01)
    assert np.allclose(col[0], fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
    assert np.allclose(col[0], eig_expm(A, 0.01)[:, 0], rtol=1e-10, atol=1e-13)


def test_tangent_agrees_with_the_state_maps_derivative_to_third_order():
    """Lorenz: the tangent e^{h J(xm)} and the derivative of the state map both equal the flow's
    tangent I + hJ + h^2 (J^2 + J'f) / 2 + O(h^3) (second-order methods), so they differ by
    O(h^3): the difference falls 8x when h is halved."""
    x = np.array([-3.0, 2.0, 20.0])
    errs = []
    for h in (0.004, 0.002):
        _, col = one_step(LORENZ, x[None], LORENZ_P, h)
        errs.append(np.linalg.norm(col[0] - fd_column(LORENZ, x, LORENZ_P, h)))
    assert 7.0 <= errs[0] / errs[1] <= 9.0, errs


@pytest.mark.parametrize("road", ["high", "low"])
def test_lanes_equal_one_point(road):
    """5-DOF with each lane on its own sub-steps (low road: cars near vx = 0 take the short ones
    and land on kinks): the same sub-steps, landings, states and exponents as one point per
    thread, also for a point that fails at its first step."""
    model = VEHICLE_MODELS[5]
    x0, pvec, case = _points(model, road, 4 * lanes_for(model.n) + 3, 7)
    x0[5, 0] = 1e305
    x0[6] = [0.0, 0.0, 0.4, 1.0, 1.0]  # slow from the start: the stiff wheel modes (h rho > z_max)
    a = _run(model, x0, pvec, case, EXPM, None, (30, 45, 25))
    b = _run(model, x0, pvec, case, EXPM, False, (30, 45, 25))
    assert a[0].status[5] == 1
    ok = a[0].status == 0
    assert (a[2]["rk4_steps"][ok] / a[2]["steps_done"][ok]).max() > 1.5
    _compare(a, b)


def lane_expm(As: list[np.ndarray], bs: np.ndarray, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """The lane exponential (e^A per lane, (W, n, n)) and phi1(A) b ((W, n)) of W matrices."""
    W, n = len(As), As[0].shape[0]
    expm = make_expm(n, W, True)
    Ein = ti.ndarray(ti.f64, (n * n, W))
    bin_ = ti.ndarray(ti.f64, (n, W))
    Eout = ti.ndarray(ti.f64, (n * n, W))
    vout = ti.ndarray(ti.f64, (n, W))

    @ti.kernel
    def run(a: ti.types.ndarray(), b: ti.types.ndarray(), E: ti.types.ndarray(), v: ti.types.ndarray()):
        for _ in range(1):
            Am = ti.Matrix([[a[r, c] for c in ti.static(range(W))] for r in ti.static(range(n * n))], ti.f64)
            bm = ti.Matrix([[b[r, c] for c in ti.static(range(W))] for r in ti.static(range(n))], ti.f64)
            Em, vm = expm(Am, bm, theta)
            for r in ti.static(range(n * n)):
                for c in ti.static(range(W)):
                    E[r, c] = Em[r, c]
            for r in ti.static(range(n)):
                for c in ti.static(range(W)):
                    v[r, c] = vm[r, c]

    Ein.from_numpy(np.stack([A.ravel() for A in As], axis=1))
    bin_.from_numpy(bs.T.copy())
    run(Ein, bin_, Eout, vout)
    return Eout.to_numpy().T.reshape(W, n, n), vout.to_numpy().T


def test_expm_against_the_eigen_decomposition():
    """The lane exponential and phi1(A) b of random 5 x 5 matrices of norms 1e-3..1e3 (0 to 12
    squarings) against e^A = V e^L V^-1 and phi1(A) b = A^-1 (e^A - I) b, to 1e-12 relative."""
    n, W = 5, 4
    rng = np.random.default_rng(3)
    As = [rng.normal(size=(n, n)) * s for s in (1e-3, 0.3, 20.0, 1e3)]
    As[3] = As[3] - 1.1e3 * np.eye(n) * np.abs(np.linalg.eigvals(As[3]).real).max() / 1e3  # e^A decays
    bs = rng.normal(size=(W, n))
    Es, vs = lane_expm(As, bs, 0.5)
    for k, A in enumerate(As):
        ref = eig_expm(A, 1.0)
        got = Es[k]
        assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.abs(ref).max()) * np.linalg.cond(np.linalg.eig(A)[1])
        phi = np.linalg.solve(A, (ref - np.eye(n)) @ bs[k])
        assert np.allclose(vs[k], phi, rtol=1e-10, atol=1e-12 * np.abs(phi).max())


def parlett_expm(T: np.ndarray) -> np.ndarray:
    """e^T of an upper triangular T with well separated diagonal by Parlett's recurrence (Golub &
    Van Loan, Matrix Computations, sec. 9.1.4): independent of scaling and squaring."""
    n = T.shape[0]
    F = np.diag(np.exp(np.diag(T)))
    for d in range(1, n):
        for i in range(n - d):
            j = i + d
            acc = T[i, j] * (F[i, i] - F[j, j]) + sum(F[i, k] * T[k, j] - T[i, k] * F[k, j] for k in range(i + 1, j))
            F[i, j] = acc / (T[i, i] - T[j, j])  # from T F = F T
    return F


def test_expm_scaling_follows_the_power_norms_not_the_norm():
    """Strongly non-normal matrices (||A||_1 up to 3e4 times the spectral radius, as the vehicle
    Jacobians are in part), scaled by alpha = max(||A^3||^(1/3), ||A^4||^(1/4)) instead of ||A||_1:
    e^A and phi1(A) b still within the Taylor remainder at theta (times the squarings' growth and
    the eigenvectors' condition) of the eigen-decomposition, at theta 0.5 and 1."""
    n, W = 5, 4
    rng = np.random.default_rng(5)
    As = []
    for scale, coupling in ((2.0, 5.0), (10.0, 20.0), (30.0, 60.0), (5.0, 30.0)):
        T = np.triu(rng.normal(size=(n, n)) * coupling, 1) - np.diag(np.linspace(0.1, 0.9, n) * scale)
        V = np.linalg.qr(rng.normal(size=(n, n)))[0]
        As.append((V @ T @ V.T, V @ parlett_expm(T) @ V.T, V, T))
    bs = rng.normal(size=(W, n))
    for theta in (0.5, 1.0):
        Es, vs = lane_expm([a[0] for a in As], bs, theta)
        for k, (A, ref, V, T) in enumerate(As):
            nrm = np.abs(A).sum(axis=0).max()
            alpha = max(np.abs(np.linalg.matrix_power(A, p)).sum(axis=0).max() ** (1 / p) for p in (3, 4))
            assert alpha < nrm / 2  # the estimate saves at least one squaring here
            s = max(np.ceil(np.log2(alpha / theta)), 0)
            tol = (taylor_remainder(theta) * 2**s + 1e-11) * max(1.0, np.abs(ref).max())  # + the reference's error
            assert np.max(np.abs(Es[k] - ref)) <= tol, (k, theta, np.max(np.abs(Es[k] - ref)), tol)
            aug = np.zeros((n + 1, n + 1))  # phi1(A) b: the last column of e^[[T, V^T b], [0, 0]], mapped by V
            aug[:n, :n], aug[:n, n] = T, V.T @ bs[k]
            phi = V @ parlett_expm(aug)[:n, n]
            assert np.max(np.abs(vs[k] - phi)) <= tol * max(1.0, np.abs(phi).max()) / max(1.0, np.abs(ref).max())


def test_the_finer_setting_divides_the_sub_step_bounds():
    """`vlyap converge`'s finer setting: dt / 4 and the stepper's step bounds / 4."""
    fine = refined_settings(0.01, "exp-midpoint", 1)
    st = fine["method"]
    assert fine["dt"] == 0.0025 and st.name == "exp-midpoint"
    assert st.h_max == EXPM.h_max / 4 and st.h_slow == EXPM.h_slow / 4 and st.z_max == EXPM.z_max / 4
    assert st.h_seed_min == EXPM.h_seed_min / 4
    assert st.tol == EXPM.tol / 64  # the local error is O(h^3)
    assert st.max_substeps == 4 * EXPM.max_substeps


def state_after(model: Model, x0: np.ndarray, p: np.ndarray, stepper, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """States after t_end [s] (output step 0.01) and the sub-steps each point took."""
    run, _, _ = lyapunov_spectrum(model, x0, p, t_end=t_end, dt=0.01, integrator=stepper)
    return run.state(), run.diagnostics()["rk4_steps"]


def test_error_control_leaves_linear_systems_alone():
    """x' = A x: the linearisation is the system, so the estimate (its defect) is rounding and a
    tight tolerance takes the same sub-steps as none."""
    A = rotation(0.3) @ np.array([[-1.0, 300.0], [0.0, -2000.0]]) @ rotation(0.3).T
    x0 = np.array([[1.0, -2.0], [3.0, 0.5]])
    _, n_free = state_after(linear_model(2), x0, A.ravel(), dataclasses.replace(EXPM, tol=np.inf), 1.0)
    _, n_tight = state_after(linear_model(2), x0, A.ravel(), dataclasses.replace(EXPM, tol=1e-12), 1.0)
    assert np.array_equal(n_free, n_tight)


def test_error_control_shortens_steps_and_the_error_follows_the_tolerance():
    """Lorenz over 1 s: tighter tolerances take more sub-steps and land closer to a 100x finer
    run (the state error falls by at least 10x from no control to tol 1e-8, and monotonically)."""
    x0 = np.array([[-3.0, 2.0, 20.0], [1.0, 1.0, 1.0]])
    ref, _ = state_after(LORENZ, x0, LORENZ_P, dataclasses.replace(EXPM, tol=np.inf, h_max=1e-4), 1.0)
    errs, steps = [], []
    for tol in (np.inf, 1e-6, 1e-8):
        x, n = state_after(LORENZ, x0, LORENZ_P, dataclasses.replace(EXPM, tol=tol), 1.0)
        errs.append(np.abs(x - ref).max())
        steps.append(n.sum())
    assert steps[0] == 2 * 100 and steps[0] < steps[1] < steps[2], steps
    assert errs[0] > errs[1] > errs[2] and errs[2] <= errs[0] / 10, errs


def test_zero_error_weights_are_no_error_control():
    """Weights 0 on every state take the error estimate out of the norm: the same states and
    sub-steps, bit for bit, as no tolerance at all (every first trial accepted)."""
    x0 = np.array([[-3.0, 2.0, 20.0], [1.0, 1.0, 1.0]])
    x_free, n_free = state_after(LORENZ, x0, LORENZ_P, dataclasses.replace(EXPM, tol=np.inf), 1.0)
    zero = dataclasses.replace(EXPM, tol=1e-8, error_weights=(0.0, 0.0, 0.0))
    x_zero, n_zero = state_after(LORENZ, x0, LORENZ_P, zero, 1.0)
    assert np.array_equal(n_free, n_zero) and np.array_equal(x_free, x_zero)
    one = dataclasses.replace(EXPM, tol=1e-8, error_weights=(0.0, 0.0, 1.0))
    _, n_one = state_after(LORENZ, x0, LORENZ_P, one, 1.0)
    assert n_one.sum() > n_zero.sum()  # z's error alone shortens steps
    with pytest.raises(ValueError, match="error_weights"):
        dataclasses.replace(EXPM, error_weights=(1.0, 1.0)).weights(LORENZ)


def test_the_5dof_model_leaves_its_wheel_speeds_out_of_the_error_norm():
    """The model's weights are the stepper's default: body states 1, wheel speeds 0."""
    model = VEHICLE_MODELS[5]
    assert model.state_names[3:] == ("wf", "wr")
    assert EXPM.weights(model) == (1.0, 1.0, 1.0, 0.0, 0.0)
    assert EXPM.weights(LORENZ) == (1.0, 1.0, 1.0)
    assert EXPM.model_record(model) == {"error_weights_used": [1.0, 1.0, 1.0, 0.0, 0.0]}


def test_the_first_trial_bound_keeps_the_accuracy_of_the_controlled_step():
    """Lorenz over 1 s at tol 1e-8: first trials bounded by twice the previous sub-step (the
    default) against unbounded ones (each sub-step first tries the whole remaining output step):
    about the same sub-steps and the same distance to a 100x finer run (both within 2x of each
    other), so the bound saves rejected trials, not accuracy."""
    x0 = np.array([[-3.0, 2.0, 20.0], [1.0, 1.0, 1.0]])
    ref, _ = state_after(LORENZ, x0, LORENZ_P, dataclasses.replace(EXPM, tol=np.inf, h_max=1e-4), 1.0)
    out = {}
    for growth in (2.0, np.inf):
        x, n = state_after(LORENZ, x0, LORENZ_P, dataclasses.replace(EXPM, growth=growth), 1.0)
        out[growth] = (np.abs(x - ref).max(), n.sum())
    (e2, n2), (einf, ninf) = out[2.0], out[np.inf]
    assert np.isfinite(e2) and e2 <= 2.0 * einf and einf <= 2.0 * e2, out
    assert 0.8 * ninf <= n2 <= 1.25 * ninf, out
