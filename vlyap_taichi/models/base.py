"""The model contract: a dimension, state names/units, and one Taichi function giving f and J."""

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, eq=False)
class Model:
    """One ODE model x' = f(x; p) as data.

    ``rhs_jac`` is a ``ti.func`` ``(x: vec(n), p: vec(n_params)) -> (f: vec(n), J: mat(n, n))``
    computing the right-hand side and its exact Jacobian together (they share every
    transcendental). ``speed_index`` is the state index of the longitudinal speed vx (-1 when vx
    is not a state); the kernel tracks min |vx| and sign changes of that component.
    ``rhs_jac_lanes`` (optional) is the same right-hand side for W points at once, in the lane
    layout of :mod:`vlyap_taichi.lanes` (states (n, W), parameters (n_params, W) -> f (n, W),
    J (n*n, W)); with it the fixed-step kernel advances W points per thread in SIMD lanes.
    """

    name: str
    n: int
    n_params: int
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    rhs_jac: Callable[..., Any] = field(repr=False)
    speed_index: int = -1
    #: optional ``ti.func`` ``(p) -> vec(n)``: generalised inertia of each state (for step control)
    inertia: Callable[..., Any] | None = field(default=None, repr=False)
    rhs_jac_lanes: Callable[..., Any] | None = field(default=None, repr=False)
    #: optional ``ti.func`` ``(x, p) -> i32``: which branch of the model's piecewise terms (max,
    #: |.|, sgn) is active; the adaptive kernel lands its sub-steps on the kinks where it changes
    kink_branch: Callable[..., Any] | None = field(default=None, repr=False)
    #: the adaptive method's zmax is multiplied by this for the model (3-DOF: 1.5, still inside
    #: RK4's monotone range |z| <= 1.596, fewer sub-steps for its resting cars; 5-DOF: 0.5, for its
    #: stiff wheel-spin modes; measured in README, "Choosing the method")
    zmax_factor: float = 1.0
    #: the adaptive method's spectral bound is at least this [1/s] for the model (5-DOF: 400, so
    #: sub-steps of <= 1.25 ms through spins whose saturated tyres hide their fast dynamics from rho)
    rho_min: float = 0.0
    description: str = ""
    reference: str = ""

    def __hash__(self) -> int:  # identity: one compiled kernel set per model object
        return id(self)
