"""The model contract: a dimension, state names/units, and one lane-form Taichi function giving f and J."""

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import taichi as ti


def scalar_rhs_jac(lanes_fn: Callable[..., Any], n: int, n_params: int) -> Callable[..., Any]:
    """The one-point ``ti.func`` (x: vec(n), p: vec(n_params)) -> (f: vec(n), J: mat(n, n)) of a lane function."""

    @ti.func
    def rhs_jac(x: ti.template(), p: ti.template()):
        """f and the exact J of one point: the lane function with W = 1."""
        X = ti.Matrix([[x[a]] for a in ti.static(range(n))], ti.f64)
        Pm = ti.Matrix([[p[k]] for k in ti.static(range(n_params))], ti.f64)
        F, JJ = lanes_fn(X, Pm)
        f = ti.Vector([F[a, 0] for a in ti.static(range(n))], ti.f64)
        J = ti.Matrix([[JJ[a * n + b, 0] for b in ti.static(range(n))] for a in ti.static(range(n))], ti.f64)
        return f, J

    return rhs_jac


@dataclass(frozen=True, eq=False)
class Model:
    """One ODE model x' = f(x; p) as data.

    ``rhs_jac_lanes`` is a ``ti.func`` ``(X: mat(n, W), P: mat(n_params, W)) -> (F: mat(n, W),
    JJ: mat(n*n, W))`` computing the right-hand side and its exact Jacobian (row a*n + b = dJ_ab)
    together for W points (they share every transcendental), in the lane layout of
    :mod:`vlyap_taichi.engine.lanes`; ``rhs_jac`` is the same for one point. ``speed_index`` is the
    state index of the longitudinal speed vx (-1 when vx is not a state); the engine tracks min |vx|
    and sign changes of that component.

    Vehicle models also say how a partial initial state is completed (``complete``), how a
    trajectory's end is labelled (``outcome``) and which inputs they refuse (``check``); ``dof`` is
    the CLI's spelling (``--dof``).
    """

    name: str
    n: int
    n_params: int
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    rhs_jac_lanes: Callable[..., Any] = field(repr=False)
    #: optional: ``rhs_jac_lanes`` in another code form (the same values, bit for bit) for the
    #: sub-stepping RK4 step, where LLVM compiles that form faster (None: ``rhs_jac_lanes``)
    rhs_jac_lanes_substeps: Callable[..., Any] | None = field(default=None, repr=False)
    speed_index: int = -1
    #: optional ``ti.func`` ``(p) -> vec(n)``: generalised inertia of each state (for step control)
    inertia: Callable[..., Any] | None = field(default=None, repr=False)
    #: optional lane ``ti.func`` ``(X, P) -> ivec(W)``: which branch of the model's piecewise terms
    #: (max, |.|, sgn) is active; the sub-stepping engine lands its sub-steps on the kinks where it changes
    kink_branch_lanes: Callable[..., Any] | None = field(default=None, repr=False)
    #: switching surfaces g_k(x) = 0 across which f jumps: their number and the optional lane
    #: ``ti.func`` ``(X, P) -> (G (k, W), DG (k*n, W), active (W,))`` giving g_k, grad g_k (row
    #: k*n + a = dg_k/dx_a) and the lanes where the jumps are genuine. ``rhs_jac_lanes`` reads one
    #: extra parameter row per switch when the step loop appends them (+1/-1: the side of g_k whose
    #: f to take, frozen for a step; 0: the side the state is on), so the loop can integrate one
    #: smooth field per step, land on each crossing and map the frame by the saltation matrix
    n_switches: int = 0
    switch_lanes: Callable[..., Any] | None = field(default=None, repr=False)
    #: optional NumPy ``(params (cases, n_params)) -> bool (cases,)``: the cases whose f jumps across
    #: a switch (None: assume every case may); a launch with none compiles no switch landing
    switches_jump: Callable[..., Any] | None = field(default=None, repr=False)
    #: the sub-stepped method's zmax is multiplied by this for the model (3-DOF: 1.5, still inside
    #: RK4's monotone range |z| <= 1.596, fewer sub-steps for its resting cars; 5-DOF: 0.5, for its
    #: stiff wheel-spin modes; measured in README, "Choosing the method")
    zmax_factor: float = 1.0
    #: the sub-stepped method's spectral bound is at least this [1/s] for the model (5-DOF: 400, so
    #: sub-steps of <= 1.25 ms through spins whose saturated tyres hide their fast dynamics from rho)
    rho_min: float = 0.0
    #: per-state weights of an error-controlled stepper's local error norm (``exp-midpoint``; None:
    #: every state 1). 5-DOF: the wheel speeds 0, the body states 1 (measured in README, "Choosing
    #: the method": the same accuracy against the tight reference with 10 % fewer sub-steps)
    error_weights: tuple[float, ...] | None = None
    #: entries (a, c) of J that are zero at every state (5-DOF: each wheel's spin does not depend on
    #: the other wheel's); the RK4 tangent step leaves their products out of J Q (same values)
    jacobian_zeros: tuple[tuple[int, int], ...] = ()
    description: str = ""
    reference: str = ""
    #: the CLI's ``--dof`` value (vehicle models)
    dof: int | None = None
    #: ``complete(vw (N, k), vx0, params) -> x0 (N, n)``: full initial states from (vy, w[, vx])
    complete: Callable[..., Any] | None = field(default=None, repr=False)
    #: ``outcome(final_state, status, vx_sign_changes, f_final) -> labels (int8)``
    outcome: Callable[..., Any] | None = field(default=None, repr=False)
    #: whether ``outcome`` needs f at the final state
    outcome_needs_f: bool = False
    #: ``check(vx0)``: raises ValueError for inputs the model cannot take
    check: Callable[..., Any] | None = field(default=None, repr=False)

    @cached_property
    def rhs_jac(self) -> Callable[..., Any]:
        """The one-point ``ti.func`` ``(x: vec(n), p: vec(n_params)) -> (f: vec(n), J: mat(n, n))``."""
        return scalar_rhs_jac(self.rhs_jac_lanes, self.n, self.n_params)

    def __hash__(self) -> int:  # identity: one compiled kernel set per model object
        return id(self)
