"""Cost of each model's default method (``rk4-rho`` for the 2-/3-DOF models, ``exp-midpoint`` at its
20 ms output step for the 5-DOF model), or of any other (``--method``), against fixed-step RK4
(dt 0.01, v_eps 0) on the paper grid or a sub-grid of it (``--grid 21x13``).

    python benchmarks/default_vs_fixed.py                        # 2- and 3-DOF, both roads, T = 100 s
    python benchmarks/default_vs_fixed.py --cases 5:low --reps 1 --json out.json
    python benchmarks/default_vs_fixed.py --cases 5:high,5:low --method rk4-rho,exp-midpoint --grid 21x13

For each case all methods run in this one process, alternating (rk4, method 1, method 2, rk4, ...)
so that machine noise hits them alike; the kernel time of each run (``meta.timings.kernel_s``,
compile excluded) is recorded and the ratio of the medians reported, with the sub-steps the
default method took (relative to the fixed steps) and the points that needed sub-steps.
``--smoke`` is a few-second run on a tiny grid.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import vlyap_taichi as vl
from vlyap_taichi import backend
from vlyap_taichi.api import DEFAULT_METHODS, default_method
from vlyap_taichi.grid import PAPER_GRID, Grid


def one_case(dof: int, road: str, grid: Grid, t_end: float, reps: int, methods: list[str]) -> dict:
    """Kernel times of fixed RK4 and of each method on one case, alternating, and their ratios."""
    times: dict[str, list[float]] = {"rk4": [], **{m: [] for m in methods}}
    extra: dict[str, dict] = {}
    for _ in range(reps):
        for method in times:
            fixed = method == "rk4"
            r = vl.compute(
                dof=dof, road=road, grid=grid, t_end=t_end, method=method, **({"v_eps": 0.0} if fixed else {})
            )
            times[method].append(r.meta["timings"]["kernel_s"])
            if not fixed:
                extra[method] = {
                    "dt": r.meta["dt"],
                    "substeps_over_fixed": float(r["rk4_steps"].sum() / (grid.nvy * grid.nw * round(t_end / 0.01))),
                    "points_substepped": int((r["min_step"] < r.meta["dt"]).sum()),
                    "n_failed": int(r.meta["n_failed"]),
                }
    med = {m: float(np.median(v)) for m, v in times.items()}
    return {
        "dof": dof,
        "road": road,
        "points": grid.nvy * grid.nw,
        "t_end": t_end,
        "kernel_s": times,
        "median_s": med,
        "ratio": {m: med[m] / med["rk4"] for m in methods},
        "methods": extra,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="2:high,2:low,3:high,3:low", help="comma list of DOF:ROAD")
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--reps", type=int, default=2, help="runs of each method per case (alternating)")
    ap.add_argument("--threads", default="all", help="CPU threads ('all' = every core)")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--smoke", action="store_true", help="tiny grid and horizon: a few seconds")
    ap.add_argument("--method", default=None, help="comma list of methods timed against rk4 [default: the model's]")
    ap.add_argument("--grid", default=None, help="NVYxNW: a sub-grid over the paper grid's ranges")
    a = ap.parse_args(argv)
    backend.init("cpu", None if a.threads == "all" else int(a.threads))
    grid, t_end, reps = PAPER_GRID, a.t_end, a.reps
    if a.grid:
        nvy, nw = (int(k) for k in a.grid.lower().split("x"))
        grid = Grid(nvy=nvy, nw=nw)
    if a.smoke:
        grid, t_end, reps = Grid(nvy=4, nw=3), 1.0, 1
    rows = []
    for spec in a.cases.split(","):
        dof, road = spec.split(":")
        methods = a.method.split(",") if a.method else [default_method(int(dof))]
        t0 = time.perf_counter()
        row = one_case(int(dof), road, grid, t_end, reps, methods)
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
        for m in methods:
            x = row["methods"][m]
            print(
                f"{dof}-DOF {road:4s}: rk4 {row['median_s']['rk4']:7.2f} s  {m} {row['median_s'][m]:7.2f} s  "
                f"ratio {row['ratio'][m]:.2f}  sub-steps/fixed {x['substeps_over_fixed']:.2f}  "
                f"points sub-stepped {x['points_substepped']}  failed {x['n_failed']}",
                flush=True,
            )
    doc = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {"cpu": platform.processor(), "cores": os.cpu_count(), "python": platform.python_version()},
        "settings": vars(a) | {"grid": [grid.nvy, grid.nw], "default_methods": DEFAULT_METHODS},
        "rows": rows,
    }
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
