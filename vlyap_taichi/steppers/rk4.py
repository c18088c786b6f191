"""Classical RK4 at the fixed output step dt: the paper's procedure.

Kutta (1901); Hairer, Norsett & Wanner, *Solving ODEs I*, II.1, applied to the augmented system
x' = f(x), Q' = J(x) Q. :func:`make_rk4_lanes` is the RK4 stage loop both RK4 steppers share
(this module's fixed step, and :mod:`.rk4_rho`'s sub-stepped one, which passes its step-size rule).
The stage loop is dynamic (not unrolled), so the model's code appears once in the compiled kernel.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..engine.lanes import axpy_rows, lane_sum, rhs_in_own_block, tangent_product_for
from .base import Stepper


def make_rk4_lanes(
    model: Any, W: int, frame: bool, kinks: bool, choose: Callable[..., Any] | None = None
) -> Callable[..., Any]:
    """The RK4 lane step of the :meth:`Stepper.build` contract. ``choose(X, F, JJ, K, Q, h, C, aux)
    -> (hh, rq)`` (optional, static) picks each lane's step from the first stage's f and J."""
    n = model.n
    nn = n * n
    rhs = model.rhs_jac_lanes
    if choose is not None and model.rhs_jac_lanes_substeps is not None:
        rhs = model.rhs_jac_lanes_substeps  # sub-steps: the model's code form for them
    branch = model.kink_branch_lanes
    adaptive = choose is not None
    if adaptive:  # the sub-step driver's kernel is much bigger than the model: its own block
        rhs = rhs_in_own_block(rhs, n, W)

    @ti.func
    def no_tangent(JJ: ti.template(), Qs: ti.template()):
        """The frame is off: no tangent directions to advance."""
        return ti.Matrix.zero(ti.f64, nn, W)

    tangent = tangent_product_for(n, model.jacobian_zeros) if frame else no_tangent

    @ti.func
    def rk4_step(
        X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(), C: ti.template(), aux: ti.template()
    ):
        """One RK4 step [s] of x' = f(x) (and Q' = J(x) Q) for W lanes; four (f, J) evaluations."""
        Xs = X
        Qs = Q
        dX = ti.Matrix.zero(ti.f64, n, W)
        dQ = ti.Matrix.zero(ti.f64, nn, W)
        tr = ti.Vector.zero(ti.f64, W)
        hh = h
        rq = ti.Matrix.zero(ti.f64, n, W)
        b0 = ti.Vector.zero(ti.i32, W)
        kinked = ti.Vector.zero(ti.i32, W)
        if ti.static(kinks):
            b0 = branch(X, P)
        for stage in range(4):
            if ti.static(kinks):
                if stage > 0:
                    kinked |= branch(Xs, P) != b0
            F, JJ = rhs(Xs, P)
            K = tangent(JJ, Qs)
            if ti.static(adaptive):
                if stage == 0:
                    hh, rq = choose(X, F, JJ, K, Q, h, C, aux)
            wgt = 1.0 / 6.0
            if stage == 1 or stage == 2:
                wgt = 1.0 / 3.0
            dX += wgt * F
            if ti.static(frame):
                dQ += wgt * K
            tr += wgt * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
            c = 0.5 * hh
            if stage >= 2:
                c = hh
            Xs = axpy_rows(X, c, F)
            if ti.static(frame):
                Qs = axpy_rows(Q, c, K)
        X1 = axpy_rows(X, hh, dX)
        Q1 = Q
        if ti.static(frame):
            Q1 = axpy_rows(Q, hh, dQ)
        if ti.static(kinks):
            kinked |= branch(X1, P) != b0
        return X1, Q1, hh * tr, hh, rq, kinked

    return rk4_step


@dataclass(frozen=True)
class RK4(Stepper):
    """Classical RK4 at the fixed step dt, Gram-Schmidt every ``renorm`` steps (the paper's method)."""

    name = "rk4"
    description = "classical RK4 at the fixed step dt (the paper's procedure)"

    def build(self, model: Any, W: int, frame: bool, kinks: bool) -> Callable[..., Any]:
        return make_rk4_lanes(model, W, frame, False)
