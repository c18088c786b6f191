"""Integrators for the state together with its tangent frame, as data plus one Taichi step.

References: classical RK4 (Kutta 1901; Hairer, Norsett & Wanner, *Solving ODEs I*, II.1) applied
to the augmented system x' = f(x), Q' = J(x) Q, the variational equation of Benettin et al.
(Meccanica 15, 1980). The model's right-hand side is evaluated once per stage inside a dynamic
(non-unrolled) stage loop, so the model's code appears once in the compiled kernel: this keeps
the 5-DOF kernel's compile time small.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti


@dataclass(frozen=True)
class Integrator:
    """A time-stepping method as data.

    ``name`` is what the CLI and result metadata call it. ``zmax`` > 0 makes each thread choose
    its own RK4 sub-step h <= dt with h * rho <= zmax, rho a bound on the spectral radius of J at
    the sub-step's start (so the stiff wheel modes are resolved and RK4 stays inside its
    stability region); ``zmax`` = 0 is fixed-step RK4 at dt.

    Low-speed floor: while the car heads for vx = 0 -- |vx| < ``v_slow`` [m/s] and
    |vx| < ``t_cross`` [s] * |dvx/dt| -- the bound used is max(rho, ``rho_slow``) [1/s], i.e.
    h <= zmax / rho_slow. At vx = 0 the model's right-hand side jumps (the sgn(vx) factors of
    eq. 7) and its Jacobian has kinks (|vx| = v_eps), which rho does not see; a spinning car
    that passes through vx = 0 in whole output steps carries a discretisation error of O(h) in
    its tangent frame (measured in README, "Choosing the method"). A car resting or rolling
    slowly at a steady speed is not held to the floor.

    ``kink_bisections`` > 0 (adaptive only, models with a ``kink_branch``): a sub-step whose RK4
    stage states or end lie on another branch of the model's kinks of f or J is shortened by that
    many bisections so that it ends on the kink, and the next one crosses it in ~h 2^-k (RK4
    across a kink is only first-order accurate).
    """

    name: str
    zmax: float = 0.0
    max_substeps: int = 200_000
    description: str = ""
    v_slow: float = 0.0
    rho_slow: float = 0.0
    t_cross: float = 0.0
    kink_bisections: int = 0

    @property
    def adaptive(self) -> bool:
        return self.zmax > 0.0

    def refined(self, factor: float = 4.0) -> "Integrator":
        """The same method with ``zmax`` divided by ``factor`` (the step itself is refined by the caller)."""
        return Integrator(
            self.name,
            self.zmax / factor,
            self.max_substeps * int(factor),
            self.description,
            self.v_slow,
            self.rho_slow,
            self.t_cross,
            self.kink_bisections,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "zmax": self.zmax,
            "max_substeps": self.max_substeps,
            "description": self.description,
            "v_slow": self.v_slow,
            "rho_slow": self.rho_slow,
            "t_cross": self.t_cross,
            "kink_bisections": self.kink_bisections,
        }


RK4 = Integrator("rk4", 0.0, description="classical RK4 at the fixed step dt (the paper's procedure)")
RK4_RHO = Integrator(
    "rk4-rho",
    1.0,
    description="RK4 with per-thread sub-steps h <= dt, h*rho <= zmax (rho >= rho_slow while |vx| < v_slow "
    "and |vx| < t_cross |dvx/dt|), landing on the model's kinks; Gram-Schmidt every sub-step",
    v_slow=2.0,
    rho_slow=400.0,
    t_cross=1.0,
    kink_bisections=12,
)
INTEGRATORS: dict[str, Integrator] = {RK4.name: RK4, RK4_RHO.name: RK4_RHO}


def make_rk4_step(
    rhs_jac: Callable[..., Any],
    n: int,
    inertia: Callable[..., Any] | None = None,
    speed_index: int = -1,
    kink_branch: Callable[..., Any] | None = None,
) -> Callable[..., Any]:
    """A ``ti.func`` ``rk4_step(x, Q, p, h, adaptive, zmax, slow)`` for the model ``rhs_jac``
    (``slow`` = (v_slow, rho_slow, t_cross, rho_min): the low-speed floor of :class:`Integrator`
    and the model's ``rho_min``).

    Returns ``(x1, Q1, trace_integral, h_used, rho, rq, kinked)``: one classical RK4 step of the
    state and the tangent frame, the integral of tr J over the step with the RK4 weights, the step
    taken, the spectral-radius bound of J at the start state, the Rayleigh quotients
    ``rq_j = q_j^T J(x) q_j`` of the start frame's columns (the integrand of the continuous-QR
    exponents), and ``kinked`` = 1 where ``kink_branch(x, p)`` (optional: which branch of the
    model's piecewise terms is active) differs at a stage state or at x1 from the start's, else 0.
    With ``adaptive`` the step is ``h / ceil(h * rho / zmax)``, rho raised to at least
    ``rho_slow`` while |vx| < min(``v_slow``, ``t_cross`` |dvx/dt|), vx = x[speed_index], and to at
    least ``rho_min`` always.

    ``inertia(p) -> vec(n)`` (optional) gives each state's generalised inertia M_i (kg for
    speeds, kg m^2 for rates); the bound is taken in the energy-scaled coordinates
    sqrt(M_i) x_i, where the wheel-spin/vx coupling is nearly symmetric and the bound tight.
    """

    has_inertia = inertia is not None
    vi = speed_index
    has_kinks = kink_branch is not None

    @ti.func
    def spectral_bound(J: ti.template(), p: ti.template()):
        """min(||S J S^-1||_inf, ||S J S^-1||_1) [1/s], S = diag(sqrt(M_i)): a rigorous upper bound
        on the spectral radius of J (eigenvalues are similarity-invariant)."""
        s = ti.Vector.one(ti.f64, n)
        if ti.static(has_inertia):
            s = ti.sqrt(inertia(p))
        rmax = 0.0
        cmax = 0.0
        for r in ti.static(range(n)):
            row = 0.0
            col = 0.0
            for c in ti.static(range(n)):
                row += ti.abs(J[r, c]) * s[r] / s[c]
                col += ti.abs(J[c, r]) * s[c] / s[r]
            rmax = ti.max(rmax, row)
            cmax = ti.max(cmax, col)
        return ti.min(rmax, cmax)

    @ti.func
    def rk4_step(
        x: ti.template(),
        Q: ti.template(),
        p: ti.template(),
        h: ti.f64,
        adaptive: ti.template(),
        zmax: ti.f64,
        slow: ti.template(),
    ):
        """One RK4 step of x' = f(x), Q' = J(x) Q (time in s); four (f, J) evaluations."""
        xs = x
        Qs = Q
        dx = ti.Vector.zero(ti.f64, n)
        dQ = ti.Matrix.zero(ti.f64, n, n)
        tr = 0.0
        hh = h
        rho = 0.0
        rq = ti.Vector.zero(ti.f64, n)
        b0 = 0
        kinked = 0
        if ti.static(has_kinks):
            b0 = kink_branch(x, p)
        for stage in range(4):
            if ti.static(has_kinks):
                if stage > 0 and kink_branch(xs, p) != b0:
                    kinked = 1
            f, J = rhs_jac(xs, p)
            if stage == 0:
                rho = ti.max(spectral_bound(J, p), slow[3])
                if ti.static(vi >= 0):
                    av = ti.abs(x[vi])
                    if av < slow[0] and av < slow[2] * ti.abs(f[vi]):
                        rho = ti.max(rho, slow[1])
                if ti.static(adaptive):
                    if rho * hh > zmax:  # equal sub-steps that land on the end of the interval
                        hh = hh / ti.ceil(rho * hh / zmax)
            K = J @ Qs
            if stage == 0:
                for j in ti.static(range(n)):
                    for r in ti.static(range(n)):
                        rq[j] += Q[r, j] * K[r, j]
            wgt = 1.0 / 6.0
            if stage == 1 or stage == 2:
                wgt = 1.0 / 3.0
            dx += wgt * f
            dQ += wgt * K
            trJ = 0.0
            for r in ti.static(range(n)):
                trJ += J[r, r]
            tr += wgt * trJ
            c = 0.5 * hh
            if stage >= 2:
                c = hh
            xs = x + c * f
            Qs = Q + c * K
        x1 = x + hh * dx
        if ti.static(has_kinks):
            if kink_branch(x1, p) != b0:
                kinked = 1
        return x1, Q + hh * dQ, hh * tr, hh, rho, rq, kinked

    return rk4_step
