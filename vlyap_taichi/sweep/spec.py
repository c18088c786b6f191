"""A validated sweep: :func:`make_spec` checks every setting and every case and returns the
:class:`SweepSpec` (its cases, each one parameter combination). :meth:`SweepSpec.settings` holds
everything that can change a number and its hash is the fingerprint a resumed sweep must match;
:func:`mismatch_message` names, as dotted keys, where two such records differ."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..api import (
    DEFAULT_V_EPS,
    RUN_DEFAULTS,
    check_vx0,
    get_model,
    model_params,
    run_settings,
)
from ..grid import PAPER_GRID, Grid
from ..params import ModelParams, Road, Vehicle, load_road, load_vehicle
from ..refine import HALO, fine_grid
from ..settings import Settings
from .parse import SweepError, parse_dofs, parse_names, parse_values

CASE_DIMS = ("vehicle", "dof", "road", "vx0", "delta")


@dataclass(frozen=True)
class Case:
    """One parameter combination; ``pos`` is its index along each of :data:`CASE_DIMS`."""

    index: int
    pos: tuple[int, int, int, int, int]
    vehicle: str
    dof: int
    road: str
    vx0: float
    delta: float

    def key(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "dof": self.dof, "road": self.road, "vx0": self.vx0, "delta": self.delta}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: resolved vehicles and roads (so a remote worker needs no files), the
    swept values, the integration settings ``run`` and the grid. Build it with :func:`make_spec`."""

    vehicle_labels: tuple[str, ...]
    vehicles: tuple[Vehicle, ...]
    dofs: tuple[int, ...]
    roads: tuple[Road, ...]
    vx0: tuple[float, ...]
    delta: tuple[float, ...]
    run: Settings
    grid: Grid = PAPER_GRID
    v_eps: float = DEFAULT_V_EPS
    overrides: tuple[tuple[str, float], ...] = ()
    #: levels of adaptive refinement of each case's grid (:mod:`vlyap_taichi.refine`); 0: none
    refine: int = 0
    #: bisection in a parameter (:mod:`.critical`): ("delta" or "vx0", TOL), None: none
    refine_param: tuple[str, float] | None = None
    #: the values of that parameter the sweep was started with (the fingerprint records these,
    #: not the list the bisection has grown to); None without ``refine_param``
    seed: tuple[float, ...] | None = None
    cases: tuple[Case, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        axes = (self.vehicle_labels, self.dofs, [r.name for r in self.roads], self.vx0, self.delta)
        cases = []
        for k, pos in enumerate(itertools.product(*(range(len(a)) for a in axes))):
            v, d, r, x, dl = (a[i] for a, i in zip(axes, pos, strict=True))
            cases.append(Case(k, pos, v, int(d), r, float(x), float(dl)))
        object.__setattr__(self, "cases", tuple(cases))

    @property
    def shape(self) -> tuple[int, ...]:
        """Lengths of the case dimensions :data:`CASE_DIMS`."""
        return (len(self.vehicles), len(self.dofs), len(self.roads), len(self.vx0), len(self.delta))

    @property
    def coords(self) -> dict[str, tuple[Any, ...]]:
        return {
            "vehicle": self.vehicle_labels,
            "dof": self.dofs,
            "road": tuple(r.name for r in self.roads),
            "vx0": self.vx0,
            "delta": self.delta,
        }

    @property
    def points_per_case(self) -> int:
        """Points of the requested grid (a refined case starts from them)."""
        return self.grid.nvy * self.grid.nw

    @property
    def case_grid(self) -> Grid:
        """The grid of a case's arrays: the requested one, or its equivalent fine grid when refined."""
        return fine_grid(self.grid, self.refine) if self.refine else self.grid

    @property
    def base(self) -> float:
        """The exponents' log base (e or 2)."""
        return self.run.log_base

    def params(self, case: Case) -> ModelParams:
        """The validated model parameters of one case."""
        veh = self.vehicles[case.pos[0]]
        road = self.roads[case.pos[2]]
        return model_params(veh, road, overrides=dict(self.overrides), delta=case.delta, vx=case.vx0, v_eps=self.v_eps)

    def settings(self) -> dict[str, Any]:
        """Everything that can change a number (JSON-ready): the cases, the grid, the model
        parameters' settings and :meth:`Settings.record` of ``run``; its hash is the fingerprint."""
        g = self.grid
        return (
            {
                "vehicle": [
                    {"label": lab, "name": v.name, "values": dict(v.values)}
                    | ({"tyre_source": v.tyres.record()} if v.tyres is not None else {})
                    for lab, v in zip(self.vehicle_labels, self.vehicles, strict=True)
                ],
                "dof": list(self.dofs),
                "road": [{"name": r.name, "mu": r.mu} for r in self.roads],
                "vx0": list(self.seed if self.refine_param and self.refine_param[0] == "vx0" else self.vx0),
                "delta": list(self.seed if self.refine_param and self.refine_param[0] == "delta" else self.delta),
                "grid": {"vy_range": list(g.vy_range), "w_range": list(g.w_range), "nvy": g.nvy, "nw": g.nw},
                **self.run.record({d: get_model(d) for d in self.dofs}),
                "v_eps": self.v_eps,
                "overrides": dict(self.overrides),
            }
            | ({"refine": {"levels": self.refine, "halo": HALO}} if self.refine else {})
            | (
                {"refine_param": {"param": self.refine_param[0], "tol": self.refine_param[1]}}
                if self.refine_param
                else {}
            )
        )

    def extended(self, values: Sequence[float]) -> SweepSpec:
        """This sweep with ``values`` added to the list of the bisected parameter (sorted, no
        repeats): same settings, same fingerprint, more cases."""
        assert self.refine_param is not None
        name = self.refine_param[0]
        grown = tuple(sorted(set(getattr(self, name)) | {float(v) for v in values}))
        return dataclasses.replace(self, **{name: grown})

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.settings(), sort_keys=True).encode()).hexdigest()


def make_spec(
    *,
    dof: str | int | Sequence[int] = 3,
    road: str | Sequence[str] = "high",
    vehicle: str | Path | Sequence[str | Path] = "sedan",
    vx0: str | float | Sequence[float] = 30.0,
    delta: str | float | Sequence[float] = 0.0,
    grid: Grid | None = None,
    v_eps: float = DEFAULT_V_EPS,
    overrides: dict[str, float] | None = None,
    refine: int = 0,
    refine_param: str | None = None,
    **run: Any,
) -> SweepSpec:
    """Validate every setting and every case (refusing with a one-line :class:`SweepError` or
    the engine's own errors) and return the :class:`SweepSpec`. ``run`` are the integration
    settings of :func:`vlyap_taichi.settings.run_settings` (``t_end``, ``dt``, ``renorm``, ``method``,
    ``log_base``, ``initial_frame``; defaults :data:`vlyap_taichi.settings.RUN_DEFAULTS`); ``refine``
    refines each case's grid that many levels (:mod:`vlyap_taichi.refine`); ``refine_param``
    ("delta:TOL" or "vx0:TOL") bisects that parameter where the stable area falls to zero
    (:mod:`.critical`)."""
    if refine:
        fine_grid(grid or PAPER_GRID, refine)  # the level count and the equivalent grid's size
    dofs = parse_dofs(dof)
    roads = parse_names(road, "road")
    labels = parse_names(str(vehicle) if isinstance(vehicle, (str, Path)) else [str(v) for v in vehicle], "vehicle")
    vx_vals = parse_values(vx0, "vx0")
    d_vals = parse_values(delta, "delta")
    rp = parse_refine_param(refine_param, {"vx0": vx_vals, "delta": d_vals}) if refine_param is not None else None
    if rp is not None:  # the bisected list is kept sorted, without repeats
        vx_vals = tuple(sorted(set(vx_vals))) if rp[0] == "vx0" else vx_vals
        d_vals = tuple(sorted(set(d_vals))) if rp[0] == "delta" else d_vals
    settings = run_settings(**(RUN_DEFAULTS | run), dofs=dofs)
    ov = dict(overrides or {})
    for k, opt in (("delta", "--delta"), ("vx", "--vx0")):
        if k in ov:
            raise SweepError(f"--set {k} is not allowed in a sweep; give the values with {opt}")
    if "mu" in ov and len(roads) > 1:
        raise SweepError("--set mu would give every road the same friction; sweep one --road with it")
    for d in dofs:
        for x in vx_vals:
            check_vx0(d, x)
    vehicles = tuple(load_vehicle(v) for v in labels)
    spec = SweepSpec(
        vehicle_labels=tuple(Path(v).stem if Path(v).suffix == ".toml" else v for v in labels),
        vehicles=vehicles,
        dofs=dofs,
        roads=tuple(load_road(r) for r in roads),
        vx0=vx_vals,
        delta=d_vals,
        run=settings,
        grid=grid or PAPER_GRID,
        v_eps=float(v_eps),
        overrides=tuple(sorted(ov.items())),
        refine=int(refine),
        refine_param=rp,
        seed=(vx_vals if rp[0] == "vx0" else d_vals) if rp else None,
    )
    if len(set(spec.vehicle_labels)) != len(spec.vehicle_labels):
        raise SweepError(f"--vehicle: two vehicles share the name {spec.vehicle_labels}")
    for c in spec.cases:
        spec.params(c).vector()  # every case's parameters must be valid (|delta| < pi/2, tyres ...)
    return spec


def parse_refine_param(text: str, values: dict[str, tuple[float, ...]]) -> tuple[str, float]:
    """``PARAM:TOL`` of ``--refine-param`` as (param, tol): param one of ``values`` (with at
    least two distinct values), tol a finite number > 0."""
    head = f"--refine-param {text!r}"
    parts = str(text).split(":")
    if len(parts) != 2 or not parts[0].strip() or not parts[1].strip():
        raise SweepError(f"{head}: expected PARAM:TOL, e.g. delta:1e-4")
    name = parts[0].strip()
    if name not in values:
        raise SweepError(f"{head}: unknown parameter {name!r}; one of {', '.join(values)}")
    try:
        tol = float(parts[1])
    except ValueError:
        raise SweepError(f"{head}: TOL is not a number") from None
    if not math.isfinite(tol) or tol <= 0:
        raise SweepError(f"{head}: TOL must be a finite number > 0")
    if len(set(values[name])) < 2:
        raise SweepError(f"{head}: needs at least 2 values of {name}, got {len(set(values[name]))}")
    return name, tol


_ABSENT = object()
#: differing keys named in full in a refusal; the rest are counted
_SHOWN_KEYS = 6


def _label(entry: Any) -> Any:
    return entry.get("label", entry.get("name")) if isinstance(entry, dict) else None


def setting_differences(old: Any, new: Any, path: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, old value, new value) of every leaf where two settings records differ.

    Lists of records named by ``label`` or ``name`` (vehicles, roads) are compared record by
    record under those names while the names agree; other lists are compared whole."""
    if old == new:
        return []
    if isinstance(old, dict) and isinstance(new, dict):
        keys = [*new, *(k for k in old if k not in new)]  # in the order this run states them
        return [d for k in keys for d in setting_differences(old.get(k, _ABSENT), new.get(k, _ABSENT), _join(path, k))]
    if isinstance(old, list) and isinstance(new, list):
        names = [_label(e) for e in old]
        if None not in names and names == [_label(e) for e in new]:
            return [
                d for n, a, b in zip(names, old, new, strict=True) for d in setting_differences(a, b, _join(path, n))
            ]
    return [(path, old, new)]


def _join(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _show(value: Any) -> str:
    if value is _ABSENT:
        return "(none)"
    if isinstance(value, list) and value and all(_label(e) is not None for e in value):
        value = [_label(e) for e in value]
    s = value if isinstance(value, str) else json.dumps(value)
    return s if len(s) <= 40 else s[:37] + "..."


def mismatch_message(path: Path, old: dict[str, Any], new: dict[str, Any], old_version: Any = None) -> str:
    """One line naming every differing setting (dotted keys, old and new value) and the versions
    when they differ, for a sweep directory started with ``old`` that is now run with ``new``."""
    diffs = [d for d in setting_differences(old, new) if d[0] != "version"]
    if any(k == "integrator.name" for k, _, _ in diffs):  # another method: its parameters differ as a matter of course
        diffs = [d for d in diffs if d[0] == "integrator.name" or not d[0].startswith("integrator.")]
    v_old, v_new = old.get("version", old_version), new.get("version")
    shown, rest = diffs[:_SHOWN_KEYS], len(diffs) - _SHOWN_KEYS
    if len(shown) == 1:
        was, now = [f"{shown[0][0]} = {_show(shown[0][1])}"], [_show(shown[0][2])]
    else:
        was = [f"{k} = {_show(a)}" for k, a, _ in shown]
        now = [f"{k} = {_show(b)}" for k, _, b in shown]
    if v_old != v_new:
        was.append(f"vlyap {_show(v_old if v_old is not None else _ABSENT)}")
        now.append(_show(v_new))
    if not was:  # equal records under another fingerprint (hand-edited manifest)
        was, now = ["other settings"], ["these"]
    more = f"; {rest} more key(s) differ" if rest > 0 else ""
    return f"sweep {path} was started with {_and(was)}; this run has {_and(now)}{more} (use --restart to discard it)"


def _and(parts: list[str]) -> str:
    return parts[0] if len(parts) == 1 else f"{', '.join(parts[:-1])} and {parts[-1]}"
