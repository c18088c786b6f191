"""Models: each a :class:`Model` (dimension, state names, one ``ti.func`` giving f and J)."""

from .base import Model
from .dof2 import MODEL as DOF2
from .dof3 import MODEL as DOF3
from .dof5 import MODEL as DOF5
from .linear import linear_model
from .lorenz import MODEL as LORENZ

VEHICLE_MODELS: dict[int, Model] = {2: DOF2, 3: DOF3, 5: DOF5}

__all__ = ["Model", "DOF2", "DOF3", "DOF5", "LORENZ", "linear_model", "VEHICLE_MODELS"]
