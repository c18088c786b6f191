"""An exponential midpoint step (local linearisation at the predicted midpoint) for the state and
the tangent frame: a stiff-capable method whose exponents are those of the flow.

Each sub-step h predicts the midpoint xm by a linearly implicit Euler half-step, then takes the
state and the frame along the exact flow of the linearisation there, y' = f(xm) + J(xm)(y - xm):
x1 = x + h phi1(h J(xm)) (f(xm) - J(xm)(xm - x)) and Q1 = e^{h J(xm)} Q (the local-linearisation
idea of Jimenez and Carbonell, e.g. Appl. Math. Comput. 2002, at the midpoint; phi1 and e^{hJ} as
in exponential Rosenbrock methods, Hochbruck, Ostermann & Schweitzer, SIAM J. Numer. Anal. 47,
2009). Second order for both; exact for linear systems at any step, and a frozen mode with
eigenvalue lambda is mapped by e^{h lambda}, so the stiff exponents are the flow's at any
h lambda (an L-stable implicit map's R(h lambda) is not e^{h lambda}). The predictor's O(h^2)
error moves x1 by O(h^4) only (the bracket is stationary in xm to first order). The trace
integral is h tr J(xm) = ln det of the frame step: the exponent sum is the time average of tr J
by the midpoint rule.

The state and frame steps are one exponential of the augmented matrix in the frame's coordinates
(B = Q^T J Q, Q^T times the bracket), factored by Givens rotations
(:mod:`vlyap_taichi.engine.givens`), so a direction contracted far below the rounding of the
leading ones keeps its norm: every exponent comes from the Gram-Schmidt logs.

Sub-steps: h = t_rem / ceil(t_rem / limit) (equal sub-steps that land on the end of the output
step) with limit = ``h_max``, at most ``z_max`` / rho (rho the energy-scaled spectral bound of
:mod:`.rk4_rho`: beyond h rho = 30 rounding, not the method, would limit the frame), and at most
``h_slow`` while the car heads for vx = 0 (|vx| < ``v_slow`` [m/s] and |vx| < ``t_cross`` [s] *
|dvx/dt|: the sgn factors of eq. 7 make f jump at vx = 0). The engine renormalises after every
sub-step and lands sub-steps on the model's kinks.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..engine.expm import make_expm, matvec
from ..engine.givens import make_frame_step
from ..engine.lanes import axpy_rows, lane_sum
from .base import Stepper
from .rk4_rho import RK4Rho, make_spectral_bound


@dataclass(frozen=True)
class ExpMidpoint(Stepper):
    """Exponential midpoint (local linearisation at the predicted midpoint) for state and frame,
    sub-steps <= h_max, h rho <= z_max, <= h_slow near vx = 0, landing on the model's kinks;
    Gram-Schmidt every sub-step."""

    name = "exp-midpoint"
    description = (
        "exponential midpoint: state and frame along the flow of the linearisation at the predicted "
        "midpoint xm (x + h phi1(hJ)(f - J(xm - x)), e^{hJ} Q by scaling and squaring, J = J(xm)); "
        "sub-steps h <= min(dt, h_max), h <= h_slow while |vx| < v_slow and |vx| < t_cross |dvx/dt|, "
        "h rho <= z_max, landing on the model's kinks; Gram-Schmidt every sub-step"
    )
    substeps = True
    z_resolved = float("inf")

    h_max: float = 0.004
    z_max: float = 30.0
    h_slow: float = 0.0025
    v_slow: float = 2.0
    t_cross: float = 1.0
    #: scaling bound of the exponential, alpha / 2^s <= expm_theta (alpha the Al-Mohy-Higham norm
    #: estimate of :mod:`~vlyap_taichi.engine.expm`; Taylor remainder 2e-14 at 0.5, 1.7e-10 at 1)
    expm_theta: float = 0.5
    max_substeps: int = 200_000
    kink_bisections: int = 12

    def limits(self) -> tuple[int, int]:
        return (self.max_substeps, self.kink_bisections)

    def constants(self, model: Any) -> tuple[float, ...]:
        return (self.h_max, self.h_slow, self.v_slow, self.t_cross, self.z_max, self.expm_theta)

    def refined(self, factor: float = 4.0) -> "ExpMidpoint":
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
        eye = [1.0 if k // n == k % n else 0.0 for k in range(n * n)]

        @ti.func
        def choose(X: ti.template(), F: ti.template(), JJ: ti.template(), h: ti.template(), C: ti.template(),
                   Sc: ti.template()):  # fmt: skip
            """Each lane's sub-step [s] within its remaining time h; C = (h_max, h_slow, v_slow,
            t_cross, z_max, expm_theta)."""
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
        def solve(M: ti.template(), b: ti.template()):
            """M^-1 b per lane by Gaussian elimination with partial pivoting (rows swapped by selects)."""
            A = [M[k, :] for k in ti.static(range(n * n))]
            y = [b[r, :] for r in ti.static(range(n))]
            for j in ti.static(range(n)):
                for i in ti.static(range(j + 1, n)):  # the largest |A[., j]| at or below row j to row j
                    swap = ti.abs(A[i * n + j]) > ti.abs(A[j * n + j])
                    for k in ti.static(range(j, n)):
                        u, v = A[j * n + k], A[i * n + k]
                        A[j * n + k] = ti.select(swap, v, u)
                        A[i * n + k] = ti.select(swap, u, v)
                    u, v = y[j], y[i]
                    y[j] = ti.select(swap, v, u)
                    y[i] = ti.select(swap, u, v)
                inv = 1.0 / A[j * n + j]
                for i in ti.static(range(j + 1, n)):
                    m = A[i * n + j] * inv
                    for k in ti.static(range(j + 1, n)):
                        A[i * n + k] = A[i * n + k] - m * A[j * n + k]
                    y[i] = y[i] - m * y[j]
            for j in ti.static(range(n - 1, -1, -1)):
                acc = y[j]
                for k in ti.static(range(j + 1, n)):
                    acc = acc - A[j * n + k] * y[k]
                y[j] = acc / A[j * n + j]
            return ti.Matrix.rows(y)

        @ti.func
        def transpose_matvec(A: ti.template(), v: ti.template()):
            """A^T v per lane: (n*n, W) x (n, W) -> (n, W)."""
            return ti.Matrix.rows(
                [lane_sum([A[k * n + r, :] * v[k, :] for k in ti.static(range(n))]) for r in ti.static(range(n))]
            )

        @ti.func
        def exp_midpoint_step(
            X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(), C: ti.template(), aux: ti.template()
        ):
            """One sub-step [s]: xm = x + (I - hJ/2)^-1 h f / 2, then with J = J(xm), x1 = x + h phi1(hJ)
            (f(xm) - J (xm - x)) and Q1 = e^{hJ} Q; two (f, J) evaluations, one 5 x 5 solve and one
            augmented exponential, in a dynamic two-stage loop (the model appears once in the kernel)."""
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
                    # the predicted midpoint xm: a linearly implicit Euler half-step (L-stable; its
                    # O(h^2) error moves x1 by O(h^4): c below is stationary in xm to first order)
                    half = 0.5 * hh
                    M = ti.Matrix.rows([eye[k] - half * JJ[k, :] for k in ti.static(range(n * n))])
                    Xs = X + solve(M, scaled(half, F))
                else:
                    # the flow of the linearisation at xm, y' = f(xm) + J(xm) (y - xm), from x
                    c = F - matvec(JJ, axpy_rows(Xs, -1.0, X))
                    tr = hh * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
                    if ti.static(frame):  # in the frame's coordinates: B = Q^T J Q, Q^T c
                        E, d = expm_phi(scaled(hh, frame_coordinates(JJ, Q)), scaled(hh, transpose_matvec(Q, c)), C[5])
                        X1 = X + matvec(Q, d)
                        Q1 = frame_step(Q, E, tr)
                    else:
                        _E, d = expm_phi(scaled(hh, JJ), scaled(hh, c), C[5])
                        X1 = X + d
                if ti.static(kinks):
                    kinked |= branch(Xs, P) != b0
            if ti.static(kinks):
                kinked |= branch(X1, P) != b0
            return X1, Q1, tr, hh, ti.Matrix.zero(ti.f64, n, W), kinked

        return exp_midpoint_step
