"""Cold and warm compile times and run times of chosen kernels, this tree against a git revision.

    python benchmarks/compile_time.py --cases 5:exp-midpoint,3:rk4-rho,2:rk4-rho,3:rk4 \
        --baseline-rev REV [--grid 81x51@20] [--repeat 2] [--threads all] [--json FILE]

For each case (DOF:method) and each code version (this tree, and the package of ``REV`` unpacked
by ``git archive``), in child processes with an offline cache of their own:

* **cold**: the first compile of the case's kernel (``pipeline.warm_up``) with an empty cache,
* **warm**: the same in a new process on that cache (what every later run pays),
* **run**: the kernel time of the paper grid (``--grid``: 81 x 51 points, T = 20 s by default),
  and its exponents, compared bit for bit between the versions.

The versions alternate within each repetition (``--repeat``, minima reported), so a load change
on a shared machine falls on both. The cold compiles run one process at a time; Taichi compiles
on one thread.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from run import child as run_child
from run import export_revision

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
import numpy as np
from vlyap_taichi import backend
dof, method, threads, mode, out, nvy, nw, t_end = sys.argv[1:9]
backend.init("cpu", None if threads == "all" else int(threads))
import vlyap_taichi as vl
from vlyap_taichi.api import get_integrator, get_model, model_params
from vlyap_taichi.grid import Grid
from vlyap_taichi.pipeline import warm_up
model = get_model(int(dof))
res = {"compile_s": warm_up(model, get_integrator(method), model_params("sedan", "high").vector()[None, :])}
if mode == "run":
    r = vl.compute(dof=int(dof), road="high", grid=Grid(nvy=int(nvy), nw=int(nw)), t_end=float(t_end), method=method)
    res.update(kernel_s=r.meta["timings"]["kernel_s"], n_failed=int(r.meta["n_failed"]))
    np.save(out, r["spectrum"].reshape(-1, int(dof)))
print(json.dumps(res))
"""


def child(code_dir: Path, cache: Path, args: list[str]) -> dict:
    """This module's CHILD in a new process (:func:`run.child`)."""
    return run_child(code_dir, cache, args, CHILD)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="5:exp-midpoint,3:rk4-rho,2:rk4-rho,3:rk4", help="comma list of DOF:method")
    ap.add_argument("--baseline-rev", required=True, help="the git revision to compare with")
    ap.add_argument("--grid", default="81x51@20", help="NVYxNW@T_END of the timed run [s]")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions (minima reported)")
    ap.add_argument("--threads", default="all", help="CPU threads of the timed runs ('all' = every core)")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    g, t_end = a.grid.split("@")
    nvy, nw = g.split("x")
    with tempfile.TemporaryDirectory(prefix="vlyap-compile-") as tmp:
        work = Path(tmp)
        versions = {"this tree": ROOT, a.baseline_rev: export_revision(a.baseline_rev, work / "baseline")}
        rows = []
        for case in a.cases.split(","):
            dof, method = case.split(":")
            runs: dict[str, dict[str, list[float]]] = {v: {"cold": [], "warm": [], "run": []} for v in versions}
            spectra: dict[str, np.ndarray] = {}
            for k in range(a.repeat):
                for vi, (v, code) in enumerate(versions.items()):
                    cache = work / f"cache-{dof}-{method}-{vi}-{k}"
                    out = work / "spectrum.npy"
                    args = [dof, method, a.threads]
                    cold = child(code, cache, [*args, "compile", str(out), nvy, nw, t_end])
                    runs[v]["cold"].append(cold["compile_s"])
                    r = child(code, cache, [*args, "run", str(out), nvy, nw, t_end])
                    runs[v]["warm"].append(r["compile_s"])
                    runs[v]["run"].append(r["kernel_s"])
                    spectra[v] = np.load(out)
                    print(f"{case} {v}: cold {runs[v]['cold'][-1]:.1f} s, warm {r['compile_s']:.2f} s, "
                          f"run {r['kernel_s']:.2f} s", file=sys.stderr, flush=True)  # fmt: skip
            a_spec, b_spec = spectra["this tree"], spectra[a.baseline_rev]
            same = bool(np.array_equal(a_spec, b_spec, equal_nan=True))
            row = {"case": case, "bitwise_equal": same, "max_abs_change": float(np.nanmax(np.abs(a_spec - b_spec)))}
            for v in versions:
                row[v] = {key: min(vals) for key, vals in runs[v].items()} | {"all": runs[v]}
            rows.append(row)
    head = f"| case | cold compile [s]: {a.baseline_rev} -> this tree | warm [s] | run [s] (ratio) | same bits |"
    print(head + "\n|---|---|---|---|---|")
    for r in rows:
        b, t = r[a.baseline_rev], r["this tree"]
        print(
            f"| {r['case']} | {b['cold']:.1f} -> {t['cold']:.1f} ({b['cold'] / t['cold']:.1f}x) | "
            f"{b['warm']:.2f} -> {t['warm']:.2f} | {b['run']:.2f} -> {t['run']:.2f} ({t['run'] / b['run']:.3f}) | "
            f"{'yes' if r['bitwise_equal'] else 'no: max ' + format(r['max_abs_change'], '.1e')} |"
        )
    if a.json:
        cpuinfo = Path("/proc/cpuinfo").read_text().splitlines()
        doc = {
            "settings": vars(a) | {"json": str(a.json)},
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "cpu": next((ln.split(":", 1)[1].strip() for ln in cpuinfo if "model name" in ln), ""),
            "rows": rows,
        }
        a.json.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
