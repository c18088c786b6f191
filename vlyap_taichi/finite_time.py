"""Finite-time diagnostic of the largest exponent: is lambda_1(T) a 1/T artefact?

For a trajectory that settles on a neutral direction (the 3-/5-DOF straight-driving line at
delta_f = 0 is a continuum of equilibria), a finite run reports lambda_1(T) = ln(c)/T, where c is
how much of the initial frame's first vector ends up along the neutral direction. Then
T * lambda_1(T) tends to the constant ln(c): its slope over the last part of the run estimates
the asymptotic exponent (0 for a neutral point) and its intercept estimates ln(c).

The kernel's intermediate snapshots at ``FRACTIONS`` of the horizon feed a least-squares line
through (t_k, t_k * lambda_1(t_k)). Points with |slope| <= ``NEUTRAL_TOL`` are labelled neutral.
"""

import numpy as np

#: snapshot times (fractions of the horizon) used for the fit, together with T itself
FRACTIONS = (0.5, 0.625, 0.75, 0.875)
#: |asymptotic slope| [1/s] below which lambda_1 is consistent with lambda_1 * T -> const
NEUTRAL_TOL = 1e-3


def diagnostic_times(t_end: float, dt: float) -> list[float]:
    """Snapshot times for the fit, rounded to the step grid."""
    return sorted({round(f * t_end / dt) * dt for f in FRACTIONS if round(f * t_end / dt) >= 1})


def asymptotic_fit(times: np.ndarray, lle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slope and intercept of t * lambda_1(t) against t.

    ``times`` (k,), ``lle`` (k, ...) the largest exponent at those times (natural units of the
    result). Returns (slope (...), intercept (...)); NaN where any value is NaN.
    """
    t = np.asarray(times, dtype=float)
    y = t.reshape((-1,) + (1,) * (np.ndim(lle) - 1)) * np.asarray(lle, dtype=float)
    tm = t.mean()
    dtv = (t - tm).reshape(y.shape[:1] + (1,) * (y.ndim - 1))
    slope = (dtv * (y - y.mean(axis=0))).sum(axis=0) / float(((t - tm) ** 2).sum())
    intercept = y.mean(axis=0) - slope * tm
    return slope, intercept


def neutral(slope: np.ndarray) -> np.ndarray:
    """True where the largest exponent is consistent with lambda_1 -> 0 (a 1/T artefact)."""
    with np.errstate(invalid="ignore"):
        return np.abs(slope) <= NEUTRAL_TOL
