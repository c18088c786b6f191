"""Evaluate a model's f and J at many states in one launch (tests, diagnostics, plotting)."""

from typing import Any

import numpy as np
import taichi as ti

from .. import backend
from .base import Model

_CACHE: dict[int, Any] = {}


def _kernel(model: Model) -> Any:
    if id(model) in _CACHE:
        return _CACHE[id(model)]
    n, P, rhs_jac = model.n, model.n_params, model.rhs_jac

    @ti.kernel
    def evaluate(
        X: ti.types.ndarray(dtype=ti.f64, ndim=2),
        params: ti.types.ndarray(dtype=ti.f64, ndim=1),
        F: ti.types.ndarray(dtype=ti.f64, ndim=2),
        Jout: ti.types.ndarray(dtype=ti.f64, ndim=3),
    ):
        for i in range(X.shape[0]):
            p = ti.Vector([params[k] for k in ti.static(range(P))], ti.f64)
            x = ti.Vector([X[i, a] for a in ti.static(range(n))], ti.f64)
            f, J = rhs_jac(x, p)
            for a in ti.static(range(n)):
                F[i, a] = f[a]
                for b in ti.static(range(n)):
                    Jout[i, a, b] = J[a, b]

    _CACHE[id(model)] = evaluate
    return evaluate


def evaluate(model: Model, X: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f (N, n) and J (N, n, n) of ``model`` at the states ``X`` (N, n) for one parameter vector."""
    backend.ensure()
    X = np.ascontiguousarray(X, dtype=np.float64)
    F = np.zeros_like(X)
    J = np.zeros((X.shape[0], model.n, model.n))
    _kernel(model)(X, np.ascontiguousarray(params, np.float64), F, J)
    return F, J
