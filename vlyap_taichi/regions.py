"""Per-point outcome labels and stable-region metrics, computed from the trajectory's end.

* 2-DOF: ``stable`` = converged to an equilibrium (straight driving for delta_f = 0, steady
  cornering otherwise): ||f(x_T)||_inf < ``F_TOL``; otherwise ``diverged`` (the paper's Fig. 6:
  vy and w run away).
* 3-/5-DOF: for delta_f = 0 every trajectory ends on the line (vy, w) = (0, 0) with some final
  vx (the paper's "layer phenomenon"). ``stable`` = the car recovered without spinning round:
  vx never changed sign and the final vx > 0; otherwise ``spun`` (vx changed sign: the car spun
  round, typically ending up travelling backwards). The final vx itself is kept in the result
  (``final_state[..., 2]``) as the layer coordinate.
* ``failed`` = the point's status is not ok.
"""

import numpy as np

OUTCOME_FAILED = -1
OUTCOME_STABLE = 0
OUTCOME_DIVERGED = 1
OUTCOME_SPUN = 2
OUTCOME_TEXT = {
    OUTCOME_FAILED: "failed",
    OUTCOME_STABLE: "stable (recovered to straight driving / converged to the equilibrium)",
    OUTCOME_DIVERGED: "diverged (2-DOF: vy and w run away)",
    OUTCOME_SPUN: "spun round (vx changed sign)",
}
#: convergence tolerance on ||f(x_T)||_inf for the 2-DOF model [m/s^2, rad/s^2]
F_TOL = 1e-3


def outcome(
    dof: int,
    final_state: np.ndarray,
    status: np.ndarray,
    vx_sign_changes: np.ndarray,
    f_final: np.ndarray | None = None,
) -> np.ndarray:
    """Outcome label per point (int8), same leading shape as ``status``.

    ``final_state`` is (..., n); ``f_final`` (..., n) is the right-hand side at the final state,
    needed for the 2-DOF criterion.
    """
    status = np.asarray(status)
    out = np.full(status.shape, OUTCOME_FAILED, dtype=np.int8)
    ok = status == 0
    if dof == 2:
        if f_final is None:
            raise ValueError("the 2-DOF outcome needs f at the final state")
        with np.errstate(invalid="ignore"):
            conv = np.all(np.abs(f_final) < F_TOL, axis=-1)
        out[ok & conv] = OUTCOME_STABLE
        out[ok & ~conv] = OUTCOME_DIVERGED
    else:
        vx = final_state[..., 2]
        stable = (np.asarray(vx_sign_changes) == 0) & (vx > 0)
        out[ok & stable] = OUTCOME_STABLE
        out[ok & ~stable] = OUTCOME_SPUN
    return out


def region_metrics(outcome_labels: np.ndarray, cell_area: float | None) -> dict[str, float | int | None]:
    """Stable-region area [m/s * rad/s] (cells x cell area, grids only) and share of the points."""
    lab = np.asarray(outcome_labels)
    n = int(lab.size)
    n_stable = int((lab == OUTCOME_STABLE).sum())
    return {
        "n_points": n,
        "n_stable": n_stable,
        "n_failed": int((lab == OUTCOME_FAILED).sum()),
        "stable_fraction": n_stable / n if n else float("nan"),
        "stable_area": n_stable * cell_area if cell_area is not None else None,
    }


def _median(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def stability_metrics(
    outcome_labels: np.ndarray, lle: np.ndarray, lsum: np.ndarray, cell_area: float | None
) -> dict[str, float | int | None]:
    """:func:`region_metrics` plus the median LLE and exponent sum inside the stable region and
    outside it (non-failed points only; NaN where a side is empty)."""
    lab = np.asarray(outcome_labels)
    inside = lab == OUTCOME_STABLE
    outside = (lab != OUTCOME_STABLE) & (lab != OUTCOME_FAILED)
    out = region_metrics(lab, cell_area)
    for name, values in (("lle", np.asarray(lle)), ("lsum", np.asarray(lsum))):
        out[f"{name}_median_stable"] = _median(values[inside])
        out[f"{name}_median_unstable"] = _median(values[outside])
    return out
