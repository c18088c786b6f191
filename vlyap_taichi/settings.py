"""How a run or a sweep integrates, validated, as one frozen value: :class:`Settings`.

:func:`vlyap_taichi.api.run_settings` checks the user's values and builds it; the pipeline
(:func:`vlyap_taichi.pipeline.run_cases`) runs with it; :meth:`Settings.record` is its JSON
record, with everything that can change a number -- the integrator's every field, each model's
own step-control numbers, the package version -- kept in a result's ``meta["settings"]`` and in
a sweep's settings, whose hash is the sweep's fingerprint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from . import _version
from .models import Model
from .steppers import Stepper

#: the floating-point type of every kernel (``ti.init(default_fp=ti.f64)`` in :mod:`vlyap_taichi.backend`)
FLOAT_TYPE = "f64"


def model_numbers(model: Model) -> dict[str, Any]:
    """The model-level values that change numbers besides its equations (which the package
    version stands for): the factor on the adaptive ``zmax`` and the floor of rho."""
    return {"name": model.name, "zmax_factor": model.zmax_factor, "rho_min": model.rho_min}


@dataclass(frozen=True)
class Settings:
    """Validated integration settings: horizon ``t_end`` and output step ``dt`` [s], ``steps``
    of dt to ``t_end``, Gram-Schmidt every ``renorm`` steps, the ``integrator``, exponents in
    log base ``log_base`` (e or 2), the initial tangent ``frame`` (kind, seed) and extra
    ``snapshot_times`` (they join the finite-time fit, so they change ``lle_slope``); ``sum_only``
    integrates the state alone and reports the exponent sum as the time average of tr J."""

    t_end: float
    dt: float
    steps: int
    renorm: int
    integrator: Stepper
    log_base: float = math.e
    frame: tuple[str, int | None] = ("identity", None)
    snapshot_times: tuple[float, ...] = ()
    #: the state alone, no tangent frame: the exponent sum as the time average of tr J only
    sum_only: bool = False
    #: land on the model's switches (jumps of f, eq. 7 at delta != 0) and map the frame by the
    #: saltation matrix; False integrates straight across them (the paper's convention)
    saltation: bool = True

    @property
    def base_name(self) -> str:
        return "2" if self.log_base == 2.0 else "e"

    @property
    def initial_frame(self) -> str:
        """``identity`` or ``random:SEED``."""
        kind, seed = self.frame
        return kind if seed is None or kind == "identity" else f"random:{seed}"

    def record(self, models: Mapping[int, Model]) -> dict[str, Any]:
        """Everything here that can change a number (JSON-ready; ``steps`` follows from t_end and
        dt), with the step-control numbers of the ``models`` (by DOF) it runs and the package
        version."""
        return {
            "t_end": self.t_end,
            "dt": self.dt,
            "renorm": self.renorm,
            "integrator": self.integrator.record(),
            "log_base": self.base_name,
            "initial_frame": self.initial_frame,
            "snapshot_times": list(self.snapshot_times),
            "sum_only": self.sum_only,
            "saltation": self.saltation,
            "float_type": FLOAT_TYPE,
            "model": {str(d): model_numbers(m) for d, m in models.items()},
            "version": _version.__version__,
        }
