"""RK4 with per-lane sub-steps bounded by the spectral radius of J: the 2- and 3-DOF default method.

Each lane takes h = t_rem / ceil(t_rem * rho / zmax) where t_rem * rho > zmax (equal sub-steps
that land on the end of the output step), rho an energy-scaled bound on the spectral radius of J
at the sub-step's start, so RK4 resolves the stiff wheel-spin and tyre modes and stays inside its
monotone stability range (|z| <= 1.596). Low-speed floor: while the car heads for vx = 0
(|vx| < ``v_slow`` [m/s] and |vx| < ``t_cross`` [s] * |dvx/dt|) rho >= ``rho_slow`` [1/s]; at
vx = 0 the right-hand side jumps (sgn factors of eq. 7) and J has kinks that rho does not see.
A model may scale zmax (``Model.zmax_factor``) and floor rho (``Model.rho_min``). The engine
renormalises after every sub-step and lands sub-steps on the model's kinks (``kink_bisections``).

At rest (``exact_at_rest``): a lane whose sub-step left its state bitwise unchanged (RK4 would
repeat that step forever: a car that came to rest or recovered to straight driving, vy = w = 0 to
the last bit at constant vx) advances its frame by the exact propagator e^{hJ} of its constant
Jacobian, one step per output step (:mod:`vlyap_taichi.engine.sub_steps`). A resting car's
lateral tyre modes (near -C/(m v_eps), a few hundred 1/s) would otherwise cost it two or three
sub-steps per output step for the rest of the run.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..engine.lanes import OWN_BLOCK, const_matrix, lane_sum, rayleigh_quotients
from .base import Stepper
from .rk4 import make_rk4_lanes


def make_spectral_bound(n: int) -> Callable[..., Any]:
    """A ``ti.func`` ``(JJ (n*n, W), Sc (n*n, W)) -> rho (W,)``."""
    nn = n * n

    @ti.func
    def spectral_bound(JJ: ti.template(), Sc: ti.template()):
        """min(||S J S^-1||_inf, ||S J S^-1||_1) [1/s] per lane, S = diag(sqrt(M_i)), Sc[r*n + c] =
        s_r / s_c: a rigorous upper bound on the spectral radius of J (eigenvalues are
        similarity-invariant; in these energy-scaled coordinates the wheel-spin/vx coupling is
        nearly symmetric and the bound tight)."""
        A = [ti.abs(JJ[k, :]) * Sc[k, :] for k in ti.static(range(nn))]
        rmax = lane_sum([A[c] for c in ti.static(range(n))])
        cmax = lane_sum([A[r * n] for r in ti.static(range(n))])
        for k in ti.static(range(1, n)):
            row = lane_sum([A[k * n + c] for c in ti.static(range(n))])
            col = lane_sum([A[r * n + k] for r in ti.static(range(n))])
            rmax = ti.select(row > rmax, row, rmax)  # select, not ti.max: measured faster here
            cmax = ti.select(col > cmax, col, cmax)
        return ti.select(cmax < rmax, cmax, rmax)

    return spectral_bound


@dataclass(frozen=True)
class RK4Rho(Stepper):
    """RK4 sub-stepped so that h * rho(J) <= zmax (times the model's zmax_factor), with the
    low-speed floor and kink landing; Gram-Schmidt every sub-step."""

    name = "rk4-rho"
    description = (
        "RK4 with per-thread sub-steps h <= dt, h*rho <= zmax (rho >= rho_slow while |vx| < v_slow "
        "and |vx| < t_cross |dvx/dt|), landing on the model's kinks; Gram-Schmidt every sub-step"
    )
    substeps = True

    zmax: float = 1.0
    max_substeps: int = 200_000
    v_slow: float = 2.0
    rho_slow: float = 400.0
    t_cross: float = 1.0
    kink_bisections: int = 12
    exact_at_rest: bool = True

    def cache_key(self) -> tuple[Any, ...]:
        return (*super().cache_key(), self.exact_at_rest)

    def limits(self) -> tuple[int, int]:
        return (self.max_substeps, self.kink_bisections)

    def constants(self, model: Any) -> tuple[float, ...]:
        return (self.zmax * model.zmax_factor, self.v_slow, self.rho_slow, self.t_cross, model.rho_min)

    def model_record(self, model: Any) -> dict[str, float]:
        return {"zmax_used": self.zmax * model.zmax_factor, "rho_min_used": model.rho_min}

    def refined(self, factor: float = 4.0) -> "RK4Rho":
        """zmax / factor and factor times the sub-step limit."""
        return dataclasses.replace(self, zmax=self.zmax / factor, max_substeps=self.max_substeps * int(factor))

    def build_prepare(self, model: Any, W: int) -> Callable[..., Any]:
        n, nn, P = model.n, model.n * model.n, model.n_params
        inertia = model.inertia
        has_inertia = inertia is not None

        @ti.func
        def energy_scaling(Pm: ti.template()):
            """Sc (n*n, W): s_r / s_c with s = sqrt of the model's generalised inertia (1 without)."""
            Sc = const_matrix(1.0, nn, W)
            if ti.static(has_inertia):
                if OWN_BLOCK:
                    for lane in ti.static(range(W)):
                        sq = ti.sqrt(inertia(ti.Vector([Pm[k, lane] for k in ti.static(range(P))], ti.f64)))
                        for k in ti.static(range(nn)):
                            Sc[k, lane] = sq[k // n] / sq[k % n]
            return Sc

        return energy_scaling

    def build(self, model: Any, W: int, frame: bool, kinks: bool) -> Callable[..., Any]:
        n = model.n
        vi = model.speed_index
        bound = make_spectral_bound(n)

        @ti.func
        def choose(X: ti.template(), F: ti.template(), JJ: ti.template(), K: ti.template(), Q: ti.template(),
                   h: ti.template(), C: ti.template(), Sc: ti.template()):  # fmt: skip
            """Each lane's sub-step [s] within its remaining time h, and the start frame's
            Rayleigh quotients; C = (zmax, v_slow, rho_slow, t_cross, rho_min)."""
            zmax, v_slow, rho_slow, t_cross, rho_min = C[0], C[1], C[2], C[3], C[4]
            rho = bound(JJ, Sc)
            # the floor of the bound per lane, applied by one select (two selects in a row left part
            # of the loop scalar: 408 <2 x double> ops in the optimised IR against 52)
            lowest = ti.Vector([rho_min for _ in ti.static(range(W))], ti.f64)
            if ti.static(vi >= 0):
                av = ti.abs(X[vi, :])
                slow = (av < v_slow) & (av < t_cross * ti.abs(F[vi, :]))
                lowest = ti.select(slow, ti.max(rho_slow, rho_min), rho_min)
            rho = ti.select(rho < lowest, lowest, rho)
            over = rho * h > zmax  # equal sub-steps that land on the end of the output step
            hh = ti.select(over, h / ti.ceil(rho * h / zmax), h)
            rq = ti.Matrix.zero(ti.f64, n, W)
            if ti.static(frame):
                rq = rayleigh_quotients(Q, K)
            return hh, rq

        return make_rk4_lanes(model, W, frame, kinks, choose)
