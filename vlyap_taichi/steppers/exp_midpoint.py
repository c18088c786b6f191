"""An exponential midpoint step (local linearisation at the predicted midpoint) for the state and
the tangent frame: a stiff-capable method whose exponents are those of the flow (the 5-DOF
model's default method).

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
step) with limit = ``h_max`` (20 ms, as the method's default output step ``default_dt``: where the
car rolls one sub-step per output step keeps every exponent within 1e-3), at most ``z_max`` / rho
(rho the energy-scaled spectral bound of :mod:`.rk4_rho`; only cars nearly at rest reach it, 60
measured as accurate as 30), and at most
``h_slow`` while the car heads for vx = 0 (|vx| < ``v_slow`` [m/s] and |vx| < ``t_cross`` [s] *
|dvx/dt|: the sgn factors of eq. 7 make f jump at vx = 0), and at most ``growth`` times the
lane's previous sub-step (at least ``h_seed_min``: after a shortened sub-step the next one does
not first try the whole remaining time); where the local error estimate exceeds ``tol`` the step
is shortened (equal sub-steps again) and the midpoint predicted anew, at most ``max_trials``
predictions per sub-step. The estimate is the defect of the linearisation at the step's start,
r = f(x) - f(xm) - J(xm)(x - xm) = h^2 f''[f, f] / 8 + ..., times h / 3 (the step's error is
h^3 f''[f, f] / 24 to leading order), damped by 1 + h max(0, -J_ii) / 2 along the stiff diagonal
modes, in the norm max_i w_i |e_i| / (1 + |x_i|) with the model's per-state weights
(``Model.error_weights``: the 5-DOF model leaves its wheel speeds out). The engine renormalises
after every sub-step and lands sub-steps on the model's kinks.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..engine.expm import make_expm, matvec
from ..engine.givens import make_frame_step
from ..engine.lanes import OWN_BLOCK, axpy_rows, const_matrix, const_vector, fold, rhs_in_own_block, select_rows
from .base import Stepper
from .rk4_rho import RK4Rho, make_spectral_bound


@dataclass(frozen=True)
class ExpMidpoint(Stepper):
    """Exponential midpoint (local linearisation at the predicted midpoint) for state and frame,
    sub-steps <= h_max, h rho <= z_max, <= h_slow near vx = 0, first trials <= growth x the last
    sub-step, local error <= tol, landing on the model's kinks; Gram-Schmidt every sub-step."""

    name = "exp-midpoint"
    description = (
        "exponential midpoint: state and frame along the flow of the linearisation at the predicted "
        "midpoint xm (x + h phi1(hJ)(f - J(xm - x)), e^{hJ} Q by scaling and squaring, J = J(xm)); "
        "sub-steps h <= min(dt, h_max), h <= h_slow while |vx| < v_slow and |vx| < t_cross |dvx/dt|, "
        "h rho <= z_max, first trials <= growth x the previous sub-step, shortened where the local error "
        "estimate (the linearisation's defect, weighted per state) exceeds tol, landing on the model's "
        "kinks; Gram-Schmidt every sub-step"
    )
    substeps = True
    previous_step = True
    z_resolved = float("inf")
    #: the step is accurate at 20 ms where the car rolls (the error control shortens it in the
    #: spins), so the output step is 20 ms too: sub-steps are at most the output step
    default_dt = 0.02

    h_max: float = 0.02
    z_max: float = 60.0
    h_slow: float = 0.0025
    v_slow: float = 2.0
    t_cross: float = 1.0
    #: local error tolerance (max_i |e_i| / (1 + |x_i|) per sub-step; inf: no error control)
    tol: float = 1e-8
    #: midpoint predictions per sub-step (the last is taken whatever its error)
    max_trials: int = 4
    #: scaling bound of the exponential: alpha / 2^s <= expm_theta (Taylor remainder
    #: :func:`~vlyap_taichi.engine.expm.taylor_remainder`, 2e-14 at 0.5, 1.7e-10 at 1)
    expm_theta: float = 1.0
    max_substeps: int = 200_000
    kink_bisections: int = 12
    #: a sub-step's first trial is at most ``growth`` times the lane's previous sub-step, and at
    #: least ``h_seed_min`` [s] (inf: the bounds alone; below 2, equal sub-steps can stay at half
    #: the output step for good)
    growth: float = 2.0
    h_seed_min: float = 0.001
    #: per-state weights of the local error norm (None: the model's ``error_weights``, else all 1)
    error_weights: tuple[float, ...] | None = None

    def limits(self) -> tuple[int, int]:
        return (self.max_substeps, self.kink_bisections)

    def weights(self, model: Any) -> tuple[float, ...]:
        """The local error norm's weight per state."""
        w = self.error_weights if self.error_weights is not None else model.error_weights
        w = (1.0,) * model.n if w is None else tuple(float(v) for v in w)
        if len(w) != model.n:
            raise ValueError(f"error_weights: {len(w)} values for the {model.n} states of the {model.name} model")
        return w

    def constants(self, model: Any) -> tuple[float, ...]:
        return (self.h_max, self.h_slow, self.v_slow, self.t_cross, self.z_max, self.tol, self.expm_theta,
                float(self.max_trials), self.growth, self.h_seed_min) + self.weights(model)  # fmt: skip

    def model_record(self, model: Any) -> dict[str, Any]:
        return {"error_weights_used": list(self.weights(model))}

    def refined(self, factor: float = 4.0) -> "ExpMidpoint":
        """h_max, h_slow, h_seed_min and z_max / factor, tol / factor^3 (the local error is O(h^3))
        and factor times the sub-step limit."""
        return dataclasses.replace(
            self,
            h_max=self.h_max / factor,
            h_slow=self.h_slow / factor,
            h_seed_min=self.h_seed_min / factor,
            z_max=self.z_max / factor,
            tol=self.tol / factor**3,
            max_substeps=self.max_substeps * int(factor),
        )

    def build_prepare(self, model: Any, W: int) -> Callable[..., Any]:
        """The energy scaling of the spectral bound (that of :class:`RK4Rho`)."""
        return RK4Rho.build_prepare(self, model, W)

    def build(self, model: Any, W: int, frame: bool, kinks: bool) -> Callable[..., Any]:
        n = model.n
        vi = model.speed_index
        rhs = rhs_in_own_block(model.rhs_jac_lanes, n, W)
        branch = model.kink_branch_lanes
        expm_phi = make_expm(n, W, True)
        frame_coordinates, frame_step = make_frame_step(n, W)
        bound = make_spectral_bound(n)
        eye = [1.0 if k // n == k % n else 0.0 for k in range(n * n)]

        @ti.func
        def equal_steps(h: ti.template(), lim: ti.template()):
            """The first of equal sub-steps of at most ``lim`` that land on the end of the remaining
            time h [s] (per lane)."""
            over = h > lim * (1.0 + 1e-12)
            return ti.select(over, h / ti.ceil(h / lim), h)

        @ti.func
        def choose(X: ti.template(), F: ti.template(), JJ: ti.template(), h: ti.template(), C: ti.template(),
                   Sc: ti.template(), h_prev: ti.template()):  # fmt: skip
            """Each lane's first trial sub-step [s] within its remaining time h; C = (h_max, h_slow,
            v_slow, t_cross, z_max, ..., growth, h_seed_min); h_prev the lane's previous sub-step."""
            h_max, h_slow, v_slow, t_cross, z_max = C[0], C[1], C[2], C[3], C[4]
            rho = bound(JJ, Sc)
            lim = ti.select(rho * h_max > z_max, z_max / rho, h_max)
            if ti.static(vi >= 0):
                av = ti.abs(X[vi, :])
                slow = (av < v_slow) & (av < t_cross * ti.abs(F[vi, :]))
                lim = ti.select(slow & (h_slow < h_max), h_slow, lim)
            # at most growth x the previous sub-step: where the error control shortened the last
            # one, the first trial is not the whole remaining time again (one rejection per sub-step)
            seed = ti.max(C[8] * h_prev, C[9])
            lim = ti.select(h_prev > 0.0, ti.min(lim, seed), lim)
            return equal_steps(h, lim)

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
                [fold([A[k * n + r, :] * v[k, :] for k in ti.static(range(n))]) for r in ti.static(range(n))]
            )

        @ti.func
        def predict(X: ti.template(), F0: ti.template(), J0: ti.template(), hh: ti.template()):
            """The predicted midpoint xm = x + (I - h J/2)^-1 h f(x) / 2 (a linearly implicit Euler
            half-step: L-stable; J = J(x), or after a shortened trial J at its midpoint: its O(h^2)
            error moves x1 by O(h^4), the bracket of the step being stationary in xm to first order)."""
            half = 0.5 * hh
            M = ti.Matrix.rows([eye[k] - half * J0[k, :] for k in ti.static(range(n * n))])
            return X + solve(M, scaled(half, F0))

        @ti.func
        def local_error(X: ti.template(), F0: ti.template(), Xm: ti.template(), F: ti.template(),
                        JJ: ti.template(), hh: ti.template(), C: ti.template()):  # fmt: skip
            """The step's estimated local error in units of the tolerance's scale (W,): r = f(x) - f(xm)
            - J(xm)(x - xm), the defect of the linearisation at the step's start (h^2 f''[f, f] / 8
            to leading order), times h / 3 (the step's error is h^3 f''[f, f] / 24), each component
            divided by 1 + h max(0, -J_ii) / 2 as the flow damps it along a stiff diagonal mode (the
            wheel spins); max_i w_i |e_i| / (1 + |x_i|), w = C[10:10 + n] the states' weights."""
            r = F0 - F - matvec(JJ, axpy_rows(X, -1.0, Xm))
            err = const_vector(0.0, W)
            for i in ti.static(range(n)):
                damp = 1.0 + 0.5 * hh * ti.max(-JJ[i * n + i, :], 0.0)
                err = ti.max(err, C[10 + i] * ti.abs(r[i, :]) * (hh / 3.0) / (damp * (1.0 + ti.abs(X[i, :]))))
            return err

        @ti.func
        def exp_midpoint_step(X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(),
                              C: ti.template(), aux: ti.template(), h_prev: ti.template()):  # fmt: skip
            """One sub-step [s]: xm = x + (I - hJ/2)^-1 h f / 2, then with J = J(xm), x1 = x + h phi1(hJ)
            (f(xm) - J (xm - x)) and Q1 = e^{hJ} Q. The step h is the bounds' (``choose``) or, where the
            local error estimate exceeds ``tol``, shortened (h (0.9 / err)^(1/3) within [0.2 h, 0.9 h],
            equal sub-steps to the end of the output step) and the midpoint predicted again, at most
            ``max_trials`` midpoints per sub-step; one (f, J) evaluation per trial in a dynamic loop
            (the model appears once in the kernel). A lane whose step is accepted keeps its midpoint
            while its lane-mates try shorter ones (its f, J are evaluated again there, the same
            values), and one augmented exponential serves all lanes once every lane is accepted."""
            tol, theta = C[5], C[6]
            trials = ti.max(ti.cast(C[7], ti.i32), 1)
            F0 = const_matrix(0.0, n, W)
            Xs = X
            X1 = X
            Q1 = Q
            tr = const_vector(0.0, W)
            hh = h
            hm = h
            kinked = const_vector(0, W, ti.i32)
            pend = const_vector(1, W, ti.i32)
            for it in range(1 + trials):
                F, JJ = rhs(Xs, P)  # a lane whose step is accepted keeps xm: the same f, J again
                if it == 0:
                    F0 = F
                    hh = choose(X, F, JJ, h, C, aux, h_prev)
                else:
                    err = local_error(X, F0, Xs, F, JJ, hh, C) / tol
                    acc = (err <= 1.0) | (it >= trials)
                    pend = pend & (acc == 0)
                    if pend.sum() == 0:  # every lane accepted: one exponential for all of them
                        # the flow of the linearisation at xm, y' = f(xm) + J(xm) (y - xm), from x
                        c = F - matvec(JJ, axpy_rows(Xs, -1.0, X))
                        tr = hh * fold([JJ[r * n + r, :] for r in ti.static(range(n))])
                        hm = hh
                        if ti.static(frame):  # in the frame's coordinates: B = Q^T J Q, Q^T c
                            # B, c, the exponential and the frame step each in a block of its own (compile time)
                            Bh = const_matrix(0.0, n * n, W)
                            ch = const_matrix(0.0, n, W)
                            if OWN_BLOCK:
                                Bh = scaled(hh, frame_coordinates(JJ, Q))
                                ch = scaled(hh, transpose_matvec(Q, c))
                            E, d = expm_phi(Bh, ch, theta)
                            if OWN_BLOCK:
                                X1 = X + matvec(Q, d)
                            if OWN_BLOCK:
                                Q1 = frame_step(Q, E, tr)
                        else:
                            _E, d = expm_phi(scaled(hh, JJ), scaled(hh, c), theta)
                            X1 = X + d
                        if ti.static(kinks):
                            b0 = branch(X, P)
                            kinked = ti.cast((branch(Xs, P) != b0) | (branch(X1, P) != b0), ti.i32)
                    else:  # shorten: h (0.9 / err)^(1/3) within [0.2 h, 0.9 h]
                        shrink = ti.min(ti.max(0.9 * ti.exp(-ti.log(ti.max(err, 1e-300)) / 3.0), 0.2), 0.9)
                        hh = ti.select(pend, equal_steps(h, shrink * hh), hh)
                if pend.sum() == 0:
                    break
                # the first prediction, or again with the shortened step where it was not accepted
                if OWN_BLOCK:
                    Xs = select_rows(pend, predict(X, F0, JJ, hh), Xs)
            return X1, Q1, tr, hm, const_matrix(0.0, n, W), kinked

        return exp_midpoint_step
