"""The paper's study as one call: :func:`make_figures` regenerates Figs. 3-14 (``vlyap figures``).

Each figure names the *runs* it needs (one :func:`vlyap_taichi.api.compute` call each); runs are
computed once and shared (Figs. 5 and 7 from the same two 2-DOF runs, 9-11 from the 3-DOF runs,
3 and 4 from one 5-DOF run with snapshots at 60 and 100 s and T = 150 s), saved beside the
figures as ``run_<name>.npz`` (``vlyap plot`` re-draws them) and summarised, with the numbers
REPRODUCTION.md quotes, in ``summary.json``. ``quick`` uses coarse grids and short horizons
(the whole set in about a minute); ``reuse`` loads a run file already in the output folder
when it was made with exactly the same settings (re-drawing without recomputing).

Numerics stay in :mod:`api`, drawing in :mod:`plotting` / :mod:`phase`; this module only
chooses settings, shares runs, and collects numbers.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import api, plotting
from ._version import __version__
from .grid import FIG3_GRID, PAPER_GRID, Grid
from .phase import PhasePortrait, draw_phase, phase_portrait
from .result import Result, atomic_write_bytes, load
from .summary import summarize

FIGURE_IDS = tuple(range(3, 15))
FIG3_TIMES = (60.0, 100.0, 150.0)
QUICK_SCALE = 0.1  # quick: Fig. 3/4 times x 0.1
PAPER_PROCEDURE = {"method": "rk4", "dt": 0.01, "v_eps": 0.0}
ROAD_TEXT = {"high": "high-adhesion road (μ = 1.0)", "low": "low-adhesion road (μ = 0.3)"}
#: the paper's computation times (its section on the 5-DOF model) [s], for the 81 x 51 grid
PAPER_TIMES_S = {2: 8.0, 3: 25.0, 5: 55.0}

QUICK_GRIDS = {
    2: Grid((-10.0, 10.0), (-1.0, 1.0), 17, 11),
    3: Grid((-10.0, 10.0), (-1.0, 1.0), 17, 11),
    5: Grid((-10.0, 10.0), (-1.0, 1.0), 9, 7),
    "fig3": Grid((-20.0, 20.0), (-1.5, 1.5), 9, 7),
}
QUICK_T = {2: 20.0, 3: 20.0, 5: 10.0}


class StudyError(ValueError):
    """Bad ``vlyap figures`` input (one-line message)."""


def parse_only(values: Iterable[str] | None) -> tuple[int, ...]:
    """'5', '05', 'fig05', '5,7', '3-6' -> figure numbers (sorted); empty -> all of 3..14."""
    out: set[int] = set()
    for v in values or ():
        for part in str(v).replace(" ", "").split(","):
            if not part:
                continue
            p = part.lower().removeprefix("fig")
            try:
                if "-" in p:
                    lo, hi = (int(x.lower().removeprefix("fig")) for x in p.split("-", 1))
                    nums = range(lo, hi + 1)
                else:
                    nums = range(int(p), int(p) + 1)
            except ValueError:
                raise StudyError(f"--only expects figure numbers 3..14 (e.g. 5, fig05, 3-6), got '{part}'") from None
            for k in nums:
                if k not in FIGURE_IDS:
                    raise StudyError(f"--only: the paper's figures with results are 3..14, got '{part}'")
                out.add(k)
    return tuple(sorted(out)) if out else FIGURE_IDS


# ---------------------------------------------------------------------------------------------
# Runs: one compute() each, shared between figures
# ---------------------------------------------------------------------------------------------


def run_settings(name: str, quick: bool) -> dict[str, Any]:
    """The compute() settings of a named run (JSON-ready; ``grid`` as [vy_range, w_range, nvy, nw])."""
    parts = name.split("-")  # e.g. "5dof-low", "5dof-high-paper", "5dof-low-fig3"
    dof, road = int(parts[0][0]), parts[1]
    s: dict[str, Any] = {
        "dof": dof, "road": road, "vehicle": "sedan", "vx0": 30.0, "delta": 0.0, "v_eps": api.DEFAULT_V_EPS,
        "method": api.DEFAULT_METHOD, "dt": 0.01, "t_end": QUICK_T[dof] if quick else 100.0, "snapshot_times": [],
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


# ---------------------------------------------------------------------------------------------
# Numbers
# ---------------------------------------------------------------------------------------------


def _median(v: np.ndarray) -> float | None:
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


def region_medians(result: Result, values: np.ndarray) -> dict[str, Any]:
    """Medians of ``values`` over the stable and the unstable (diverged / spun) points."""
    lab = np.asarray(result["outcome"])
    ok = ~np.asarray(result.failed, bool)
    st, un = ok & (lab == 0), ok & (lab > 0)
    med_st = _median(values[st])
    above = float(np.mean(values[un] > med_st)) if un.any() and med_st is not None else None
    return {
        "median_stable": med_st,
        "median_unstable": _median(values[un]),
        "stable_points": int(st.sum()),
        "unstable_points": int(un.sum()),
        # share of the unstable points whose value lies above the stable region's median (Fig. 14's
        # "smaller than in a part of the unstable region, but larger than other part")
        "unstable_above_stable_median_share": above,
    }


def run_numbers(rec: RunRecord) -> dict[str, Any]:
    """Per-run numbers for summary.json: areas, medians per region, asymptotic/neutral shares,
    final-vx layers, failures, timings."""
    r = rec.result
    s = summarize(r)
    out: dict[str, Any] = {
        "label": run_label(rec.name, rec.settings),
        "file": rec.path.name,
        "settings": rec.settings,
        "reused": rec.reused,
        "wall_s": rec.wall_s,
        "compile_s": r.meta.get("timings", {}).get("compile_s"),
        "n_points": s["points"],
        "n_failed": s["failed"],
        "stable_area_m_s_rad_s": s["regions"].get("stable_area"),
        "stable_fraction": s["regions"].get("stable_fraction"),
        "regions": {k: s["regions"][k] for k in ("stable", "unstable") if k in s["regions"]},
        "lle": s["lle"],
        "lsum": s["lsum"],
        "sum_minus_trace_max": s["sum_minus_trace_max"],
        "lle_negative_share": s["lle_negative_share"],
    }
    if r.meta["model"]["dof"] != 2:
        vxT = np.asarray(r["final_state"])[..., 2]
        fin = region_medians(r, vxT)
        ok = ~np.asarray(r.failed, bool)
        out["final_vx"] = {
            "median_stable": fin["median_stable"],
            "median_unstable": fin["median_unstable"],
            "min": float(np.min(vxT[ok])) if ok.any() else None,
            "max": float(np.max(vxT[ok])) if ok.any() else None,
            # the "layers": distinct final speeds, rounded to 0.5 m/s
            "distinct_0p5": int(np.unique(np.round(2 * vxT[ok]) / 2).size) if ok.any() else 0,
        }
        out["came_to_rest_share"] = float(np.mean(np.asarray(r["came_to_rest"], bool)))
    return out


def panel_numbers(rec: RunRecord, key: str, threshold: float | None = None) -> dict[str, Any]:
    r = rec.result
    v = np.asarray(r[key], float)
    d = {"run": rec.name, "quantity": key, **region_medians(r, v)}
    d["stable_area_m_s_rad_s"] = r.meta["regions"].get("stable_area")
    d["stable_fraction"] = r.meta["regions"].get("stable_fraction")
    d["n_failed"] = r.n_failed
    if threshold is not None:
        d["threshold"] = threshold
        d["hidden_below_threshold"] = int(np.sum(np.isfinite(v) & (v < threshold) & ~r.failed))
    return d


def _fmt(x: Any, f: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, f)


def snapshot_result(result: Result, t: float) -> Result:
    """A view of ``result`` whose exponents are those of the snapshot at time ``t`` [s]."""
    ts = np.asarray(result["snapshot_t"], float)
    k = int(np.argmin(np.abs(ts - t)))
    if abs(ts[k] - t) > 1e-6 * max(1.0, t):
        raise StudyError(f"no snapshot at t = {t:g} s in this result (have {', '.join(f'{x:g}' for x in ts)})")
    spec = np.asarray(result["snapshot_spectrum"][k])
    arrays = dict(result.arrays, spectrum=spec, lle=spec[..., 0], lsum=spec.sum(axis=-1))
    return Result(arrays, dict(result.meta, t_end=float(ts[k])))


# ---------------------------------------------------------------------------------------------
# The study
# ---------------------------------------------------------------------------------------------


@dataclass
class Output:
    """One figure file and the numbers behind it."""

    figure: int
    file: str
    numbers: dict[str, Any]


@dataclass
class Study:
    out_dir: Path
    quick: bool = False
    reuse: bool = False
    cmap: str = plotting.DEFAULT_CMAP
    log: Callable[[str], None] = print
    progress: Callable[[str], Callable[[float, float], None] | None] | None = None
    runs: dict[str, RunRecord] = field(default_factory=dict)
    computed_s: float = 0.0

    # -- runs -------------------------------------------------------------------------------
    def run(self, name: str) -> RunRecord:
        if name in self.runs:
            return self.runs[name]
        s = run_settings(name, self.quick)
        path = self.out_dir / f"run_{name.replace('-', '_')}.npz"
        if self.reuse and path.is_file():
            try:
                old = load(path)
            except ValueError:
                old = None
            if old is not None and old.meta.get("figures_run", {}).get("settings") == s:
                rec = RunRecord(name, s, old, path, True, float(old.meta["timings"]["wall_s"]))
                self.runs[name] = rec
                self.log(f"  reused {path.name} ({run_label(name, s)}; its computation took {rec.wall_s:.1f} s)")
                return rec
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
        rec = RunRecord(name, s, res, path, False, wall)
        self.runs[name] = rec
        reg = res.meta["regions"]
        self.log(
            f"  computed {name} ({run_label(name, s)}): {wall:.1f} s, {res.n_failed} failed, stable area "
            f"{_fmt(reg['stable_area'])} m/s·rad/s ({100 * reg['stable_fraction']:.1f} %) -> {path.name}"
        )
        return rec

    def save(self, fig: Any, stem: str) -> str:
        name = f"{stem}.png"
        plotting.save_figure(fig, self.out_dir / name)
        return name

    # -- heat maps over both roads ------------------------------------------------------------
    def road_maps(self, fig_no: int, stem: str, dof: int, key: str, what: str, *, threshold: float | None = None,
                  roads: Sequence[str] = ("high", "low"), variant: str = "") -> Output:  # fmt: skip
        recs = [self.run(f"{dof}dof-{road}{variant}") for road in roads]
        items, numbers = [], []
        for road, rec in zip(roads, recs, strict=True):
            n = panel_numbers(rec, key, threshold)
            numbers.append(n)
            sub = (
                f"{ROAD_TEXT[road]}: stable area {_fmt(n['stable_area_m_s_rad_s'])} m/s·rad/s "
                f"({100 * n['stable_fraction']:.1f} %)\nmedian {key}: stable {_fmt(n['median_stable'])}, "
                f"unstable {_fmt(n['median_unstable'])} {rec.result.meta['exponent_unit']}"
            )
            items.append(plotting.MapItem(rec.result, key, sub, threshold))
        r0 = recs[0].result
        head = f"Fig. {fig_no}: {what}, {dof}-DOF model" + (f", values above {threshold:g} shown" if threshold else "")
        meta = dict(r0.meta, road=" & ".join(roads), mu=None)
        fig = plotting.maps_figure(items, suptitle=f"{head}\n{plotting.run_title(meta)}", cmap=self.cmap)
        return Output(fig_no, self.save(fig, stem), {"panels": numbers})

    # -- phase portraits -----------------------------------------------------------------------
    def phase(self, dof: int, *, zoom: bool = False) -> PhasePortrait:
        mp = api.model_params("sedan", "high", vx=30.0)
        if self.quick:
            nvy, nw, t_end, samples = (4, 4, 5.0, 200) if zoom else (5, 4, 5.0, 200)
        else:
            nvy, nw, t_end, samples = (9, 7, 20.0, 1000) if zoom else (11, 9, 20.0 if dof == 2 else 40.0, 1000)
        return phase_portrait(dof, mp, nvy=nvy, nw=nw, t_end=t_end, samples=samples, zoom=zoom)

    @staticmethod
    def phase_numbers(pp: PhasePortrait) -> dict[str, Any]:
        end = np.array([s[np.all(np.isfinite(s), axis=1)][-1] for s in pp.states])
        d: dict[str, Any] = {
            "trajectories": pp.n, "t_end_s": pp.t_end, "left_finite_range": pp.escaped,
            "start_box": [list(pp.vy_range), list(pp.w_range)],
            "end_max_abs_vy": float(np.max(np.abs(end[:, 0]))), "end_max_abs_w": float(np.max(np.abs(end[:, 1]))),
        }  # fmt: skip
        near = np.hypot(end[:, 0], end[:, 1] * 10) < 0.1
        d["ended_near_equilibrium_line"] = int(near.sum())
        if pp.states.shape[-1] >= 3:
            d["end_vx_min"], d["end_vx_max"] = float(end[:, 2].min()), float(end[:, 2].max())
        return d

    def phase_figure(self, fig_no: int, stem: str, dof: int) -> Output:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if dof == 2:
            big, small = self.phase(2), self.phase(2, zoom=True)
            fig = Figure(figsize=(15.0, 6.4), dpi=plotting.DPI, layout="constrained")
            FigureCanvasAgg(fig)
            a, b = fig.subplots(1, 2)
            draw_phase(big, fig=fig, ax=a, title=f"(a) large range, {big.n} start points, {big.t_end:g} s each")
            draw_phase(small, fig=fig, ax=b, title=f"(b) near the stable equilibrium, {small.n} start points")
            fig.suptitle(f"Fig. 6: 2-DOF phase portrait\n{big.title.split(': ', 1)[1]}", fontsize=10)
            nums = {"a": self.phase_numbers(big), "b": self.phase_numbers(small)}
        else:
            pp = self.phase(dof)
            fig = draw_phase(pp, vx_as="colour", title=f"Fig. {fig_no}: {pp.title[0].lower()}{pp.title[1:]}")
            nums = self.phase_numbers(pp)
        return Output(fig_no, self.save(fig, stem), nums)

    # -- Figs. 3 and 4 -------------------------------------------------------------------------
    def fig3_times(self) -> tuple[float, ...]:
        return tuple(t * (QUICK_SCALE if self.quick else 1.0) for t in FIG3_TIMES)

    def fig03(self) -> Output:
        rec = self.run("5dof-low-fig3")
        items, nums = [], []
        for t in self.fig3_times():
            view = snapshot_result(rec.result, t)
            n = region_medians(view, np.asarray(view["lsum"], float))
            n["t_s"] = t
            nums.append(n)
            sub = f"T = {t:g} s: median sum stable {_fmt(n['median_stable'])}, spun {_fmt(n['median_unstable'])} 1/s"
            items.append(plotting.MapItem(view, "lsum", sub))
        reg = rec.result.meta["regions"]
        meta = dict(rec.result.meta)
        head = (
            f"Fig. 3: sum of Lyapunov exponents at T = {', '.join(f'{t:g}' for t in self.fig3_times())} s "
            f"(one run, snapshots), 5-DOF, low road; stable area {_fmt(reg['stable_area'])} m/s·rad/s "
            f"({100 * reg['stable_fraction']:.1f} %)"
        )
        fig = plotting.maps_figure(items, suptitle=f"{head}\n{plotting.run_title(meta)}", cmap=self.cmap)
        return Output(3, self.save(fig, "fig03_5dof_low_sum_60_100_150s"), {"snapshots": nums})

    def fig04(self) -> Output:
        rec = self.run("5dof-low-fig3")
        t1, t2, t3 = self.fig3_times()
        sums = {t: np.asarray(snapshot_result(rec.result, t)["lsum"], float) for t in (t1, t2, t3)}
        ok = ~np.asarray(rec.result.failed, bool)
        stable = (np.asarray(rec.result["outcome"]) == 0) & ok
        items, nums = [], {}
        for tag, (a, b) in (("a", (t1, t2)), ("b", (t2, t3))):
            x, y = np.where(ok, sums[a], np.nan), np.where(ok, sums[b], np.nan)
            slope, icpt, r2 = plotting.linear_fit(x, y)
            rank = _spearman(x[ok], y[ok])
            nums[tag] = {"x_t_s": a, "y_t_s": b, "slope": slope, "intercept": icpt, "r2": r2, "spearman": rank}
            items.append(
                plotting.ScatterItem(x, y, f"sum of exponents at T = {a:g} s [1/s]",
                                     f"sum of exponents at T = {b:g} s [1/s]",
                                     f"({tag}) {a:g} s → {b:g} s: R² = {r2:.5f}, Spearman ρ = {rank:.4f}", stable)
            )  # fmt: skip
        fig = plotting.scatter_fit_figure(
            items, suptitle=f"Fig. 4: mapping of the exponent sum between times (same run as Fig. 3)\n"
            f"{plotting.run_title(rec.result.meta)}",
        )  # fmt: skip
        return Output(4, self.save(fig, "fig04_5dof_low_sum_mapping"), nums)

    # -- the figure table ----------------------------------------------------------------------
    def figure(self, k: int) -> list[Output]:
        if k == 3:
            return [self.fig03()]
        if k == 4:
            return [self.fig04()]
        if k == 5:
            return [self.road_maps(5, "fig05_2dof_lle", 2, "lle", "largest Lyapunov exponent")]
        if k == 6:
            return [self.phase_figure(6, "fig06_2dof_phase", 2)]
        if k == 7:
            return [self.road_maps(7, "fig07_2dof_sum", 2, "lsum", "sum of Lyapunov exponents")]
        if k == 8:
            return [self.phase_figure(8, "fig08_3dof_phase", 3)]
        if k == 9:
            return [self.road_maps(9, "fig09_3dof_lle", 3, "lle", "largest Lyapunov exponent")]
        if k == 10:
            return [self.road_maps(10, "fig10_3dof_sum_above_m30", 3, "lsum", "sum of Lyapunov exponents",
                                   threshold=-30.0)]  # fmt: skip
        if k == 11:
            return [self.road_maps(11, "fig11_3dof_low_sum_above_m300", 3, "lsum", "sum of Lyapunov exponents",
                                   threshold=-300.0, roads=("low",))]  # fmt: skip
        if k == 12:
            return [self.phase_figure(12, "fig12_5dof_phase", 5)]
        key, what = ("lle", "largest Lyapunov exponent") if k == 13 else ("lsum", "sum of Lyapunov exponents")
        stem = "fig13_5dof_lle" if k == 13 else "fig14_5dof_sum"
        paper = self.road_maps(k, f"{stem}_paper_rk4", 5, key, what + " (the paper's rk4, dt 0.01 s, v_eps 0)",
                               variant="-paper")  # fmt: skip
        return [self.road_maps(k, stem, 5, key, what), paper]


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation (ties broken by order; enough for a mapping check)."""
    if x.size < 2:
        return float("nan")
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


#: order of work: cheap runs first, so a stopped full run leaves the most figures
WORK_ORDER = (5, 7, 6, 9, 10, 11, 8, 12, 13, 14, 3, 4)


def machine() -> dict[str, Any]:
    load_avg = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "load_average_at_start": list(load_avg) if load_avg else None,
    }


def make_figures(
    out_dir: str | Path,
    *,
    only: Sequence[int] | None = None,
    quick: bool = False,
    reuse: bool = False,
    cmap: str = plotting.DEFAULT_CMAP,
    log: Callable[[str], None] = print,
    progress: Callable[[str], Callable[[float, float], None] | None] | None = None,
) -> dict[str, Any]:
    """Regenerate the paper's figures ``only`` (default all of 3..14) into ``out_dir``; write
    ``summary.json`` there (merged with an existing one from the same mode) and return it."""
    out = Path(out_dir)
    figs = tuple(only) if only else FIGURE_IDS
    study = Study(out, quick=quick, reuse=reuse, cmap=cmap, log=log, progress=progress)
    started = time.perf_counter()
    info = machine()
    outputs: dict[str, dict[str, Any]] = {}
    for k in [k for k in WORK_ORDER if k in figs]:
        t0, c0 = time.perf_counter(), study.computed_s
        log(f"fig{k:02d}: ...")
        outs = study.figure(k)
        total = time.perf_counter() - t0
        computed = study.computed_s - c0
        for o in outs:
            outputs[o.file] = {"figure": k, "numbers": o.numbers}
        entry = outputs[outs[0].file]
        entry.update(compute_s=computed, draw_s=total - computed, total_s=total)
        log(f"fig{k:02d}: {_figure_line(outs)} [{total:.1f} s: compute {computed:.1f} s] -> "
            + ", ".join(o.file for o in outs))  # fmt: skip
    total_s = time.perf_counter() - started
    summary = _merge_summary(out / "summary.json", {
        "vlyap": __version__, "quick": quick, "machine": info,
        "last_invocation": {"figures": list(figs), "total_s": total_s, "computed_s": study.computed_s,
                            "reused_runs": sorted(n for n, r in study.runs.items() if r.reused)},
        "paper_computation_times_s": {f"{k}-DOF": v for k, v in PAPER_TIMES_S.items()},
        "runs": {n: run_numbers(r) for n, r in study.runs.items()},
        "figures": outputs,
    })  # fmt: skip
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=1, default=_json) + "\n").encode())
    log("run times:")
    for n, r in sorted(study.runs.items(), key=lambda kv: -kv[1].wall_s):
        log(f"  {n:<16} {r.wall_s:8.1f} s{' (reused)' if r.reused else ''}  {run_label(n, r.settings)}")
    mode = ", quick" if quick else ""
    log(f"vlyap figures: {len(outputs)} figure files in {out} in {total_s:.1f} s "
        f"({study.computed_s:.1f} s computing{mode}); numbers in {out / 'summary.json'}")  # fmt: skip
    return summary


def _figure_line(outs: list[Output]) -> str:
    """The per-figure stderr line: stable areas and medians, or R², or the phase-portrait counts."""
    bits = []
    for o in outs[:1]:
        n = o.numbers
        if "panels" in n:
            for p in n["panels"]:
                bits.append(
                    f"{p['run']}: stable {_fmt(p['stable_area_m_s_rad_s'])} m/s·rad/s "
                    f"({100 * p['stable_fraction']:.1f} %), median {p['quantity']} stable {_fmt(p['median_stable'])} "
                    f"/ unstable {_fmt(p['median_unstable'])}"
                )
        elif "snapshots" in n:
            bits += [f"T={s['t_s']:g} s median sum stable {_fmt(s['median_stable'])} / "
                     f"spun {_fmt(s['median_unstable'])}" for s in n["snapshots"]]  # fmt: skip
        elif "a" in n and "r2" in n["a"]:
            bits += [f"R²({n[t]['x_t_s']:g}->{n[t]['y_t_s']:g} s) = {n[t]['r2']:.5f}" for t in ("a", "b")]
        else:
            pps = [n["a"], n["b"]] if "a" in n else [n]
            bits += [f"{p['trajectories']} trajectories, {p['left_finite_range']} left the finite range" for p in pps]
    return "; ".join(bits)


def _merge_summary(path: Path, new: dict[str, Any]) -> dict[str, Any]:
    """Keep the runs/figures of an earlier invocation in the same mode (``--only`` adds to them)."""
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return new
    if old.get("quick") != new["quick"]:
        return new
    merged = dict(new)
    merged["earlier_invocations"] = [*old.get("earlier_invocations", []), old.get("last_invocation")]
    merged["runs"] = {**old.get("runs", {}), **new["runs"]}
    merged["figures"] = {**old.get("figures", {}), **new["figures"]}
    return merged


def _json(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)
