"""How a run or a sweep integrates, validated, as one frozen value: :class:`Settings`.

:func:`run_settings` checks the user's values (the model and the method by name, the defaults by
model, the times, the log base, the initial frame; one-line :class:`InputError`) and builds it;
the pipeline (:func:`vlyap_taichi.pipeline.run_cases`) runs with it; :meth:`Settings.record` is its JSON
record, with everything that can change a number -- the integrator's every field, each model's
own step-control numbers, the package version -- kept in a result's ``meta["settings"]`` and in
a sweep's settings, whose hash is the sweep's fingerprint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from . import _version
from .lyapunov import steps_for
from .models import VEHICLE_MODELS, Model
from .steppers import STEPPERS, Stepper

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


#: The default method by model: "rk4-rho" for the 2- and 3-DOF models, "exp-midpoint" for the
#: stiff 5-DOF model (its wheel-spin modes at no more than 3x the fixed step's cost). The output
#: step dt, when none is given, is the method's (``Stepper.default_dt``: 0.01 s, exp-midpoint
#: 0.02 s).
DEFAULT_METHODS: dict[int, str] = {2: "rk4-rho", 3: "rk4-rho", 5: "exp-midpoint"}

#: the defaults of the integration settings (:func:`run_settings`; method and dt None: by model)
RUN_DEFAULTS: dict[str, Any] = dict(
    t_end=100.0, dt=None, renorm=1, method=None, log_base="e", initial_frame="identity", saltation=True
)


class InputError(ValueError):
    """Invalid run settings (one-line message for people)."""


def parse_log_base(value: str | float) -> float:
    """'e' -> e, '2' -> 2; anything else is refused."""
    s = str(value).strip().lower()
    if s in ("e", "ln", "natural", str(math.e)):
        return math.e
    if s in ("2", "2.0", "bit", "log2"):
        return 2.0
    raise InputError(f"log base must be 'e' or '2', got '{value}'")


def parse_frame(value: str) -> tuple[str, int | None]:
    """'identity' | 'random' | 'random:SEED' -> (kind, seed)."""
    if value == "identity":
        return "identity", None
    if value == "random":
        return "random", 0
    if value.startswith("random:"):
        try:
            return "random", int(value.split(":", 1)[1])
        except ValueError:
            pass
    raise InputError(f"initial frame must be identity, random or random:SEED, got '{value}'")


def get_model(dof: int) -> Model:
    if dof not in VEHICLE_MODELS:
        raise InputError(f"unknown --dof {dof}; choose one of: {', '.join(map(str, VEHICLE_MODELS))}")
    return VEHICLE_MODELS[dof]


def get_integrator(method: str | Stepper) -> Stepper:
    """The stepper for ``--method`` (a registered name) or the stepper object itself."""
    if isinstance(method, Stepper):
        return method
    if method not in STEPPERS:
        raise InputError(f"unknown method '{method}'; choose one of: {', '.join(STEPPERS)}")
    return STEPPERS[method]


def default_method(dofs: int | Sequence[int]) -> str:
    """The method runs of the ``dofs`` models take when none is given (one for all of them, else a
    one-line :class:`InputError`)."""
    ds = [int(dofs)] if isinstance(dofs, int) else [int(d) for d in dofs]
    if not ds:
        raise InputError("no method given and no model to take its default from")
    for d in ds:
        get_model(d)  # an unknown DOF is refused here
    names = sorted({DEFAULT_METHODS[d] for d in ds})
    if len(names) != 1:
        raise InputError(
            "the models' default methods differ ("
            + ", ".join(f"{d}-DOF {DEFAULT_METHODS[d]}" for d in sorted(set(ds)))
            + "): give --method for a sweep over them"
        )
    return names[0]


def resolve_method(dofs: int | Sequence[int], method: str | Stepper | None, dt: float | None) -> tuple[Stepper, float]:
    """The stepper and output step [s] of a run: ``method`` None the models' default
    (:func:`default_method`), ``dt`` None the method's own (``Stepper.default_dt``)."""
    integ = get_integrator(default_method(dofs) if method is None else method)
    return integ, float(integ.default_dt if dt is None else dt)


def validate_times(t_end: float, dt: float, renorm: int) -> int:
    """Check horizon, step and renormalisation interval; returns the number of steps."""
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"--t-end must be > 0 s, got {t_end:g}")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be > 0 s, got {dt:g}")
    if dt > t_end:
        raise InputError(f"--dt ({dt:g} s) must not exceed --t-end ({t_end:g} s)")
    if renorm < 1:
        raise InputError(f"--renorm must be >= 1 step, got {renorm}")
    try:
        return steps_for(t_end, dt)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def method_and_times(
    dofs: int | Sequence[int], method: str | Stepper | None, dt: float | None, t_end: float, renorm: int
) -> tuple[Stepper, float, int]:
    """:func:`resolve_method` and :func:`validate_times`: the stepper, the output step and the
    number of steps (a horizon that is no whole number of a defaulted dt says whose dt it is)."""
    integ, step = resolve_method(dofs, method, dt)
    try:
        return integ, step, validate_times(float(t_end), step, int(renorm))
    except InputError as exc:
        if dt is not None or "whole number" not in str(exc):
            raise
        raise InputError(f"{exc} (the output step of {integ.name}; give --dt for another)") from None


def run_settings(
    *,
    t_end: float,
    dt: float | None,
    renorm: int,
    method: str | Stepper | None,
    log_base: str | float,
    initial_frame: str,
    snapshot_times: Sequence[float] = (),
    sum_only: bool = False,
    saltation: bool = True,
    dofs: int | Sequence[int] = (),
) -> Settings:
    """Check the integration settings (one-line :class:`InputError`) and return them as one
    :class:`Settings`. Every setting is named by the caller (the defaults: :data:`RUN_DEFAULTS`);
    ``method`` None is the default of the ``dofs`` models and ``dt`` None the method's output step
    (:func:`resolve_method`)."""
    integ, dt, steps = method_and_times(dofs, method, dt, t_end, renorm)
    base = parse_log_base(log_base)
    frame = parse_frame(initial_frame)
    for t in snapshot_times:
        if not 0 < t <= t_end:
            raise InputError(f"snapshot time {t:g} s must lie in (0, t_end = {t_end:g}]")
        validate_times(t, dt, 1)
    snaps = tuple(float(t) for t in snapshot_times)
    return Settings(
        float(t_end), float(dt), steps, int(renorm), integ, base, frame, snaps, bool(sum_only), bool(saltation)
    )


def refined_settings(dt: float, method: str | Stepper, renorm: int, factor: int = 4) -> dict[str, Any]:
    """The ``factor``-times finer setting: dt / factor and the stepper's own finer setting
    (:meth:`Stepper.refined`: rk4-rho zmax / factor, exp-midpoint its step bounds / factor and its
    error tolerance / factor^3); the
    Gram-Schmidt interval is kept the same in time."""
    integ = get_integrator(method)
    finer = integ.refined(factor)
    return {"dt": dt / factor, "method": finer, "renorm": renorm * factor}
