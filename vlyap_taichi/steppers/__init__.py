"""Steppers: one module per method, each a frozen dataclass (see :mod:`.base`), and a registry.

``register(stepper)`` adds a method under its ``name`` (what ``--method`` and result metadata
call it); a new method is one module plus one line below.
"""

from __future__ import annotations

from .base import Stepper
from .exp_midpoint import ExpMidpoint
from .rk4 import RK4
from .rk4_rho import RK4Rho

STEPPERS: dict[str, Stepper] = {}


def register(stepper: Stepper) -> Stepper:
    """Make ``stepper`` available by its name (replacing one of the same name)."""
    if not stepper.name:
        raise ValueError("a stepper needs a name")
    STEPPERS[stepper.name] = stepper
    return stepper


register(RK4())
register(RK4Rho())
register(ExpMidpoint())

__all__ = ["Stepper", "RK4", "RK4Rho", "ExpMidpoint", "STEPPERS", "register"]
