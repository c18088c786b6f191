"""Trajectories for phase portraits: a Taichi kernel that integrates states only and records them.

The same model function (``model.rhs_jac``) and the same RK4 step function
(:func:`vlyap_taichi.integrators.make_rk4_step`, here with a zero tangent frame, so only the state
matters) at the fixed step ``dt`` as the Lyapunov kernel: a phase portrait shows exactly the
trajectories whose exponents a run computes. One thread per initial point; every ``every``-th state is stored
in an ndarray of shape (N, nsamples, n). A trajectory that leaves the finite numbers (or exceeds
``escape`` in any component) stops there: its later samples are NaN and its status is 1.

:func:`equilibrium_2dof` finds the 2-DOF steady state (f(vy, w) = 0, paper eq. 1) by Newton's
method on the model's own f and J.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import taichi as ti

from . import backend
from .integrators import RK4_RHO, make_rk4_step
from .lyapunov import steps_for
from .models.base import Model

_KERNELS: dict[int, Any] = {}


def _build(model: Model) -> Any:
    n, P, rhs_jac = model.n, model.n_params, model.rhs_jac
    nan = math.nan
    rk4_step = make_rk4_step(rhs_jac, n, model.inertia, model.speed_index)  # the Lyapunov kernel's step, zero frame

    @ti.kernel
    def record(
        x0: ti.types.ndarray(dtype=ti.f64, ndim=2),
        params: ti.types.ndarray(dtype=ti.f64, ndim=1),
        out: ti.types.ndarray(dtype=ti.f64, ndim=3),
        status: ti.types.ndarray(dtype=ti.i32, ndim=1),
        nsteps: ti.i32,
        every: ti.i32,
        dt: ti.f64,
        escape: ti.f64,
        zmax: ti.f64,
        v_slow: ti.f64,
        rho_slow: ti.f64,
        t_cross: ti.f64,
        rho_min: ti.f64,
    ):
        for i in range(x0.shape[0]):
            p = ti.Vector([params[k] for k in ti.static(range(P))], ti.f64)
            xv = ti.Vector([x0[i, a] for a in ti.static(range(n))], ti.f64)
            Q0 = ti.Matrix.zero(ti.f64, n, n)
            for a in ti.static(range(n)):
                out[i, 0, a] = xv[a]
            st = 0
            for s in range(nsteps):
                t_rem = dt  # sub-steps as in rk4-rho: h * spectral bound <= zmax (stiff wheel modes)
                while st == 0 and t_rem > 1e-12 * dt:
                    x1, _Q1, _tr, h, _rho, _rq, _k = rk4_step(
                        xv, Q0, p, t_rem, True, zmax, ti.Vector([v_slow, rho_slow, t_cross, rho_min], ti.f64)
                    )
                    t_rem -= h
                    for a in ti.static(range(n)):
                        if not ti.abs(x1[a]) <= escape:  # also catches NaN
                            st = 1
                    if st == 0:
                        xv = x1
                if (s + 1) % every == 0:
                    k = (s + 1) // every
                    for a in ti.static(range(n)):
                        out[i, k, a] = ti.select(st == 0, xv[a], nan)
            status[i] = st

    return record


def _kernel(model: Model) -> Any:
    if id(model) not in _KERNELS:
        _KERNELS[id(model)] = _build(model)
    return _KERNELS[id(model)]


@dataclass
class Trajectories:
    """Recorded states ``states`` (N, nsamples, n) at times ``t`` (nsamples,) [s]; ``status`` 0 =
    finite to the end, 1 = left the finite range (samples after that are NaN)."""

    t: np.ndarray
    states: np.ndarray
    status: np.ndarray
    state_names: tuple[str, ...]


def trajectories(
    model: Model,
    x0: np.ndarray,
    params: np.ndarray,
    *,
    t_end: float,
    dt: float = 0.01,
    every: int = 1,
    escape: float = 1e8,
    zmax: float = RK4_RHO.zmax,
) -> Trajectories:
    """Integrate every row of ``x0`` (N, n) by RK4 at ``dt`` (sub-stepped as the default method
    does where h * spectral bound would exceed ``zmax`` times the model's ``zmax_factor``, with its
    low-speed floor; ``zmax = 0``:
    fixed steps) to ``t_end`` [s], keeping every ``every``-th state (and the initial one)."""
    backend.ensure()
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    if x0.ndim != 2 or x0.shape[1] != model.n:
        raise ValueError(f"x0 must have shape (N, {model.n}), got {x0.shape}")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    nsteps = steps_for(t_end, dt)
    nsamples = nsteps // every + 1
    out = np.zeros((x0.shape[0], nsamples, model.n))
    status = np.zeros(x0.shape[0], np.int32)
    if x0.shape[0]:
        _kernel(model)(
            x0,
            np.ascontiguousarray(params, np.float64).ravel(),
            out,
            status,
            nsteps,
            every,
            dt,
            escape,
            zmax * model.zmax_factor if zmax > 0 else 1e300,
            RK4_RHO.v_slow if zmax > 0 else 0.0,
            RK4_RHO.rho_slow,
            RK4_RHO.t_cross,
            model.rho_min if zmax > 0 else 0.0,
        )
    t = np.arange(nsamples) * every * dt
    return Trajectories(t, out, status, tuple(model.state_names))


def equilibrium_2dof(
    params: np.ndarray, guess: tuple[float, float] = (0.0, 0.0), tol: float = 1e-10
) -> np.ndarray | None:
    """The 2-DOF steady state (vy [m/s], w [rad/s]) with f = 0 near ``guess`` (Newton on the
    model's exact J), or None if Newton does not converge."""
    from .models import DOF2
    from .models.evaluate import evaluate

    x = np.array([guess], dtype=np.float64)
    for _ in range(50):
        f, J = evaluate(DOF2, x, params)
        if not np.all(np.isfinite(f)) or not np.all(np.isfinite(J)):
            return None
        try:
            dx = np.linalg.solve(J[0], -f[0])
        except np.linalg.LinAlgError:
            return None
        x = x + dx[None, :]
        if math.hypot(*dx) < tol * (1.0 + math.hypot(*x[0])):
            f, _ = evaluate(DOF2, x, params)
            return x[0] if np.all(np.abs(f) < 1e-6) else None
    return None
