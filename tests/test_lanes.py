"""The fixed-step kernel with W points per thread (vlyap_taichi.lanes) against the one-point kernel."""

import dataclasses

import numpy as np
import pytest

from vlyap_taichi.api import model_params
from vlyap_taichi.grid import PAPER_GRID, full_states
from vlyap_taichi.integrators import RK4_RHO
from vlyap_taichi.lanes import lanes_for
from vlyap_taichi.lyapunov import LyapunovRun
from vlyap_taichi.models import VEHICLE_MODELS


def _run(model, x0, pvec, case=None, renorm=1):
    run = LyapunovRun(model, x0, pvec, case=case, dt=0.01, renorm=renorm)
    for k in (37, 63):  # two chunks: state carried between launches
        run.advance(k)
    d = run.diagnostics()
    return run.snapshot(), run.state(), d


@pytest.mark.parametrize("dof,renorm", [(2, 1), (3, 1), (5, 1), (3, 3)])
def test_lanes_kernel_equals_one_point_kernel(dof, renorm):
    """Same states and diagnostics; exponents to 1e-11 (the lane kernel takes one ln per 8 products
    of Gram-Schmidt norms, partly pending across launches, instead of one ln per norm)."""
    model = VEHICLE_MODELS[dof]
    W = lanes_for(model.n)
    scalar = dataclasses.replace(model, rhs_jac_lanes=None)  # the one-point kernel
    rng = np.random.default_rng(dof)
    N = 3 * W + 3  # a partial last group of lanes
    pts = PAPER_GRID.points()[rng.choice(len(PAPER_GRID.points()), N, replace=False)]
    mps = [model_params("sedan", "high"), model_params("sedan", "low", delta=0.02)]
    pvec = np.stack([mp.vector() for mp in mps])
    case = (np.arange(N) % 2).astype(np.int32)  # lane-mates with different parameter rows
    x0 = np.stack([full_states(pts[i : i + 1], model.n, 30.0, mps[case[i]])[0] for i in range(N)])
    x0[4, 0] = 1e305  # fails (non-finite) at its first step, its lane-mates go on
    a_snap, a_x, a_d = _run(model, x0, pvec, case, renorm)
    b_snap, b_x, b_d = _run(scalar, x0, pvec, case, renorm)
    assert a_snap.status[4] == 1 and a_d["fail_step"][4] == 0
    assert np.array_equal(a_snap.status, b_snap.status)
    for k in ("fail_step", "steps_done", "rk4_steps", "vx_sign_changes"):
        assert np.array_equal(a_d[k], b_d[k]), k
    assert np.allclose(a_d["min_abs_vx"], b_d["min_abs_vx"], rtol=1e-12, equal_nan=True)
    assert np.array_equal(a_d["min_step"], b_d["min_step"])
    assert np.allclose(a_snap.spectrum, b_snap.spectrum, rtol=0, atol=1e-11, equal_nan=True)
    assert np.allclose(a_snap.trace_mean, b_snap.trace_mean, rtol=0, atol=1e-11, equal_nan=True)
    assert np.allclose(a_x, b_x, rtol=1e-12, atol=0)


@pytest.mark.parametrize("dof,road", [(3, "low"), (5, "high")])
def test_adaptive_lanes_kernel_equals_one_point_adaptive_kernel(dof, road):
    """rk4-rho with W points per thread, each lane on its own sub-steps (3-DOF low road: some cars
    come to rest and sub-step, the rest do not; 5-DOF: every car sub-steps, by different amounts):
    the same sub-steps, states and diagnostics as the one-point kernel, exponents to 1e-11 (the
    lanes take one ln per 8 products of norms), also for a point that fails and (3-DOF) one whose
    sub-step limit is reached, across launches that regroup the points by cost."""
    model = VEHICLE_MODELS[dof]
    W = lanes_for(model.n)
    rng = np.random.default_rng(7)
    N = 4 * W + 3
    pts = PAPER_GRID.points()[rng.choice(len(PAPER_GRID.points()), N, replace=False)]
    mps = [model_params("sedan", road), model_params("sedan", road, delta=0.02)]
    pvec = np.stack([mp.vector() for mp in mps])
    case = (np.arange(N) % 2).astype(np.int32)
    x0 = np.stack([full_states(pts[i : i + 1], model.n, 30.0, mps[case[i]])[0] for i in range(N)])
    x0[5, 0] = 1e305  # fails (non-finite) at its first step
    integ = dataclasses.replace(RK4_RHO, kink_bisections=0)  # kink landing runs in the one-point kernel only
    if dof == 3:  # zmax used 0.5: a car at rest from the start (tyre modes ~380 1/s, below the low-speed
        # floor of 400 1/s) needs 8 sub-steps per output step, more than the limit of 6 ...
        x0[6] = [0.0, 0.0, 0.3]
        x0[7] = [0.0, 0.0, 2.5]  # ... and a slow one (above v_slow) 2
        integ = dataclasses.replace(integ, zmax=0.5 / model.zmax_factor, max_substeps=6)

    def run(lanes):
        r = LyapunovRun(model, x0, pvec, case=case, dt=0.01, integrator=integ, lanes=lanes)
        assert r._lanes == (lanes is None)
        for k in (30, 45, 25):  # three launches: regrouped by the cost of the previous one
            r.advance(k)
        return r.snapshot(), r.state(), r.diagnostics(), r.gs_spectrum()

    a_snap, a_x, a_d, a_gs = run(None)
    b_snap, b_x, b_d, b_gs = run(False)
    assert a_snap.status[5] == 1 and a_d["fail_step"][5] == 0
    assert np.array_equal(a_snap.status, b_snap.status)
    assert dof == 5 or a_snap.status[6] == 2  # sub-step limit
    ok = a_snap.status == 0
    substeps = a_d["rk4_steps"][ok] / a_d["steps_done"][ok]
    assert substeps.max() > 1.5 and (dof == 5 or substeps.min() == 1.0)  # a real mix
    for k in ("fail_step", "steps_done", "rk4_steps", "vx_sign_changes"):
        assert np.array_equal(a_d[k], b_d[k]), k
    assert np.array_equal(a_d["min_step"], b_d["min_step"])
    assert np.allclose(a_d["min_abs_vx"], b_d["min_abs_vx"], rtol=1e-12)
    assert np.allclose(a_x, b_x, rtol=1e-12, atol=0)
    assert np.allclose(a_snap.spectrum, b_snap.spectrum, rtol=0, atol=1e-11, equal_nan=True)
    assert np.allclose(a_gs, b_gs, rtol=0, atol=1e-11, equal_nan=True)
    assert np.allclose(a_snap.trace_mean, b_snap.trace_mean, rtol=0, atol=1e-11, equal_nan=True)
