"""The switches of f at delta_f != 0: convergence with saltation, and its effect on a delta_f sweep.

    python benchmarks/switches.py converge --dof 3 --nvy 81 --nw 51 --delta 0.02 [--no-saltation]
    python benchmarks/switches.py effect --dof 3 --nvy 81 --nw 51 --deltas 0,0.01,0.02,0.05
    PYTHONPATH=DIR python benchmarks/switches.py cost --dof 3 --method rk4 --delta 0.02

``cost``: ``LyapunovRun`` on a 41 x 26 grid of the paper's range (low road, v_eps = 0.5 m/s),
compiled first, 3000 steps of 0.01 s, twice; prints the smaller kernel time (run it for each
version in turn, ``PYTHONPATH`` pointing at each; it uses only what 84c720d already had).

``converge``: ``api.converge`` (what ``vlyap converge`` runs: the default method against dt/4,
zmax/4) on the low road at T = 100 s; prints the shares of points with lambda_1 within 1e-3 and
the sum within 1e-3 relative, the largest changes, failures, kernel times and crossings.
``effect``: per delta_f, the same run with and without saltation; prints per point the largest
and median change of lambda_1 and of the sum, the stable areas, the outcome labels that changed,
the crossings and the kernel times. One JSON line per row, then ``RESULT`` and the whole record.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

import vlyap_taichi.api as api
from vlyap_taichi.grid import Grid


def converge_row(dof: int, grid: Grid, delta: float, saltation: bool) -> dict[str, Any]:
    """Shares and largest changes of the default method against its 4x finer setting."""
    c, _f, s = api.converge(dof=dof, road="low", grid=grid, t_end=100.0, delta=delta, saltation=saltation)
    d1, ds = np.abs(c["d_lle"]), c["d_lsum_rel"]
    return {
        "dof": dof, "grid": [grid.nvy, grid.nw], "delta": delta, "saltation": saltation,
        "share_lle": float(np.mean(d1 <= 1e-3)), "share_sum": float(np.mean(ds <= 1e-3)),
        "share_both": float(np.mean(c["converged"])), "max_dlle": float(np.nanmax(d1)),
        "max_dsum_rel": float(np.nanmax(ds)), "median_dsum_rel": float(np.nanmedian(ds)),
        "n_failed": s["n_failed"], "kernel_s": [c.meta["timings"]["kernel_s"], _f.meta["timings"]["kernel_s"]],
        "crossings": c.meta["switch_crossings"],
    }  # fmt: skip


def effect_row(dof: int, grid: Grid, delta: float) -> dict[str, Any]:
    """Per-point change of lambda_1 and of the sum that the saltation matrix makes."""
    on, off = (
        api.compute(dof=dof, road="low", grid=grid, t_end=100.0, delta=delta, saltation=s) for s in (True, False)
    )
    d1 = np.abs(on["lle"] - off["lle"])
    ds = np.abs(on["lsum"] - off["lsum"]) / np.abs(off["lsum"])
    return {
        "delta": delta, "max_dlle": float(np.nanmax(d1)), "median_dlle": float(np.nanmedian(d1)),
        "share_dlle_gt_1e-3": float(np.mean(d1 > 1e-3)), "max_dsum_rel": float(np.nanmax(ds)),
        "median_dsum_rel": float(np.nanmedian(ds)), "stable_on": on.meta["regions"], "stable_off": off.meta["regions"],
        "outcome_changed": int((on["outcome"] != off["outcome"]).sum()), "crossings": on.meta["switch_crossings"],
        "kernel_s": [on.meta["timings"]["kernel_s"], off.meta["timings"]["kernel_s"]],
    }  # fmt: skip


def cost_row(dof: int, method: str, delta: float) -> dict[str, Any]:
    """The smaller kernel time [s] of two runs of 3000 steps on a 41 x 26 grid."""
    from vlyap_taichi.lyapunov import LyapunovRun

    model = api.get_model(dof)
    mp = api.model_params(road="low", delta=delta, v_eps=0.5)
    vw = np.stack(np.meshgrid(np.linspace(-10, 10, 41), np.linspace(-1, 1, 26), indexing="ij"), -1).reshape(-1, 2)
    x0 = model.complete(vw, 30.0, mp)
    times = []
    for _ in range(2):
        run = LyapunovRun(model, x0, mp.vector(), dt=0.01, integrator=method)
        run.compile()
        run.advance(3000)
        times.append(run.kernel_seconds)
    return {"dof": dof, "method": method, "delta": delta, "kernel_s": min(times), "runs": times}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("converge", "effect", "cost"))
    ap.add_argument("--method", default="rk4-rho")
    ap.add_argument("--dof", type=int, default=3)
    ap.add_argument("--nvy", type=int, default=81)
    ap.add_argument("--nw", type=int, default=51)
    ap.add_argument("--delta", type=float, default=0.02)
    ap.add_argument("--deltas", default="0,0.01,0.02,0.05")
    ap.add_argument("--no-saltation", action="store_true")
    a = ap.parse_args()
    grid = Grid(nvy=a.nvy, nw=a.nw)
    if a.what == "converge":
        out: dict[str, Any] = converge_row(a.dof, grid, a.delta, not a.no_saltation)
    elif a.what == "cost":
        out = cost_row(a.dof, a.method, a.delta)
    else:
        rows = []
        for d in (float(x) for x in a.deltas.split(",")):
            rows.append(effect_row(a.dof, grid, d))
            print(json.dumps(rows[-1]), flush=True)
        out = {"dof": a.dof, "grid": [a.nvy, a.nw], "rows": rows}
    print("RESULT", json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
