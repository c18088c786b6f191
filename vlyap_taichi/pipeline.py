"""The one computing path of a run and of a sweep's chunk: :func:`run_cases`.

The initial states of one or more parameter cases of one model go to ONE kernel launch (one
parameter row per case, each point mapped to its case's row) after the kernel is compiled or
loaded from the offline cache (:func:`warm_up`); each case's points come back as the flat
per-point arrays of a result (:func:`point_arrays`). :func:`vlyap_taichi.api.compute` runs one
case through it and :func:`vlyap_taichi.sweep.compute_cases` many, so their numbers agree bit
for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import backend
from .finite_time import asymptotic_fit, diagnostic_times, neutral
from .lyapunov import LyapunovRun, Snapshot, initial_frame, lyapunov_spectrum
from .models import Model
from .models.evaluate import evaluate
from .params import ModelParams
from .settings import Settings
from .steppers import Stepper

#: the per-point arrays a sum-only run does not have (they need the tangent frame)
SUM_ONLY_ABSENT = ("spectrum", "lle", "lle_slope", "lle_intercept", "neutral")
SUM_ONLY_REASON = (
    "sum-only run: the state alone was integrated (no tangent frame, no Gram-Schmidt); lsum is the "
    "time average of tr J (equal to the sum of the exponents), and the individual exponents are not known"
)


def warm_up(model: Model, integrator: Stepper, n_params: np.ndarray, tangent: bool = True) -> float:
    """Compile (or load from the offline cache) the kernel for this model/method; seconds taken."""
    t0 = time.perf_counter()
    LyapunovRun(model, np.zeros((1, model.n)), n_params, dt=1e-9, integrator=integrator, tangent=tangent).compile()
    return time.perf_counter() - t0


def point_arrays(
    model: Model,
    x0: np.ndarray,
    final: Snapshot,
    final_state: np.ndarray,
    diag: Mapping[str, np.ndarray],
    pvec: np.ndarray,
    *,
    snaps: Mapping[float, Snapshot],
    diag_times: Sequence[float],
    v_eps: float,
    log_base: float,
    sum_only: bool = False,
) -> dict[str, np.ndarray]:
    """The per-point arrays of one parameter case, flat (N, ...): spectrum, lle, lsum, status,
    trace_mean, x0, final_state, the kernel's diagnostics, the finite-time diagnostic
    (``lle_slope``, ``lle_intercept``, ``neutral`` from the snapshots at ``diag_times`` and the
    end), ``came_to_rest`` and ``outcome``. ``snaps`` maps times to snapshots of these N points,
    the final one (at t_end) included. With ``sum_only`` (no tangent frame) ``lsum`` is the time
    average of tr J and the arrays of :data:`SUM_ONLY_ABSENT` are left out."""
    arrays: dict[str, np.ndarray] = {
        "spectrum": final.spectrum,
        "lle": final.spectrum[:, 0],
        "lsum": final.spectrum.sum(axis=1),
        "status": final.status.astype(np.int8),
        "trace_mean": final.trace_mean,
        "x0": x0,
        "final_state": final_state,
        **diag,
    }
    if sum_only:
        arrays["lsum"] = final.trace_mean
        for k in SUM_ONLY_ABSENT:
            arrays.pop(k, None)
    else:
        fit_ts = sorted(t for t in snaps if t >= diag_times[0]) if diag_times else []
        if len(fit_ts) >= 2:
            slope, intercept = asymptotic_fit(np.array(fit_ts), np.stack([snaps[t].spectrum[:, 0] for t in fit_ts]))
        else:
            slope = intercept = np.full(x0.shape[0], np.nan)
        arrays["lle_slope"] = slope
        arrays["lle_intercept"] = intercept * math.log(log_base)
        arrays["neutral"] = neutral(slope * math.log(log_base))
    # cars that came (almost) to rest sat on the v_eps floor, where the model has kinks; their
    # finite-time lambda_1 is ill-conditioned (see README "Choosing the method")
    n_pts = x0.shape[0]
    arrays["came_to_rest"] = (
        (diag["min_abs_vx"] < max(v_eps, 1e-9)) if model.speed_index >= 0 else np.zeros(n_pts, bool)
    )
    f_final = evaluate(model, final_state, pvec)[0] if model.outcome_needs_f else None
    arrays["outcome"] = model.outcome(final_state, final.status, diag["vx_sign_changes"], f_final)
    return arrays


@dataclass
class CasesRun:
    """What :func:`run_cases` returns, one entry per case in the order given: the flat
    (points, ...) arrays of :func:`point_arrays`, the snapshots of its points keyed by time (the
    final one at t_end included), and ``info`` about the launch (``arch``, ``points``,
    ``compile_s``, ``kernel_s``, ``wall_s``: warm-up and kernel run)."""

    arrays: list[dict[str, np.ndarray]]
    snapshots: list[dict[float, Snapshot]]
    info: dict[str, Any]


def run_cases(
    model: Model,
    x0_blocks: Sequence[np.ndarray],
    params: Sequence[ModelParams],
    settings: Settings,
    *,
    arch: str | None = None,
    threads: int | None = None,
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
) -> CasesRun:
    """Run case k's initial states ``x0_blocks[k]`` (points, n) with the parameters
    ``params[k]`` in one launch of ``model``'s kernel, as ``settings`` say.

    Initialises Taichi on first use in this process (``arch`` / ``threads`` as
    :func:`vlyap_taichi.backend.init`); ``progress(t, t_end)`` is called after every launch of
    ``chunk_steps`` steps.
    """
    arch_used = backend.init(arch, threads) if arch is not None else backend.ensure()
    sizes = [int(b.shape[0]) for b in x0_blocks]
    x0 = np.concatenate(x0_blocks)
    rows = np.stack([mp.vector() for mp in params])
    case_of_point = np.repeat(np.arange(len(sizes), dtype=np.int32), sizes)
    st, t_end = settings, settings.t_end
    t0 = time.perf_counter()
    compile_s = warm_up(model, st.integrator, rows[:1], not st.sum_only)
    diag_ts = diagnostic_times(t_end, st.dt)
    run, final, snaps = lyapunov_spectrum(
        model, x0, rows, t_end=t_end, dt=st.dt, renorm=st.renorm, integrator=st.integrator, case=case_of_point,
        frame=None if st.sum_only else initial_frame(model.n, x0.shape[0], *st.frame), log_base=st.log_base,
        snapshot_times=sorted({*(t for t in st.snapshot_times if t < t_end), *diag_ts}),
        chunk_steps=chunk_steps, progress=progress, tangent=not st.sum_only, saltation=st.saltation,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    snaps[t_end] = final
    state, diag = run.state(), run.diagnostics()
    out = CasesRun([], [], {"arch": arch_used, "points": int(x0.shape[0]), "compile_s": compile_s})
    out.info |= {"kernel_s": run.kernel_seconds, "wall_s": wall}
    ends = np.cumsum(sizes)
    for k, mp in enumerate(params):
        sl = slice(int(ends[k]) - sizes[k], int(ends[k]))
        mine = {t: Snapshot(sn.t, sn.spectrum[sl], sn.trace_mean[sl], sn.status[sl]) for t, sn in snaps.items()}
        diag_k = {n: v[sl] for n, v in diag.items()}
        flat = point_arrays(
            model, x0[sl], mine[t_end], state[sl], diag_k, rows[k], snaps=mine, diag_times=diag_ts,
            v_eps=mp.v_eps, log_base=st.log_base, sum_only=st.sum_only,
        )  # fmt: skip
        out.arrays.append(flat)
        out.snapshots.append(mine)
    return out
