"""Exponential Rosenbrock-Euler for the state and an exponential midpoint step for the tangent
frame: a stiff-capable method whose exponents are those of the flow.

State (Hochbruck, Ostermann & Schweitzer, SIAM J. Numer. Anal. 47, 2009, the exponential
Rosenbrock-Euler method, order 2): x1 = x + h phi1(h J(x)) f(x), exact for linear systems at any
step. Frame: Q1 = e^{h J(xm)} Q with xm = (x + x1) / 2, the first Magnus term at the midpoint
(Iserles & Norsett, Phil. Trans. R. Soc. A 357, 1999; order 2). A frozen mode with eigenvalue
lambda is mapped by e^{h lambda}, so a stiff direction's exponent is lambda at any h lambda: the
step follows accuracy, not stability, unlike L-stable implicit maps, whose R(h lambda) is not
e^{h lambda}. The trace integral is h tr J(xm) = ln det of the frame step, so the exponent sum is
the time average of tr J on the midpoint rule.

Step size: h = t_rem / ceil(t_rem / h_max) (equal sub-steps that land on the end of the output
step); while the car heads for vx = 0 (|vx| < ``v_slow`` [m/s] and |vx| < ``t_cross`` [s] *
|dvx/dt|) at most ``h_slow``: at vx = 0 the right-hand side jumps (sgn factors of eq. 7). The
engine renormalises after every sub-step and lands sub-steps on the model's kinks. The frame
step is taken in the frame's coordinates and factored by Givens rotations
(:mod:`vlyap_taichi.engine.givens`), so a direction contracted far below the rounding of the
leading ones keeps its norm: every exponent comes from the Gram-Schmidt logs at any h lambda.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..engine.expm import make_expm
from ..engine.givens import make_frame_step
from ..engine.lanes import axpy_rows, lane_sum
from .base import Stepper
from .rk4_rho import RK4Rho, make_spectral_bound


@dataclass(frozen=True)
class ExpRB(Stepper):
    """Exponential Rosenbrock-Euler state, exponential-midpoint frame, sub-steps <= h_max (<= h_slow
    near vx = 0), landing on the model's kinks; Gram-Schmidt every sub-step."""

    name = "exprb"
    description = (
        "exponential Rosenbrock-Euler state x + h phi1(hJ) f, frame e^{hJ(midpoint)} Q (scaling and "
        "squaring); sub-steps h <= min(dt, h_max), h <= h_slow while |vx| < v_slow and |vx| < t_cross "
        "|dvx/dt|, landing on the model's kinks; Gram-Schmidt every sub-step"
    )
    substeps = True
    z_resolved = float("inf")

    h_max: float = 0.01
    z_max: float = 30.0
    h_slow: float = 0.0025
    v_slow: float = 2.0
    t_cross: float = 1.0
    max_substeps: int = 200_000
    kink_bisections: int = 12

    def limits(self) -> tuple[int, int]:
        return (self.max_substeps, self.kink_bisections)

    def constants(self, model: Any) -> tuple[float, ...]:
        return (self.h_max, self.h_slow, self.v_slow, self.t_cross, self.z_max)

    def refined(self, factor: float = 4.0) -> "ExpRB":
        """h_max, h_slow and z_max / factor and factor times the sub-step limit."""
        return dataclasses.replace(
            self,
            h_max=self.h_max / factor,
            h_slow=self.h_slow / factor,
            z_max=self.z_max / factor,
            max_substeps=self.max_substeps * int(factor),
        )

    def build_prepare(self, model: Any, W: int) -> Callable[..., Any]:
        """The energy scaling of the spectral bound (that of :class:`RK4Rho`)."""
        return RK4Rho.build_prepare(self, model, W)

    def build(self, model: Any, W: int, frame: bool, kinks: bool) -> Callable[..., Any]:
        n = model.n
        vi = model.speed_index
        rhs = model.rhs_jac_lanes
        branch = model.kink_branch_lanes
        expm_phi = make_expm(n, W, True)
        frame_coordinates, frame_step = make_frame_step(n, W)
        bound = make_spectral_bound(n)

        @ti.func
        def choose(X: ti.template(), F: ti.template(), JJ: ti.template(), h: ti.template(), C: ti.template(),
                   Sc: ti.template()):  # fmt: skip
            """Each lane's sub-step [s] within its remaining time h; C = (h_max, h_slow, v_slow,
            t_cross, z_max)."""
            h_max, h_slow, v_slow, t_cross, z_max = C[0], C[1], C[2], C[3], C[4]
            rho = bound(JJ, Sc)
            lim = ti.select(rho * h_max > z_max, z_max / rho, h_max)
            if ti.static(vi >= 0):
                av = ti.abs(X[vi, :])
                slow = (av < v_slow) & (av < t_cross * ti.abs(F[vi, :]))
                lim = ti.select(slow & (h_slow < h_max), h_slow, lim)
            over = h > lim * (1.0 + 1e-12)  # equal sub-steps that land on the end of the output step
            return ti.select(over, h / ti.ceil(h / lim), h)

        @ti.func
        def scaled(hh: ti.template(), A: ti.template()):
            """hh A row by row, hh one value per lane."""
            return ti.Matrix.rows([hh * A[r, :] for r in ti.static(range(A.n))])

        @ti.func
        def exprb_step(
            X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(), C: ti.template(), aux: ti.template()
        ):
            """One sub-step [s]: x1 = x + h phi1(hJ) f (Hochbruck-Ostermann-Schweitzer 2009),
            Q1 = e^{h J((x + x1)/2)} Q; two (f, J) evaluations and two n x n exponentials, in a
            dynamic two-stage loop (the model and the exponential appear once in the kernel)."""
            Xs = X
            X1 = X
            Q1 = Q
            hh = h
            tr = ti.Vector.zero(ti.f64, W)
            b0 = ti.Vector.zero(ti.i32, W)
            kinked = ti.Vector.zero(ti.i32, W)
            if ti.static(kinks):
                b0 = branch(X, P)
            for stage in range(2):
                F, JJ = rhs(Xs, P)
                if stage == 0:
                    hh = choose(X, F, JJ, h, C, aux)
                A = JJ
                if ti.static(frame):
                    if stage == 1:
                        A = frame_coordinates(JJ, Q)  # B = Q^T J Q: the frame step in its own coordinates
                if stage == 0 or ti.static(frame):
                    E, d = expm_phi(scaled(hh, A), scaled(hh, F))
                    if stage == 0:
                        X1 = axpy_rows(X, 1.0, d)
                        Xs = axpy_rows(X, 0.5, d)
                    else:
                        tr = hh * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
                        Q1 = frame_step(Q, E, tr)
                if ti.static(not frame):
                    if stage == 1:
                        tr = hh * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
                if ti.static(kinks):
                    kinked |= branch(Xs, P) != b0
            if ti.static(kinks):
                kinked |= branch(X1, P) != b0
            return X1, Q1, tr, hh, ti.Matrix.zero(ti.f64, n, W), kinked

        return exprb_step
