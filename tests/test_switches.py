"""Switches of f (the sgn factors of eq. 7): landing on each crossing and the saltation matrix.

Every expectation follows from the mathematics: the derivative of the flow map by central finite
differences of the (switch-landing) flow itself, the Floquet exponents of a piecewise-linear
relay oscillator from its exact solution, bit-identity where the jumps cancel (delta = 0), and
S = I where f is continuous (a kink of J only).
"""

import math

import numpy as np
import pytest
import taichi as ti
from vlyap_taichi.cli.main import main

from vlyap_taichi import load
from vlyap_taichi import sweep as sw
from vlyap_taichi.api import get_model, model_params
from vlyap_taichi.grid import Grid
from vlyap_taichi.lyapunov import LyapunovRun
from vlyap_taichi.models import Model
from vlyap_taichi.models.evaluate import evaluate
from vlyap_taichi.params import PARAM_INDEX as I

# (dof, initial state, delta [rad], vx0 [m/s], horizon [s]): each crosses exactly one switch
# (v_xf = 0) within the horizon on the low road
CROSSING = [
    (3, [-27.8, 1.19, 0.8], 0.02, 30.0, 0.015),
    (5, [-27.8, 1.19, 0.8, 0.8 / 0.3, 0.8 / 0.3], 0.02, 30.0, 0.015),
    (2, [-5.98385061, -3.0], 0.5, 5.0, 0.03),
]
DT = 1e-3


def tangent_map(model, x0, p, T, saltation):
    """The propagated frame from the identity over T (no renormalisation: fixed RK4 with renorm
    beyond the horizon) and the switch crossings."""
    steps = round(T / DT)
    r = LyapunovRun(model, x0[None], p, dt=DT, renorm=10 * steps, integrator="rk4", saltation=saltation)
    r.advance(steps)
    return r.frame_now()[0], int(r.diagnostics()["switch_crossings"][0])


def flow_fd(model, x0, p, T, eps):
    """(x_T(x0 + eps e_j) - x_T(x0 - eps e_j)) / 2 eps, column j, of the switch-landing state flow."""
    n = model.n
    starts = np.concatenate([x0 + eps * np.eye(n), x0 - eps * np.eye(n)])
    r = LyapunovRun(model, starts, p, dt=DT, integrator="rk4", tangent=False)
    r.advance(round(T / DT))
    xt = r.state()
    assert (r.diagnostics()["switch_crossings"] == 1).all()  # every perturbed start crosses the same switch
    return (xt[:n] - xt[n:]).T / (2 * eps)


@pytest.mark.parametrize("dof, x0, delta, vx0, T", CROSSING)
def test_frame_matches_finite_differences_of_the_flow_across_a_switch(dof, x0, delta, vx0, T):
    model = get_model(dof)
    x0 = np.asarray(x0, float)
    p = model_params(road="low", delta=delta, vx=vx0).vector()
    fd = flow_fd(model, x0, p, T, 1e-6)
    with_s, crossings = tangent_map(model, x0, p, T, True)
    without, none = tangent_map(model, x0, p, T, False)
    assert crossings == 1 and none == 0
    scale = np.abs(fd).max()
    assert np.abs(with_s - fd).max() <= 1e-6 * scale  # central differences: O(eps^2) + rounding / eps
    assert np.abs(without - fd).max() >= 1e-2 * scale  # the variational equation alone misses the jump


# --- a relay oscillator with a closed-form periodic orbit -------------------------------------
# x' = A x - b sgn(x1), A = [[s, -1], [1, s]]: on each side a spiral about +-A^-1 b; the orbit
# is symmetric under x -> -x, crossing x1 = 0 at (0, y0) and (0, -y0) every half period tau.
SIGMA, B1, B2 = 0.2, 1.0, 0.5  # an unstable orbit (lambda_2 > 0): sigma > 0 is what gives one
N_RELAY = 3


@ti.func
def relay_lanes(X: ti.template(), p: ti.template()):
    """f [1/s units] and J of x' = A x - b sgn(x1), the side of x1 = 0 frozen by an appended row."""
    pos = X[0, :] >= 0.0
    if ti.static(p.n > N_RELAY):
        pos = ti.select(p[N_RELAY, :] == 0.0, pos, p[N_RELAY, :] > 0.0)
    s = ti.select(pos, 1.0, -1.0)
    sg, b1, b2 = p[0, :], p[1, :], p[2, :]
    F = ti.Matrix.rows([sg * X[0, :] - X[1, :] - b1 * s, X[0, :] + sg * X[1, :] - b2 * s])
    one = ti.Vector.one(ti.f64, X.m)
    JJ = ti.Matrix.rows([sg, -one, one, sg])
    return F, JJ


@ti.func
def relay_switch(X: ti.template(), p: ti.template()):
    """g = x1, grad g = (1, 0), every lane jumping."""
    zero = ti.Vector.zero(ti.f64, X.m)
    return ti.Matrix.rows([X[0, :]]), ti.Matrix.rows([zero + 1.0, zero]), ti.Vector.one(ti.i32, X.m)


RELAY = Model(
    name="relay-test", n=2, n_params=N_RELAY, state_names=("x1", "x2"), state_units=("-", "-"),
    rhs_jac_lanes=relay_lanes, n_switches=1, switch_lanes=relay_switch,
)  # fmt: skip


def relay_orbit():
    """(tau, y0, x_star, E(t)): the half period, the crossing (0, y0), the right side's centre."""
    A = np.array([[SIGMA, -1.0], [1.0, SIGMA]])
    xs = np.linalg.solve(A, [B1, B2])

    def E(t):
        c, s = math.cos(t), math.sin(t)
        return math.exp(SIGMA * t) * np.array([[c, -s], [s, c]])

    def residual(t):
        d = (np.eye(2) - E(t)) @ xs
        return (math.exp(SIGMA * t) * math.cos(t) + 1.0) * d[0] + math.exp(SIGMA * t) * math.sin(t) * d[1]

    lo, hi = 3.0, 4.2  # the residual changes sign once here (checked)
    assert residual(lo) * residual(hi) < 0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(lo) * residual(mid) > 0 else (lo, mid)
    tau = 0.5 * (lo + hi)
    y0 = ((np.eye(2) - E(tau)) @ xs)[0] / (math.exp(SIGMA * tau) * math.sin(tau))
    return tau, y0, xs, E


@pytest.mark.parametrize("method", ["rk4", "rk4-rho", "exp-midpoint"])
def test_relay_oscillator_floquet_exponents_need_the_saltation_matrix(method):
    tau, y0, xs, E = relay_orbit()
    assert y0 < -B1  # both sides' fields cross x1 = 0 transversally (no sliding)
    arc = [xs + E(t) @ (np.array([0.0, y0]) - xs) for t in np.linspace(0.0, tau, 50)[1:-1]]
    assert min(a[0] for a in arc) > 0  # the right half-orbit stays in x1 > 0
    T = 2 * tau
    # exact: lambda_1 = 0 along the orbit, lambda_1 + lambda_2 = (1/T) ln det M with det M =
    # exp(tr A T) * (det S)^2, det S = n.f+ / n.f- = (-y0 - b1) / (-y0 + b1) at each crossing
    lam2 = 2 * SIGMA + 2.0 / T * math.log((-y0 - B1) / (-y0 + B1))
    start = xs + E(tau / 2) @ (np.array([0.0, y0]) - xs)  # mid-arc: crossings at T/4 and 3T/4
    f0 = np.array([SIGMA * start[0] - start[1] - B1, start[0] + SIGMA * start[1] - B2])
    q1 = f0 / np.linalg.norm(f0)
    frame = np.array([[q1[0], -q1[1]], [q1[1], q1[0]]])[None]  # first column along the flow
    p = np.array([SIGMA, B1, B2])
    steps = 4000
    spectra = {}
    for salt in (True, False):
        r = LyapunovRun(RELAY, start[None], p, dt=T / steps, integrator=method, frame=frame, saltation=salt)
        r.advance(steps)
        spectra[salt] = r.snapshot().spectrum[0]
        assert r.diagnostics()["switch_crossings"][0] == (2 if salt else 0)
    exact = np.sort([0.0, lam2])[::-1]
    np.testing.assert_allclose(spectra[True], exact, atol=1e-6)
    assert np.abs(spectra[False] - exact).max() > 1e-2


# --- delta = 0: the jumps cancel; nothing changes ---------------------------------------------


@pytest.mark.parametrize("dof", [3, 5])
@pytest.mark.parametrize("method", ["rk4", "rk4-rho"])
def test_delta_zero_bit_identical_to_no_saltation_also_beside_delta_nonzero_cases(dof, method):
    model = get_model(dof)
    mp0 = model_params(road="low", delta=0.0)
    p0 = mp0.vector()
    p1 = model_params(road="low", delta=0.02).vector()
    rng = np.random.default_rng(3)
    vw = np.c_[rng.uniform(-15, 15, 12), rng.uniform(-1.5, 1.5, 12)]
    x0 = model.complete(vw, 30.0, mp0)
    out = {}
    for key, params, case, salt in (
        ("off", p0[None], None, False),
        ("on", p0[None], None, True),
        ("mixed", np.stack([p0, p1]), np.r_[np.zeros(12), np.ones(12)].astype(np.int32), True),
    ):
        xs = x0 if case is None else np.concatenate([x0, x0])
        r = LyapunovRun(model, xs, params, case, dt=0.01, integrator=method, saltation=salt)
        r.advance(300)
        out[key] = (r.snapshot().spectrum[:12], r.state()[:12], r.diagnostics()["switch_crossings"])
        # the landing is compiled in only where a case's f jumps: the mixed launch alone has it
        assert r.switch_landing == (key == "mixed")
    for key in ("on", "mixed"):
        assert np.array_equal(out[key][0], out["off"][0], equal_nan=True)
        assert np.array_equal(out[key][1], out["off"][1])
    assert out["on"][2].sum() == 0
    assert out["mixed"][2][12:].sum() > 0  # the delta != 0 lanes beside them did cross switches


# --- S = I where only J jumps -----------------------------------------------------------------


def saltation_matrix(model, x, p, normal, eps):
    """S = I + (f+ - f-) n^T / (n^T f-) from f a distance eps either side of a surface at x."""
    F, _ = evaluate(model, np.stack([x + eps * normal, x - eps * normal]), p)
    return np.eye(model.n) + np.outer(F[0] - F[1], normal) / (normal @ F[1])


def test_saltation_is_the_identity_at_kinks_and_not_at_switches():
    m3, m5 = get_model(3), get_model(5)
    p = model_params(road="low", delta=0.02).vector()
    v_eps, Re = p[I["v_eps"]], p[I["Re"]]
    e_vx = np.array([0.0, 0.0, 1.0])
    # |vx| = v_eps: the floor max(|vx|, v_eps) of eq. (7) has a kink, f is continuous
    kink3 = saltation_matrix(m3, np.array([3.0, 0.2, v_eps]), p, e_vx, 1e-9)
    # the 5-DOF slip denominator of eq. (5) switches term at |wr Re| = |vx| (here the rear wheel
    # spins backwards, kappa = -2, so the flow crosses the surface: n.f != 0)
    x5 = np.array([3.0, 0.2, 5.0, 5.0 / Re, -5.0 / Re])
    kink5 = saltation_matrix(m5, x5, p, np.array([0.0, 0.0, 0.0, 0.0, 1.0]), 1e-9)
    for S in (kink3, kink5):
        assert np.abs(S - np.eye(S.shape[0])).max() <= 1e-5  # O(eps |J jump|): the identity
    # v_xf = 0 (a switch of eq. 7 at delta != 0): f jumps and S is far from the identity
    vy, w = 3.0, 0.2
    vx = -(vy + p[I["lf"]] * w) * p[I["sin_d"]] / p[I["cos_d"]]
    grad = np.array([p[I["sin_d"]], p[I["lf"]] * p[I["sin_d"]], p[I["cos_d"]]])
    S = saltation_matrix(m3, np.array([vy, w, vx]), p, grad / np.linalg.norm(grad), 1e-9)
    assert np.abs(S - np.eye(3)).max() > 0.1


# --- the setting: CLI, meta, sweep fingerprint ------------------------------------------------


def test_no_saltation_is_recorded_and_changes_the_sweep_fingerprint(tmp_path, capfd):
    metas = {}
    for flag in ("--saltation", "--no-saltation"):
        out = tmp_path / f"r{flag}.npz"
        args = ["run", "--dof", "2", "--road", "low", "--delta", "0.5", "--vx0", "5", "--vy-range", "-7:-5"]
        assert main([*args, "--w-range", "-3:-2.8", "--nvy", "2", "--nw", "2", "--t-end", "0.2", flag,
                     "--no-figure", "-q", "--out", str(out)]) == 0  # fmt: skip
        r = load(out)
        metas[flag] = r.meta
        assert r.meta["switch_crossings"]["total"] == int(r["switch_crossings"].sum())
    assert metas["--saltation"]["saltation"] and not metas["--no-saltation"]["saltation"]
    assert metas["--no-saltation"]["settings"]["saltation"] is False
    assert metas["--saltation"]["switch_crossings"]["total"] > 0 == metas["--no-saltation"]["switch_crossings"]["total"]
    grid = Grid(nvy=2, nw=2)
    fp = {s: sw.make_spec(dof=3, grid=grid, t_end=0.1, saltation=s).fingerprint() for s in (True, False)}
    assert fp[True] != fp[False]
