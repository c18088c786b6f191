"""From option values to validated settings (one-line errors, before any compute), shared by the commands."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .common import fail, log
from .options import Options


def resolve_params(model: Options) -> tuple[str | Path, dict[str, float], Any]:
    """Validate the model options (``model.dof`` absent: a command without --dof, `params`):
    returns (vehicle source, overrides, ModelParams)."""
    from vlyap_taichi import api
    from vlyap_taichi.params import parse_set_options

    dof = getattr(model, "dof", None)
    if dof is not None:
        try:
            api.get_model(dof)
        except api.InputError as exc:
            fail(str(exc))
    overrides = parse_set_options(model.set_)
    params_file = model.params_file
    if params_file is not None and not params_file.is_file():
        what = "is a directory, not a file" if params_file.is_dir() else "not found"
        fail(f"parameter file {what}: {params_file}")
    vehicle_src: Any = params_file if params_file is not None else model.vehicle
    vehicle_src = _with_tyres(vehicle_src, model)
    vx0 = model.vx0
    if not math.isfinite(vx0):
        fail(f"--vx0 must be a finite speed in m/s, got {vx0}")
    if dof is not None:
        try:
            api.check_vx0(dof, vx0)  # what the model takes (the 2-DOF model: vx0 > 0)
        except api.InputError as exc:
            fail(str(exc))
    mp = api.model_params(vehicle_src, model.road, overrides=overrides, delta=model.delta, vx=vx0, v_eps=model.v_eps)
    warning = getattr(mp.vehicle.tyres, "dropped_warning", lambda: None)()
    if warning:  # only for input that is otherwise accepted
        log(f"vlyap: {warning}")
    return vehicle_src, overrides, mp


def _with_tyres(vehicle_src: str | Path, model: Options) -> Any:
    """The vehicle with the tyres of --tyre / --tyre-front / --tyre-rear (a Vehicle), or the source
    unchanged."""
    from vlyap_taichi.params import load_vehicle, with_tir_tyres
    from vlyap_taichi.params.commonroad import with_commonroad_tyres

    both, front, rear = model.tyre, model.tyre_front, model.tyre_rear
    for axle, one in (("front", front), ("rear", rear)):
        if both is not None and one is not None:
            fail(f"--tyre sets both axles; --tyre-{axle} names the {axle} tyre again: drop one of them")
    vehicle = load_vehicle(vehicle_src)
    if both is not None and str(both) == "commonroad":
        return with_commonroad_tyres(vehicle)  # (with --tyre-front/--tyre-rear refused above)
    for one in (front, rear):
        if one is not None and str(one) == "commonroad":
            fail("CommonRoad's tyre set is for both axles: give it as --tyre commonroad")
    front, rear = front or both, rear or both
    if front is None and rear is None:
        return vehicle_src
    return with_tir_tyres(vehicle, front, rear)


def build_source(case: Options, mp: Any) -> tuple[Any, int]:
    """The grid (or None for a points file, which is validated here) and the number of points."""
    from vlyap_taichi.grid import Grid, full_states, parse_range, read_points

    if case.points is not None:
        return None, full_states(read_points(case.points), case.dof, case.vx0, mp).shape[0]
    vy, w = parse_range(case.vy_range, "vy-range"), parse_range(case.w_range, "w-range")
    return Grid(vy, w, case.nvy, case.nw), case.nvy * case.nw


def case_settings(case: Options) -> tuple[dict[str, Any], int]:
    """Validate the options of one case (the group ``CASE`` of `run` and `converge`); returns the keyword
    arguments of :func:`vlyap_taichi.api.compute` and the number of points."""
    from vlyap_taichi import api

    vehicle_src, overrides, mp = resolve_params(case)
    api.parse_log_base(case.log_base)
    api.parse_frame(case.initial_frame)
    integ, dt, _steps = api.method_and_times(case.dof, case.method, case.dt, case.t_end, case.renorm)
    grid, n_points = build_source(case, mp)
    kwargs = dict(
        dof=case.dof, road=case.road, vehicle=vehicle_src, overrides=overrides, vx0=case.vx0, delta=case.delta,
        v_eps=case.v_eps, grid=grid, points=case.points, t_end=case.t_end, dt=dt, renorm=case.renorm,
        method=integ.name if case.method is None else case.method, log_base=case.log_base,
        initial_frame_kind=case.initial_frame, saltation=case.saltation,
    )  # fmt: skip
    return kwargs, n_points
