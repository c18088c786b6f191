"""Whole-spectrum accuracy of a method on the 5-DOF 21 x 13 sub-grid of the paper grid (T = 100 s):
every exponent against the tight rk4-rho reference (dt / 4 and zmax / 4, what ``vlyap converge``
calls the finer setting), relative to max(1, |lambda|).

    python benchmarks/spectrum_accuracy.py --roads high,low --method exp-midpoint,rk4-rho

The reference spectra are computed once and kept in ``benchmarks/results/spectra-5dof-21x13-ROAD-
rk4-rho-tight.npz`` (``--recompute`` redoes them); each method's spectra go beside them as
``...-ROAD-METHOD.npz``. Reported per method and road: the share of points with every exponent
within ``--tol``, the share with the sum within it, the largest error per exponent, failed points
and the kernel time.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import vlyap_taichi as vl
from vlyap_taichi import backend
from vlyap_taichi.api import refined_settings
from vlyap_taichi.grid import Grid

RESULTS = Path(__file__).parent / "results"
GRID = Grid(nvy=21, nw=13)


def spectra(road: str, method: str, t_end: float, path: Path, recompute: bool) -> dict[str, np.ndarray]:
    """The run's spectrum, sum, status and kernel time (from ``path`` unless ``recompute``)."""
    if path.exists() and not recompute:
        return dict(np.load(path))
    kw = refined_settings(0.01, "rk4-rho", 1) if method == "rk4-rho-tight" else {"method": method}
    r = vl.compute(dof=5, road=road, grid=GRID, t_end=t_end, **kw)
    out = {
        "spectrum": r["spectrum"],
        "lsum": r["lsum"],
        "status": r["status"],
        "kernel_s": np.array(r.meta["timings"]["kernel_s"]),
    }
    np.savez(path, **out)
    return out


def compare(run: dict[str, np.ndarray], ref: dict[str, np.ndarray], tol: float) -> dict:
    """Shares of points within ``tol`` (every exponent; the sum) and the largest error per exponent."""
    err = np.abs(run["spectrum"] - ref["spectrum"]) / np.maximum(1.0, np.abs(ref["spectrum"]))
    es = np.abs(run["lsum"] - ref["lsum"]) / np.maximum(1.0, np.abs(ref["lsum"]))
    return {
        "share_every_exponent": float(np.mean(np.all(err <= tol, axis=-1))),
        "share_sum": float(np.mean(es <= tol)),
        "max_err_per_exponent": np.nanmax(err.reshape(-1, err.shape[-1]), axis=0).tolist(),
        "n_failed": int((run["status"] != 0).sum()),
        "kernel_s": float(run["kernel_s"]),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--roads", default="high,low")
    ap.add_argument("--method", default="exp-midpoint", help="comma list of methods")
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--threads", default="all")
    ap.add_argument("--recompute", action="store_true", help="recompute the stored spectra too")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    backend.init("cpu", None if a.threads == "all" else int(a.threads))
    rows = []
    for road in a.roads.split(","):
        stem = f"spectra-5dof-{GRID.nvy}x{GRID.nw}-{road}"
        ref = spectra(road, "rk4-rho-tight", a.t_end, RESULTS / f"{stem}-rk4-rho-tight.npz", a.recompute)
        for method in a.method.split(","):
            t0 = time.perf_counter()
            run = spectra(road, method, a.t_end, RESULTS / f"{stem}-{method}.npz", True)
            row = {"road": road, "method": method, **compare(run, ref, a.tol), "wall_s": time.perf_counter() - t0}
            rows.append(row)
            share = 100 * row["share_every_exponent"]
            print(
                f"5-DOF {road:4s} {method}: every exponent within {a.tol:g} on {share:.1f} %, "
                f"sum on {100 * row['share_sum']:.1f} %, failed {row['n_failed']}, kernel {row['kernel_s']:.2f} s",
                flush=True,
            )
    if a.json:
        Path(a.json).write_text(json.dumps({"grid": [GRID.nvy, GRID.nw], "t_end": a.t_end, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
