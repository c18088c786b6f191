"""The fixed-step kernel with W points per thread (vlyap_taichi.lanes) against the one-point kernel."""

import dataclasses

import numpy as np
import pytest

from vlyap_taichi.api import model_params
from vlyap_taichi.grid import PAPER_GRID, full_states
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
