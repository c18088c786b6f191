"""The step loop with W points per thread against the same loop with one point per thread (W = 1),
for every stepper and every vehicle model."""

import dataclasses
import itertools

import numpy as np
import pytest

from vlyap_taichi.api import model_params
from vlyap_taichi.engine.lanes import lanes_for
from vlyap_taichi.grid import PAPER_GRID, full_states
from vlyap_taichi.lyapunov import LyapunovRun
from vlyap_taichi.models import VEHICLE_MODELS
from vlyap_taichi.steppers import STEPPERS


def _points(model, road, N, seed):
    rng = np.random.default_rng(seed)
    pts = PAPER_GRID.points()[rng.choice(len(PAPER_GRID.points()), N, replace=False)]
    mps = [model_params("sedan", road), model_params("sedan", road, delta=0.02)]
    pvec = np.stack([mp.vector() for mp in mps])
    case = (np.arange(N) % 2).astype(np.int32)  # lane-mates with different parameter rows
    x0 = np.stack([full_states(pts[i : i + 1], model.n, 30.0, mps[case[i]])[0] for i in range(N)])
    return x0, pvec, case


def _compare(a, b):
    (a_snap, a_x, a_d, a_gs), (b_snap, b_x, b_d, b_gs) = a, b
    assert np.array_equal(a_snap.status, b_snap.status)
    for k in ("fail_step", "steps_done", "rk4_steps", "vx_sign_changes", "kink_landings", "rest_steps"):
        assert np.array_equal(a_d[k], b_d[k]), k
    assert np.array_equal(a_d["min_step"], b_d["min_step"])
    assert np.allclose(a_d["min_abs_vx"], b_d["min_abs_vx"], rtol=1e-12, equal_nan=True)
    assert np.allclose(a_x, b_x, rtol=1e-12, atol=0)
    # the logs of Gram-Schmidt norms are summed as products, one ln per 8 renormalisations,
    # counted per thread: a lane's products close at other times than a lone point's
    assert np.allclose(a_snap.spectrum, b_snap.spectrum, rtol=0, atol=1e-11, equal_nan=True)
    assert np.allclose(a_snap.trace_mean, b_snap.trace_mean, rtol=0, atol=1e-11, equal_nan=True)
    if a_gs is not None:
        assert np.allclose(a_gs, b_gs, rtol=0, atol=1e-11, equal_nan=True)


def _run(model, x0, pvec, case, stepper, lanes, chunks, renorm=1):
    r = LyapunovRun(model, x0, pvec, case=case, dt=0.01, renorm=renorm, integrator=stepper, lanes=lanes)
    assert r._lanes == (lanes is None)
    for k in chunks:  # several launches: state carried between them (sub-steppers: regrouped by cost)
        r.advance(k)
    return r.snapshot(), r.state(), r.diagnostics(), r.gs_spectrum() if stepper.substeps else None


@pytest.mark.parametrize("dof,renorm", [(2, 1), (3, 1), (5, 1), (3, 3)])
def test_fixed_step_lanes_equal_one_point(dof, renorm):
    """Fixed RK4: same states and diagnostics, exponents to 1e-11, also for a point that fails
    (non-finite at its first step) while its lane-mates go on, and a partial last group of lanes."""
    model = VEHICLE_MODELS[dof]
    x0, pvec, case = _points(model, "high", 3 * lanes_for(model.n) + 3, dof)
    x0[4, 0] = 1e305
    a = _run(model, x0, pvec, case, STEPPERS["rk4"], None, (37, 63), renorm)
    b = _run(model, x0, pvec, case, STEPPERS["rk4"], False, (37, 63), renorm)
    assert a[0].status[4] == 1 and a[2]["fail_step"][4] == 0
    _compare(a, b)


@pytest.mark.parametrize("dof,road", [(2, "low"), (3, "low"), (5, "high"), (5, "low")])
def test_substepping_lanes_equal_one_point(dof, road):
    """rk4-rho with each lane on its own sub-steps (3-DOF low road: some cars come to rest and
    sub-step, the rest do not; 5-DOF: every car sub-steps, by different amounts, and lands on the
    model's kinks): the same sub-steps, kink landings, states and diagnostics as one point per
    thread, also for a point that fails and (3-DOF) one whose sub-step limit is reached."""
    model = VEHICLE_MODELS[dof]
    x0, pvec, case = _points(model, road, 4 * lanes_for(model.n) + 3, 7)
    x0[5, 0] = 1e305  # fails (non-finite) at its first step
    stepper = STEPPERS["rk4-rho"]
    if dof == 3:  # zmax used 0.5: a car nearly at rest from the start (tyre modes ~380 1/s, below the
        # low-speed floor of 400 1/s) needs 8 sub-steps per output step, more than the limit of 6 ...
        x0[6] = [0.05, 0.0, 0.3]
        x0[7] = [0.0, 0.0, 2.5]  # ... a slow one (above v_slow, delta 0.02) 2 ...
        x0[10] = [0.0, 0.0, 2.5]  # ... and one at rest (delta 0): exact steps after its first
        stepper = dataclasses.replace(stepper, zmax=0.5 / model.zmax_factor, max_substeps=6)
    a = _run(model, x0, pvec, case, stepper, None, (30, 45, 25))
    b = _run(model, x0, pvec, case, stepper, False, (30, 45, 25))
    assert a[0].status[5] == 1 and a[2]["fail_step"][5] == 0
    assert dof != 3 or a[0].status[6] == 2  # sub-step limit
    ok = a[0].status == 0
    substeps = a[2]["rk4_steps"][ok] / a[2]["steps_done"][ok]
    assert dof == 2 or substeps.max() > 1.5
    assert dof != 3 or substeps.min() == 1.0  # a real mix
    assert dof != 3 or a[2]["rest_steps"][10] >= 99  # at rest: a lane-mate of moving points
    if dof == 5 and road == "low":
        assert a[2]["kink_landings"].sum() > 0
    _compare(a, b)


@pytest.mark.parametrize("dof", [3, 5])
def test_rhs_in_own_block_is_the_model(dof):
    """A model's lane f and J evaluated in a block of their own (the compile-time layout of the
    sub-step kernels) are the model's, bit for bit, and its scalar f and J to rounding."""
    import taichi as ti

    from vlyap_taichi import backend
    from vlyap_taichi.engine.lanes import rhs_in_own_block
    from vlyap_taichi.models.evaluate import evaluate

    backend.ensure()
    model, W = VEHICLE_MODELS[dof], 4
    n, P = model.n, model.n_params
    own = rhs_in_own_block(model.rhs_jac_lanes, n, W)

    @ti.kernel
    def both(X: ti.types.ndarray(dtype=ti.f64, ndim=2), p: ti.types.ndarray(dtype=ti.f64, ndim=2),
             out: ti.types.ndarray(dtype=ti.f64, ndim=3)):  # fmt: skip
        for _ in range(1):
            Xm = ti.Matrix([[X[r, lane] for lane in ti.static(range(W))] for r in ti.static(range(n))], ti.f64)
            Pm = ti.Matrix([[p[k, lane] for lane in ti.static(range(W))] for k in ti.static(range(P))], ti.f64)
            F, JJ = model.rhs_jac_lanes(Xm, Pm)
            F2, JJ2 = own(Xm, Pm)
            for lane in ti.static(range(W)):
                for r in ti.static(range(n)):
                    out[0, r, lane] = F[r, lane]
                    out[1, r, lane] = F2[r, lane]
                for r in ti.static(range(n * n)):
                    out[0, n + r, lane] = JJ[r, lane]
                    out[1, n + r, lane] = JJ2[r, lane]

    x0, pvec, case = _points(model, "low", W, 7)
    out = np.zeros((2, n + n * n, W))
    both(np.ascontiguousarray(x0.T), np.ascontiguousarray(pvec[case].T), out)
    assert np.array_equal(out[0], out[1])
    for lane in range(W):
        F, J = evaluate(model, x0[lane : lane + 1], pvec[case[lane]])
        assert np.allclose(out[1, :n, lane], F[0], rtol=1e-12, atol=1e-9)
        assert np.allclose(out[1, n:, lane], J[0].ravel(), rtol=1e-12, atol=1e-9)
        assert np.abs(F[0]).max() > 0.1


def test_sparse_tangent_product_leaves_out_only_the_declared_zeros():
    """K = J Q without J's declared structural zeros: the dense product, bit for bit, where those
    entries of J are zero, and short of exactly their products where they are not."""
    import taichi as ti

    from vlyap_taichi import backend
    from vlyap_taichi.engine.lanes import tangent_product, tangent_product_for

    backend.ensure()
    n, W, zeros = 5, 4, ((3, 4), (4, 3))
    sparse = tangent_product_for(n, zeros)
    assert tangent_product_for(n, ()) is tangent_product and sparse is not tangent_product

    @ti.kernel
    def both(J: ti.types.ndarray(dtype=ti.f64, ndim=2), Q: ti.types.ndarray(dtype=ti.f64, ndim=2),
             out: ti.types.ndarray(dtype=ti.f64, ndim=3)):  # fmt: skip
        for _ in range(1):
            Jm = ti.Matrix([[J[r, lane] for lane in ti.static(range(W))] for r in ti.static(range(n * n))], ti.f64)
            Qm = ti.Matrix([[Q[r, lane] for lane in ti.static(range(W))] for r in ti.static(range(n * n))], ti.f64)
            K, K2 = tangent_product(Jm, Qm), sparse(Jm, Qm)
            for r in ti.static(range(n * n)):
                for lane in ti.static(range(W)):
                    out[0, r, lane] = K[r, lane]
                    out[1, r, lane] = K2[r, lane]

    rng = np.random.default_rng(3)
    J, Q = rng.normal(size=(n * n, W)), rng.normal(size=(n * n, W))
    for a, c in zeros:
        J[a * n + c] = 0.0
    out = np.zeros((2, n * n, W))
    both(J, Q, out)
    assert np.array_equal(out[0], out[1])
    for a, c in zeros:
        J[a * n + c] = rng.normal(size=W)
    both(J, Q, out)
    left_out = np.zeros((n * n, W))
    for (a, c), b in itertools.product(zeros, range(n)):
        left_out[a * n + b] += J[a * n + c] * Q[c * n + b]
    changed = (left_out != 0).any(axis=1)
    assert changed.sum() == 2 * n and np.allclose(out[0] - out[1], left_out, rtol=1e-12, atol=1e-15)
    assert np.array_equal(out[0][~changed], out[1][~changed])
