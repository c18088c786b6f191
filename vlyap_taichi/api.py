"""The one high-level call, :func:`compute`, used by the CLI, figures, sweeps and notebooks.

It validates its inputs, builds the initial states and the model parameters, runs them through
:func:`vlyap_taichi.pipeline.run_cases` (the path the sweeps share) and packs a :class:`Result`
whose metadata records everything needed to reproduce the numbers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import backend
from ._version import __version__
from .finite_time import diagnostic_times
from .grid import PAPER_GRID, Grid, GridError, full_states, read_points
from .lyapunov import STATUS_TEXT
from .memory import PointPlan, plan_points
from .models import Model
from .params import PARAM_NAMES, ModelParams, ParameterError, Road, Vehicle, apply_overrides, load_road, load_vehicle
from .pipeline import SUM_ONLY_ABSENT, SUM_ONLY_REASON, CasesRun, point_arrays, run_cases, warm_up  # noqa: F401  (point_arrays, warm_up: also from here)
from .refine import NOT_COMPUTED_TEXT, fine_grid, run_refined
from .regions import OUTCOME_TEXT, region_metrics
from .result import Result
from .settings import (  # noqa: F401  (the integration settings' checks, also from here)
    DEFAULT_METHODS,
    RUN_DEFAULTS,
    InputError,
    default_method,
    get_integrator,
    get_model,
    method_and_times,
    parse_frame,
    parse_log_base,
    refined_settings,
    resolve_method,
    run_settings,
    validate_times,
)
from .steppers import Stepper

#: Defaults: the model, road and parameters (:data:`DEFAULT_V_EPS`) and the integration settings
#: (:data:`vlyap_taichi.settings.RUN_DEFAULTS`: the method and dt by model). With v_eps = 0.5 m/s
#: the defaults resolve the stiff wheel-spin and low-speed modes; the paper's procedure is
#: method="rk4", dt=0.01, v_eps=0.
DEFAULT_V_EPS = 0.5
DEFAULTS: dict[str, Any] = dict(
    dof=3, road="high", vehicle="sedan", vx0=30.0, delta=0.0, v_eps=DEFAULT_V_EPS, **RUN_DEFAULTS
)  # fmt: skip

RUN_LEVEL_SETTABLE = ("mu", "delta", "vx", "v_eps")


def exponent_unit(log_base: float) -> str:
    return "bit/s" if log_base == 2.0 else "1/s"


def model_params(
    vehicle: str | Path | Vehicle = "sedan",
    road: str | Road = "high",
    *,
    overrides: Mapping[str, float] | None = None,
    delta: float = 0.0,
    vx: float = 30.0,
    v_eps: float = DEFAULT_V_EPS,
) -> ModelParams:
    """Validated :class:`ModelParams` from a preset/file, a road and ``--set`` style overrides.

    Overrides may name any vehicle parameter and also ``mu`` (road friction), ``delta``, ``vx``
    and ``v_eps``; run-level overrides win over the keyword arguments.
    """
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    rd = road if isinstance(road, Road) else load_road(road)
    ov = dict(overrides or {})
    run_level = {k: ov.pop(k) for k in list(ov) if k in RUN_LEVEL_SETTABLE}
    veh = apply_overrides(veh, ov)
    if "mu" in run_level:
        rd = Road(f"{rd.name}(mu={run_level['mu']:g})", float(run_level["mu"]), rd.description)
    return ModelParams(
        veh, rd, delta=float(run_level.get("delta", delta)), vx=float(run_level.get("vx", vx)),
        v_eps=float(run_level.get("v_eps", v_eps)),
    )  # fmt: skip


def switch_summary(crossings: np.ndarray | None) -> dict[str, int]:
    """meta's record of the switches of f landed on: crossings in all and points that crossed."""
    c = np.zeros(0, np.int64) if crossings is None else np.asarray(crossings)
    c = c[c >= 0]  # points not computed (refined grids) hold a negative fill
    return {"total": int(c.sum()), "points": int((c > 0).sum())}


def check_vx0(dof: int, vx0: float) -> None:
    """The initial speed must be finite, and what the model takes (the 2-DOF model, where vx is
    fixed, needs vx0 > 0)."""
    check = get_model(dof).check
    if check is not None:
        try:
            check(vx0)
        except ValueError as exc:
            raise InputError(str(exc)) from None
    if not math.isfinite(vx0):
        raise InputError(f"--vx0 must be finite, got {vx0}")


def n_snapshots(t_end: float, dt: float, snapshot_times: Sequence[float] = ()) -> int:
    """The snapshots a run keeps: the extra times asked for, the finite-time fit's and the final one."""
    extra = {float(t) for t in snapshot_times if t < t_end}
    return len(extra | set(diagnostic_times(t_end, dt))) + 1


def plan_run(
    dof: int, n_points: int, t_end: float, dt: float, *, snapshot_times: Sequence[float] = (), sum_only: bool = False,
    memory: int | None = None,
) -> PointPlan:  # fmt: skip
    """How :func:`compute` will split ``n_points`` points into launches (one-line
    :class:`vlyap_taichi.memory.MemoryLimitError` for a result that cannot be held), before any work."""
    k = n_snapshots(t_end, dt, snapshot_times)
    return plan_points(n_points, get_model(int(dof)).n, k, sum_only, memory=memory)


def model_info(model: Model, dof: int) -> dict[str, Any]:
    """The ``meta["model"]`` record of a result."""
    return {
        "name": model.name,
        "dof": dof,
        "n": model.n,
        "state_names": list(model.state_names),
        "state_units": list(model.state_units),
        "reference": model.reference,
        "description": model.description,
    }


def compute(
    dof: int = 3,
    road: str | Road = "high",
    vehicle: str | Path | Vehicle = "sedan",
    *,
    overrides: Mapping[str, float] | None = None,
    vx0: float = 30.0,
    delta: float = 0.0,
    v_eps: float = DEFAULT_V_EPS,
    grid: Grid | None = None,
    points: np.ndarray | str | Path | None = None,
    t_end: float = 100.0,
    dt: float | None = None,
    renorm: int = 1,
    method: str | Stepper | None = None,
    log_base: str | float = "e",
    initial_frame_kind: str = "identity",
    snapshot_times: Sequence[float] = (),
    arch: str | None = None,
    threads: int | None = None,
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
    sum_only: bool = False,
    refine: int = 0,
    memory: int | None = None,
    scheduler: str | None = None,
    log: Callable[[str], None] | None = None,
    saltation: bool = True,
) -> Result:
    """Lyapunov spectrum of every initial point of a vy-w grid (default: the paper's 81 x 51
    grid) or of an explicit list of points, for the 2-, 3- or 5-DOF model.

    ``points`` is an (N, k) array or a CSV path with k = 2 (vy, w), 3 (vy, w, vx) or n columns.
    Exponents are in 1/s (``log_base='e'``) or bit/s (``log_base=2``, the paper's eq. 9).
    ``sum_only`` integrates the states alone (no tangent frame, no Gram-Schmidt) and reports the
    exponent sum as the time average of tr J; the arrays it cannot have are listed in
    ``meta["absent_arrays"]``. ``refine`` = N > 0 refines the grid N levels along the outcome
    boundaries (:mod:`vlyap_taichi.refine`): the result is the equivalent fine grid with a
    ``computed`` array, NaN numbers at the points not computed, and ``meta["refine"]``.

    Points go to the device in launches that fit ``memory`` bytes (default: the memory available
    now, :func:`vlyap_taichi.memory.plan_points`); a result too large for it is refused before any
    work. ``scheduler`` sends the launches to the Dask cluster at that address as tasks sized from
    its workers. The numbers do not depend on the launches. ``log`` receives a line saying how the
    points were split, when they were. ``saltation`` False integrates straight across the jumps of
    f (the paper's convention).
    """
    model = get_model(int(dof))
    settings = run_settings(
        t_end=t_end, dt=dt, renorm=renorm, method=method, log_base=log_base, initial_frame=initial_frame_kind,
        snapshot_times=snapshot_times, sum_only=sum_only, saltation=saltation, dofs=int(dof),
    )  # fmt: skip
    integ, base = settings.integrator, settings.log_base
    check_vx0(int(dof), vx0)
    try:
        mp = model_params(vehicle, road, overrides=overrides, delta=delta, vx=vx0, v_eps=v_eps)
    except ParameterError:
        raise
    if grid is not None and points is not None:
        raise InputError("give either a grid or points, not both")
    if refine and points is not None:
        raise InputError("--refine needs a grid: scattered --points have no cells to split")
    source: dict[str, Any]
    if points is not None:
        raw = read_points(points) if isinstance(points, (str, Path)) else np.asarray(points, float)
        x0 = full_states(raw, model.n, vx0, mp)
        if not np.all(np.isfinite(x0)):
            raise GridError("points contain NaN or infinite values")
        lead: tuple[int, ...] = (x0.shape[0],)
        source = {
            "kind": "points",
            "count": int(x0.shape[0]),
            "file": str(points) if isinstance(points, (str, Path)) else None,
        }
    else:
        g = fine_grid(grid or PAPER_GRID, refine) if refine else (grid or PAPER_GRID)
        x0 = full_states(g.points(), model.n, vx0, mp)
        lead = g.shape
        source = {
            "kind": "grid",
            "vy_range": list(g.vy_range),
            "w_range": list(g.w_range),
            "nvy": g.nvy,
            "nw": g.nw,
            "cell_area": g.cell_area,
        }
    if not np.all(np.isfinite(x0)):
        raise GridError("initial states contain NaN or infinite values")

    from .cluster import session
    from .points import cluster_plan, run_points

    n_snap = n_snapshots(settings.t_end, settings.dt, settings.snapshot_times)
    plan = plan_points(x0.shape[0], model.n, n_snap, settings.sum_only, memory=memory)
    with contextlib.ExitStack() as stack:
        cluster = stack.enter_context(session(scheduler)) if scheduler is not None else None
        if cluster is not None:
            plan = cluster_plan(plan, cluster[1], model.n, n_snap, settings.sum_only, arch or "cpu")
        if log is not None and (plan.launches > 1 or cluster is not None):
            where = f" on Dask at {scheduler}: {plan.launches} task(s) to {cluster[1].describe()}" if cluster else ""
            log(f"vlyap run: {plan.describe()}{where}")

        def launch(x0_new: np.ndarray) -> Any:
            part = dataclasses.replace(plan, points=x0_new.shape[0])
            return run_points(
                int(dof), x0_new, mp, settings, part, arch=arch, threads=threads, chunk_steps=chunk_steps,
                progress=progress, cluster=cluster, log=log,
            )  # fmt: skip

        refined = None
        if refine:
            refined, info, snap_ts = run_refined(grid or PAPER_GRID, refine, x0, lambda x: launch(x).as_cases_run())
            arrays = refined.arrays | {"x0": x0.reshape(*lead, -1), "computed": refined.computed}
            for k in ("snapshot_spectrum", "snapshot_trace_mean"):
                if k in arrays:
                    arrays[k] = np.moveaxis(arrays[k], 2, 0)
            arrays["snapshot_t"] = np.array(snap_ts)
            n_failed = int((arrays["status"] > 0).sum())
        else:
            done = launch(x0)
            flat, snaps, info = done.arrays, done.snapshots, done.info
            snap_ts = sorted(snaps)
            arrays = {k: v.reshape(*lead, *v.shape[1:]) for k, v in flat.items()}
            n_failed = int((snaps[settings.t_end].status != 0).sum())
            arrays["snapshot_t"] = np.array(snap_ts)
            for k, v in done.stacked.items():  # (times, points, ...) as the launches left them: no copy
                if k != "snapshot_spectrum" or not settings.sum_only:
                    arrays[k] = v.reshape(len(snap_ts), *lead, *v.shape[2:])
    if source["kind"] == "grid":
        arrays["vy"] = g.vy
        arrays["w"] = g.w
    regions = region_metrics(arrays["outcome"], source.get("cell_area"))

    meta: dict[str, Any] = {
        "format": "vlyap-result",
        "format_version": 1,
        "version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "model": model_info(model, int(dof)),
        "vehicle": mp.vehicle.name,
        "road": mp.road.name,
        "mu": mp.road.mu,
        "vx0": float(vx0),
        "delta": mp.delta,
        "v_eps": mp.v_eps,
        "parameters": mp.as_dict(),
        "parameter_vector": dict(zip(PARAM_NAMES, map(float, mp.vector()), strict=True)),
        "overrides": dict(overrides or {}),
        "integrator": integ.record() | integ.model_record(model),
        "method": integ.name,
        "dt": settings.dt,
        "t_end": settings.t_end,
        "steps": settings.steps,
        "renorm": settings.renorm if not integ.adaptive else "every sub-step",
        "log_base": settings.base_name,
        "exponent_unit": exponent_unit(base),
        "initial_frame": settings.initial_frame,
        "saltation": settings.saltation,
        "switch_crossings": switch_summary(arrays.get("switch_crossings")),
        "settings": settings.record({int(dof): model}),
        "source": source,
        "arch": info["arch"],
        "backend": backend.current(),
        "timings": {k: info[k] for k in ("compile_s", "kernel_s", "wall_s")},
        "status_codes": {str(k): v for k, v in STATUS_TEXT.items()},
        "n_points": int(x0.shape[0]),
        "n_failed": n_failed,
        "regions": regions,
        "outcome_codes": {str(k): v for k, v in OUTCOME_TEXT.items()},
    }
    if refined is not None:
        asked = grid or PAPER_GRID
        meta["refine"] = refined.summary() | {"grid": {"nvy": asked.nvy, "nw": asked.nw}}
        meta["refine"]["not_computed"] = NOT_COMPUTED_TEXT
    if settings.sum_only:
        meta["sum_only"] = True
        meta["absent_arrays"] = list(SUM_ONLY_ABSENT) + (["snapshot_spectrum"] if snap_ts else [])
        meta["absent_reason"] = SUM_ONLY_REASON
    return Result(arrays, meta)


#: convergence criteria of `converge`: |dLLE| [exponent unit] and |dsum| / |sum|
CONVERGE_LLE_TOL = 1e-3
CONVERGE_SUM_TOL = 1e-3


def converge(*, factor: int = 4, **kwargs: Any) -> tuple[Result, Result, dict[str, Any]]:
    """Run one case at the given setting and at a ``factor``-times finer one; compare per point.

    Returns (coarse, fine, summary). The coarse result gains arrays ``d_lle`` (fine - coarse,
    exponent unit), ``d_lsum_rel`` (|fine - coarse| / |fine|) and ``converged`` (both within
    :data:`CONVERGE_LLE_TOL` / :data:`CONVERGE_SUM_TOL`), ``d_lle_slope`` (change of the
    asymptotic estimate of lambda_1); its meta gains ``convergence``. Points whose car passed
    through vx = 0 cross the model's discontinuity there (sgn(vx) in eq. 7): their finite-time
    lambda_1 carries an intercept ln(c)/T that depends on how the crossing is sampled, while the
    asymptotic slope converges; ``share_converged_or_asymptotic`` counts those via the slope.
    """
    integ, dt = resolve_method(int(kwargs.get("dof", DEFAULTS["dof"])), kwargs.get("method"), kwargs.get("dt"))
    kwargs = dict(kwargs, method=integ, dt=dt)
    coarse = compute(**kwargs)
    fine_kw = dict(kwargs)
    fine_kw.update(refined_settings(dt, integ, kwargs.get("renorm", 1), factor))
    fine = compute(**fine_kw)
    d_lle = fine["lle"] - coarse["lle"]
    with np.errstate(invalid="ignore", divide="ignore"):
        d_sum = np.abs(fine["lsum"] - coarse["lsum"]) / np.abs(fine["lsum"])
        conv = (np.abs(d_lle) <= CONVERGE_LLE_TOL) & (d_sum <= CONVERGE_SUM_TOL)
    ok = (coarse["status"] == 0) & (fine["status"] == 0)
    d_slope = fine["lle_slope"] - coarse["lle_slope"]
    with np.errstate(invalid="ignore"):
        slope_ok = np.abs(d_slope) <= CONVERGE_LLE_TOL
    coarse.arrays.update(
        d_lle=d_lle, d_lsum_rel=d_sum, converged=conv & ok, lle_fine=fine["lle"], lsum_fine=fine["lsum"],
        d_lle_slope=d_slope,
    )  # fmt: skip
    rest = coarse["came_to_rest"]
    n = int(ok.size)

    def share(mask: np.ndarray) -> float:
        return float(mask.sum() / n) if n else float("nan")

    summary = {
        "factor": factor,
        "fine_setting": {
            "dt": fine_kw["dt"],
            "method": get_integrator(fine_kw["method"]).record(),
            "renorm": fine_kw["renorm"],
        },
        "n_points": n,
        "n_failed": int((~ok).sum()),
        "lle_tol": CONVERGE_LLE_TOL,
        "sum_tol_rel": CONVERGE_SUM_TOL,
        "share_lle_within": share(np.abs(d_lle) <= CONVERGE_LLE_TOL),
        "share_sum_within": share(d_sum <= CONVERGE_SUM_TOL),
        "share_converged": share(conv & ok),
        "max_abs_d_lle": float(np.nanmax(np.abs(d_lle))) if n else float("nan"),
        "max_d_lsum_rel": float(np.nanmax(d_sum)) if n else float("nan"),
        "share_slope_within": share(slope_ok),
        "max_abs_d_lle_slope": float(np.nanmax(np.abs(d_slope))) if n else float("nan"),
        "share_converged_or_asymptotic": share(ok & (conv | (slope_ok & (d_sum <= CONVERGE_SUM_TOL)))),
        "share_came_to_rest": share(rest),
        "share_converged_excluding_rest": float((conv & ok & ~rest).sum() / max(int((~rest).sum()), 1)),
        "wall_s": {"coarse": coarse.meta["timings"]["wall_s"], "fine": fine.meta["timings"]["wall_s"]},
    }
    coarse.meta["convergence"] = summary
    return coarse, fine, summary


def check_sample(result: Result, *, sample: int = 64, seed: int = 0, **kwargs: Any) -> dict[str, Any]:
    """``vlyap run --check``: rerun up to ``sample`` of the result's points (seeded choice) at the
    setting and the 4x finer one (of a refined run: of the points computed); the summary goes into
    ``result.meta['check']``, with the flat indices of the points sampled."""
    x0 = result["x0"].reshape(-1, result["x0"].shape[-1])
    pool = np.flatnonzero(np.asarray(result["computed"]).ravel()) if "computed" in result else np.arange(len(x0))
    rng = np.random.default_rng(seed)
    idx = pool[np.sort(rng.choice(len(pool), size=min(sample, len(pool)), replace=False))]
    kwargs = {k: v for k, v in kwargs.items() if k not in ("grid", "points", "progress", "refine")}
    _, _, summary = converge(points=x0[idx], **kwargs)
    summary["sample_indices"] = idx.tolist()
    result.meta["check"] = summary
    return summary
