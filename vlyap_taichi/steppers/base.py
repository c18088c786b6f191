"""The stepper contract: a time-stepping method as data plus one lane-form ``ti.func``.

A stepper advances the state x' = f(x) and (optionally) the tangent frame Q' = J(x) Q of the
variational equation (Benettin et al., Meccanica 15, 1980) for W points at once, in the lane
layout of :mod:`vlyap_taichi.engine.lanes`. The engine (:mod:`vlyap_taichi.engine.kernel`) never
names a method: it asks the stepper whether it chooses its own sub-steps (``substeps``), for its
run-time constants (``constants``) and for the compiled step (``build``). Adding a method is one
module that subclasses :class:`Stepper` plus one :func:`vlyap_taichi.steppers.register` call.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar


@dataclass(frozen=True)
class Stepper:
    """A method as data; subclasses add their parameters as dataclass fields.

    ``substeps`` False: every call of the step advances each lane by the whole output step dt
    (the engine renormalises every ``renorm`` steps). ``substeps`` True: the step takes each lane's
    remaining time in its output step and returns the sub-step it took (<= that time); the engine
    renormalises after every sub-step, reports stiff directions from the continuous-QR quadrature
    and, where the model names its kinks and ``kink_bisections`` > 0, lands sub-steps on them.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    substeps: ClassVar[bool] = False
    #: ``substeps`` steppers: a direction's exponent comes from the Gram-Schmidt logs where
    #: max |q_j^T J q_j| h <= z_resolved along the run (the step resolves it), else from the
    #: continuous-QR quadrature of the Rayleigh quotients the step returns
    z_resolved: ClassVar[float] = 0.25
    #: the output step dt [s] a run takes with this method when none is given (``--dt``)
    default_dt: ClassVar[float] = 0.01

    # -- what the engine asks -------------------------------------------------------------------

    #: the step takes each lane's previous sub-step as a seventh argument (``substeps`` only)
    previous_step = False
    #: lanes at rest (their last sub-step left the state bitwise unchanged) advance by the exact
    #: propagator e^{hJ}, one step per output step (``substeps`` only; a stepper may make it a
    #: parameter)
    exact_at_rest = False

    @property
    def adaptive(self) -> bool:
        """Whether the stepper chooses its own sub-steps within an output step."""
        return self.substeps

    def limits(self) -> tuple[int, int]:
        """(sub-steps allowed within one output step before a point is failed, bisections that
        land a sub-step on a kink of the model; 0 = off): both for ``substeps`` steppers only."""
        return (0, 0)

    def constants(self, model: Any) -> tuple[float, ...]:
        """Run-time constants handed to the step as one vector (the model may scale them)."""
        return ()

    def model_record(self, model: Any) -> dict[str, float]:
        """Model-dependent values the step used (go into the result's integrator record)."""
        return {}

    def build(self, model: Any, W: int, frame: bool, kinks: bool) -> Callable[..., Any]:
        """The lane step ``ti.func`` ``step(X, Q, P, h, C, aux) -> (X1, Q1, trace_integral, h_used,
        rq, kinked)`` for ``model`` with W lanes: X (n, W), Q (n*n, W), P (n_params, W), h the
        output step dt [s] (scalar) or, with ``substeps``, each lane's remaining time (W,), C the
        :meth:`constants` as a vector, ``aux`` what :meth:`build_prepare` returned; a ``substeps``
        stepper whose ``previous_step`` is True takes a seventh argument ``h_prev``, each lane's
        previous sub-step [s] (0 before its first). ``rq`` (n, W)
        are the start frame's Rayleigh quotients q_j^T J q_j (substeps only), ``kinked`` (W,) is 1
        where a stage state or the end left the start's branch of the model's kinks (``kinks``
        only). With ``frame`` False the tangent frame is neither read nor advanced."""
        raise NotImplementedError

    def build_prepare(self, model: Any, W: int) -> Callable[..., Any] | None:
        """Optional ``ti.func`` ``prepare(P) -> aux`` evaluated once per thread (loop-invariant data)."""
        return None

    # -- identity and metadata ----------------------------------------------------------------

    def fields(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def record(self) -> dict[str, Any]:
        """The stepper's complete record for result metadata and sweep fingerprints."""
        return {"name": self.name, **self.fields(), "description": self.description}

    def cache_key(self) -> tuple[Any, ...]:
        """What the compiled code depends on (parameters are run-time constants, not in the key)."""
        return (type(self).__module__, type(self).__qualname__)

    def refined(self, factor: float = 4.0) -> Stepper:
        """The method's ``factor``-times finer setting beyond dt / factor (the caller refines dt)."""
        return self
