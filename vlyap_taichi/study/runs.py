"""The runs of the paper's study: their settings, one :func:`vlyap_taichi.api.compute` call
each, computed once per invocation and shared between the figures that need them, and saved as
``run_<name>.npz`` beside the figures (``vlyap plot`` re-draws them; ``reuse`` loads one made
with exactly the same settings instead of recomputing it).

A run's name says what it is: ``<dof>dof-<road>`` plus ``-paper`` (the paper's integration
procedure) or ``-fig3`` (the Fig. 3 grid, speed and snapshot times).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import api
from ..grid import FIG3_GRID, PAPER_GRID, Grid
from ..result import Result, load

FIG3_TIMES = (60.0, 100.0, 150.0)
QUICK_SCALE = 0.1  # quick: Fig. 3/4 times x 0.1
PAPER_PROCEDURE = {"method": "rk4", "dt": 0.01, "v_eps": 0.0}

QUICK_GRIDS = {
    2: Grid((-10.0, 10.0), (-1.0, 1.0), 17, 11),
    3: Grid((-10.0, 10.0), (-1.0, 1.0), 17, 11),
    5: Grid((-10.0, 10.0), (-1.0, 1.0), 9, 7),
    "fig3": Grid((-20.0, 20.0), (-1.5, 1.5), 9, 7),
}
QUICK_T = {2: 20.0, 3: 20.0, 5: 10.0}


class StudyError(ValueError):
    """Bad ``vlyap figures`` input (one-line message)."""


def fmt(x: Any, f: str = ".4g") -> str:
    """A number for a log line or a panel title: '-' for None and NaN."""
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, f)


def run_settings(name: str, quick: bool) -> dict[str, Any]:
    """The compute() settings of a named run (JSON-ready; ``grid`` as [vy_range, w_range, nvy, nw])."""
    parts = name.split("-")  # e.g. "5dof-low", "5dof-high-paper", "5dof-low-fig3"
    dof, road = int(parts[0][0]), parts[1]
    method, dt = api.resolve_method(dof, None, None)
    s: dict[str, Any] = {
        "dof": dof, "road": road, "vehicle": "sedan", "vx0": 30.0, "delta": 0.0, "v_eps": api.DEFAULT_V_EPS,
        "method": method.name, "dt": dt, "t_end": QUICK_T[dof] if quick else 100.0, "snapshot_times": [],
    }  # fmt: skip
    grid = QUICK_GRIDS[dof] if quick else PAPER_GRID
    if "paper" in parts:
        s.update(PAPER_PROCEDURE)
    if "fig3" in parts:
        scale = QUICK_SCALE if quick else 1.0
        s.update(vx0=40.0, t_end=FIG3_TIMES[-1] * scale, snapshot_times=[t * scale for t in FIG3_TIMES[:-1]])
        grid = QUICK_GRIDS["fig3"] if quick else FIG3_GRID
    s["grid"] = [list(grid.vy_range), list(grid.w_range), grid.nvy, grid.nw]
    return s


def _grid(s: dict[str, Any]) -> Grid:
    vy, w, nvy, nw = s["grid"]
    return Grid(tuple(vy), tuple(w), int(nvy), int(nw))


def run_label(name: str, s: dict[str, Any]) -> str:
    g = s["grid"]
    proc = "paper's rk4, dt 0.01 s, v_eps 0" if "paper" in name else f"{s['method']}, v_eps {s['v_eps']:g} m/s"
    return f"{s['dof']}-DOF {s['road']}, vx0 {s['vx0']:g} m/s, {g[2]}x{g[3]}, T {s['t_end']:g} s, {proc}"


@dataclass
class RunRecord:
    name: str
    settings: dict[str, Any]
    result: Result
    path: Path
    reused: bool
    wall_s: float  # the computation's wall time (from the result's timings when reused)


@dataclass
class RunCache:
    """The runs of one invocation by name: computed on first use (or reused from ``out_dir``),
    then shared; ``computed_s`` adds up the computing time."""

    out_dir: Path
    quick: bool = False
    reuse: bool = False
    log: Callable[[str], None] = print
    progress: Callable[[str], Callable[[float, float], None] | None] | None = None
    runs: dict[str, RunRecord] = field(default_factory=dict)
    computed_s: float = 0.0

    def run(self, name: str) -> RunRecord:
        if name in self.runs:
            return self.runs[name]
        s = run_settings(name, self.quick)
        path = self.out_dir / f"run_{name.replace('-', '_')}.npz"
        rec = self._reused(name, s, path) if self.reuse and path.is_file() else None
        if rec is None:
            rec = self._computed(name, s, path)
        self.runs[name] = rec
        return rec

    def _reused(self, name: str, s: dict[str, Any], path: Path) -> RunRecord | None:
        """The run file at ``path`` if it was made with the settings ``s`` and the method as it is
        now (its whole record: a method whose parameters or code path changed is recomputed)."""
        try:
            old = load(path)
        except ValueError:
            return None
        if old.meta.get("figures_run", {}).get("settings") != s:
            return None
        integ = api.get_integrator(s["method"])
        now = json.loads(json.dumps(integ.record() | integ.model_record(api.get_model(s["dof"]))))
        if old.meta.get("integrator") != now:
            return None
        rec = RunRecord(name, s, old, path, True, float(old.meta["timings"]["wall_s"]))
        self.log(f"  reused {path.name} ({run_label(name, s)}; its computation took {rec.wall_s:.1f} s)")
        return rec

    def _computed(self, name: str, s: dict[str, Any], path: Path) -> RunRecord:
        cb = self.progress(f"  {name}") if self.progress else None
        t0 = time.perf_counter()
        res = api.compute(
            dof=s["dof"], road=s["road"], vehicle=s["vehicle"], vx0=s["vx0"], delta=s["delta"], v_eps=s["v_eps"],
            grid=_grid(s), t_end=s["t_end"], dt=s["dt"], method=s["method"],
            snapshot_times=s["snapshot_times"], progress=cb,
        )  # fmt: skip
        wall = time.perf_counter() - t0
        self.computed_s += wall
        res.meta["figures_run"] = {"name": name, "settings": s, "quick": self.quick}
        res.save(path)
        reg = res.meta["regions"]
        self.log(
            f"  computed {name} ({run_label(name, s)}): {wall:.1f} s, {res.n_failed} failed, stable area "
            f"{fmt(reg['stable_area'])} m/s·rad/s ({100 * reg['stable_fraction']:.1f} %) -> {path.name}"
        )
        return RunRecord(name, s, res, path, False, wall)


def snapshot_result(result: Result, t: float) -> Result:
    """A view of ``result`` whose exponents are those of the snapshot at time ``t`` [s]."""
    ts = np.asarray(result["snapshot_t"], float)
    k = int(np.argmin(np.abs(ts - t)))
    if abs(ts[k] - t) > 1e-6 * max(1.0, t):
        raise StudyError(f"no snapshot at t = {t:g} s in this result (have {', '.join(f'{x:g}' for x in ts)})")
    spec = np.asarray(result["snapshot_spectrum"][k])
    arrays = dict(result.arrays, spectrum=spec, lle=spec[..., 0], lsum=spec.sum(axis=-1))
    return Result(arrays, dict(result.meta, t_end=float(ts[k])))
