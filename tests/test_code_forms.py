"""Code forms chosen per kernel for speed give the same bits: sincos's quadrant decisions as
single comparisons or equality tests, and the 3- and 5-DOF models' sub-step forms
(rhs_jac_lanes_substeps) against rhs_jac_lanes, with and without the frozen-side parameter rows
the switch landing appends."""

import numpy as np
import taichi as ti

from vlyap_taichi import api
from vlyap_taichi.elementary import sincos, sincos_equal_tests
from vlyap_taichi.models._vehicle import N_PARAMS

W = 8


@ti.kernel
def _sincos_forms(x: ti.types.ndarray(dtype=ti.f64, ndim=1), out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for t in range(x.shape[0] // W):
        v = ti.Vector([x[t * W + k] for k in ti.static(range(W))], ti.f64)
        s1, c1 = sincos(v)
        s2, c2 = sincos_equal_tests(v)
        for k in ti.static(range(W)):
            out[t * W + k, 0], out[t * W + k, 1] = s1[k], c1[k]
            out[t * W + k, 2], out[t * W + k, 3] = s2[k], c2[k]


def test_sincos_quadrant_forms_bitwise():
    base = np.arange(-40, 41) * (np.pi / 2)
    near = (base[:, None] + np.arange(-8, 9)[None, :] * np.spacing(np.maximum(np.abs(base), 1.0))[:, None]).ravel()
    x = np.concatenate([np.linspace(-1e5, 1e5, 200_001), near, [0.0, -0.0]])
    x = np.concatenate([x, np.zeros(-len(x) % W)])
    out = np.zeros((len(x), 4))
    _sincos_forms(x, out)
    assert np.array_equal(out[:, :2].view(np.int64), out[:, 2:].view(np.int64))


def _rhs_forms(model, rows):
    """A kernel evaluating f and J of both code forms on W-lane blocks of states."""
    n = model.n

    @ti.kernel
    def run(
        X: ti.types.ndarray(dtype=ti.f64, ndim=2),
        p: ti.types.ndarray(dtype=ti.f64, ndim=2),
        out: ti.types.ndarray(dtype=ti.f64, ndim=3),
    ):
        for t in range(X.shape[0] // W):
            Xm = ti.Matrix([[X[t * W + k, a] for k in ti.static(range(W))] for a in ti.static(range(n))], ti.f64)
            Pm = ti.Matrix([[p[t * W + k, r] for k in ti.static(range(W))] for r in ti.static(range(rows))], ti.f64)
            F1, J1 = model.rhs_jac_lanes(Xm, Pm)
            F2, J2 = model.rhs_jac_lanes_substeps(Xm, Pm)
            for k in ti.static(range(W)):
                for a in ti.static(range(n)):
                    out[t * W + k, 0, a], out[t * W + k, 1, a] = F1[a, k], F2[a, k]
                for a in ti.static(range(n * n)):
                    out[t * W + k, 0, n + a], out[t * W + k, 1, n + a] = J1[a, k], J2[a, k]

    return run


def _assert_forms_equal(model, X: np.ndarray, rng: np.random.Generator) -> None:
    """Both code forms of f and J bit for bit at the states X, low road, delta 0 and 0.02, with and
    without frozen-side rows (random sides, none frozen included)."""
    N = X.shape[0]
    for delta in (0.0, 0.02):
        pv = api.model_params(road="low", delta=delta, v_eps=0.5).vector()
        for extra in (0, model.n_switches):
            p = np.tile(pv, (N, 1))
            if extra:
                p = np.concatenate([p, rng.choice([-1.0, 0.0, 1.0], size=(N, extra))], axis=1)
            assert p.shape[1] == N_PARAMS + extra
            out = np.zeros((N, 2, model.n + model.n * model.n))
            _rhs_forms(model, p.shape[1])(X, p, out)
            assert np.all(np.isfinite(out))
            assert np.array_equal(out[:, 0].view(np.int64), out[:, 1].view(np.int64)), (delta, extra)


def test_3dof_substep_form_bitwise():
    rng = np.random.default_rng(7)
    N = 64 * W
    X = np.stack([rng.uniform(-10, 10, N), rng.uniform(-1, 1, N), rng.uniform(-40, 40, N)], axis=1)
    X[::5, 2] = rng.uniform(-0.6, 0.6, N)[::5]  # inside and around the low-speed floor
    _assert_forms_equal(api.get_model(3), X, rng)


def test_5dof_substep_form_bitwise():
    rng = np.random.default_rng(11)
    N = 32 * W
    vx = rng.uniform(-40, 40, N)
    vx[::5] = rng.uniform(-0.6, 0.6, N)[::5]  # inside and around the low-speed floor
    re = 0.3
    wheels = (vx / re)[:, None] * (1.0 + rng.uniform(-0.3, 0.3, (N, 2)))  # slip ratios up to +-0.3
    wheels[::7] = rng.uniform(-5, 5, (len(wheels[::7]), 2))  # spinning and locked wheels
    X = np.column_stack([rng.uniform(-10, 10, N), rng.uniform(-1, 1, N), vx, wheels])
    _assert_forms_equal(api.get_model(5), X, rng)
