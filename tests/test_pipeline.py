"""The shared computing path: several cases of unequal size in one launch give each case the
numbers of its own run, bit for bit."""

import numpy as np

from vlyap_taichi import compute, model_params
from vlyap_taichi.api import RUN_DEFAULTS, get_model, run_settings
from vlyap_taichi.grid import Grid, full_states
from vlyap_taichi.pipeline import run_cases


def test_unequal_cases_in_one_launch_equal_their_own_runs():
    model = get_model(3)
    grids = [Grid(nvy=3, nw=2), Grid(nvy=2, nw=2)]
    cases = [(25.0, 0.0, "high"), (30.0, 0.02, "low")]
    mps = [model_params("sedan", road, delta=delta, vx=vx) for vx, delta, road in cases]
    blocks = [full_states(g.points(), model.n, vx, mp) for g, (vx, _, _), mp in zip(grids, cases, mps, strict=True)]
    done = run_cases(model, blocks, mps, run_settings(**(RUN_DEFAULTS | {"t_end": 0.3}), snapshot_times=(0.1,), dofs=3))
    assert done.info["points"] == 10 and len(done.arrays) == 2
    for g, (vx, delta, road), flat, snaps in zip(grids, cases, done.arrays, done.snapshots, strict=True):
        one = compute(dof=3, road=road, vx0=vx, delta=delta, grid=g, t_end=0.3, snapshot_times=(0.1,))
        assert set(flat) <= set(one.arrays)
        for key, value in flat.items():
            assert np.array_equal(value.reshape(one[key].shape), one[key], equal_nan=True), key
        assert np.array_equal(np.array(sorted(snaps)), one["snapshot_t"])
