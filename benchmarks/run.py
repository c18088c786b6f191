"""Benchmarks of the Lyapunov kernels: compile times, run times, ratios, accuracy.

For each row (a DOF with the fixed-step RK4, or the 5-DOF robust method) on the paper grid it
measures, in one run:

* cold compile: a new process with an empty Taichi offline cache (a temporary directory);
* warm compile: a second new process that finds that cache filled;
* run time of ``vlyap_taichi.compute`` (kernel time, excluding compile) and point-steps/s;
* the same algorithm in plain NumPy (``tests/reference/lyapunov_numpy.py``, vectorised across
  points, one core) timed over ``--numpy-t-end`` and scaled to the horizon per point-step;
* with ``--baseline-rev REV``: the kernel of that git revision (e.g. the unoptimised one), run
  the same way, its time and the largest change of the exponents against it, with each point's
  conditioning measured by re-running the baseline with dt changed by one ulp;
* the **limit row** (2-/3-/5-DOF): the same algorithm in C with one vector of points per quantity
  (8 lanes with AVX-512, 4 with AVX2: ``-march=native``) and glibc's vector
  libm (``limit/limit.c``), compiled now with the system compiler (skipped with a note when there
  is none), on the same grid and threads, run with the fixed-step rows; every row is printed as
  a ratio to it (its DOF's limit on the same grid, else the 3-DOF one), and its exponents are
  compared with the fixed-step row's, over all points and (with ``--baseline-rev``) over the
  well-conditioned ones (the 5-DOF points are mostly ill-conditioned at T = 100 s: rounding
  differences grow there, so only the latter comparison is meaningful for it);
* the **straightforward Taichi kernel** (2-/3-DOF, ``limit/straight.py``: one point per thread,
  ``ti.atan2``/``ti.sin``/``ti.cos``), its time as a ratio to vlyap's.

Prints a table and writes JSON (``--json``). ``--smoke`` is a few-second run on a tiny grid.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import limit
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

CHILD = r"""
import json, sys, time
import numpy as np
from vlyap_taichi import backend
dof, method, threads, mode, out, nvy, nw, t_end, dt = sys.argv[1:10]
threads = None if threads == "all" else int(threads)
backend.init("cpu", threads)
import vlyap_taichi as vl
from vlyap_taichi.api import get_integrator, get_model, model_params, warm_up
from vlyap_taichi.grid import Grid
model = get_model(int(dof))
compile_s = warm_up(model, get_integrator(method), model_params("sedan", "high").vector()[None, :])
res = {"compile_s": compile_s}
if mode == "run":
    g = Grid(nvy=int(nvy), nw=int(nw))
    t0 = time.perf_counter()
    r = vl.compute(dof=int(dof), road="high", grid=g, t_end=float(t_end), dt=float(dt), method=method)
    res.update(kernel_s=r.meta["timings"]["kernel_s"], wall_s=time.perf_counter() - t0,
               rk4_steps=int(r["rk4_steps"].sum()), n_failed=int(r.meta["n_failed"]))
    np.save(out, r["spectrum"].reshape(-1, int(dof)))
print(json.dumps(res))
"""


def child(code_dir: Path, cache: Path, args: list[str], code: str = CHILD) -> dict:
    """Run ``code`` (CHILD) in a new process against the package in ``code_dir`` with the offline
    cache ``cache``; returns the JSON object it prints last."""
    env = dict(os.environ, PYTHONPATH=str(code_dir), TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    env.pop("TI_OFFLINE_CACHE", None)
    p = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, cwd=tempfile.gettempdir()
    )
    if p.returncode != 0:
        raise RuntimeError(f"benchmark child failed ({args}):\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def export_revision(rev: str, dest: Path) -> Path:
    """``git archive`` of ``rev`` unpacked into ``dest`` (its vlyap_taichi package is what runs)."""
    dest.mkdir(parents=True, exist_ok=True)
    arc = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arc, check=True)
    return dest


def numpy_time(dof: int, nvy: int, nw: int, t_end: float, dt: float) -> dict:
    """Time the NumPy twin of the algorithm on the grid over ``t_end``; returns point-steps/s."""
    from reference.lyapunov_numpy import lyapunov

    from vlyap_taichi.api import model_params
    from vlyap_taichi.grid import Grid, full_states

    mp = model_params("sedan", "high")
    x0 = full_states(Grid(nvy=nvy, nw=nw).points(), dof, 30.0, mp)
    steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    lyapunov(dof, x0, mp, t_end, dt)
    sec = time.perf_counter() - t0
    return {"seconds": sec, "t_end": t_end, "point_steps_per_s": len(x0) * steps / sec}


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from vlyap_taichi.engine.lanes import vector_doubles

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "vector_doubles": vector_doubles(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", default="2,3,5,5-rho", help="comma list of 2, 3, 5 (fixed RK4) and 5-rho (robust)")
    ap.add_argument("--threads", default="all", help="CPU threads for the kernels ('all' = every core)")
    ap.add_argument("--nvy", type=int, default=81)
    ap.add_argument("--nw", type=int, default=51)
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--numpy-t-end", type=float, default=10.0, help="horizon the NumPy twin is timed over [s]")
    ap.add_argument(
        "--rho-grid",
        default="9x6@10",
        help="NVYxNW@T_END for the robust 5-DOF row (its sub-steps make the paper grid take hours here); "
        "its time is also scaled to the paper grid and horizon per point-second",
    )
    ap.add_argument("--baseline-rev", default=None, help="git revision whose kernel is the ratio baseline")
    ap.add_argument("--no-limit", action="store_true", help="skip the C limit row")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run each row's kernel, its C limit and the straightforward kernel this many times, "
        "alternating; the minimum of each is reported (the baseline runs once)",
    )
    ap.add_argument("--no-straight", action="store_true", help="skip the straightforward Taichi kernel")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--smoke", action="store_true", help="tiny grid and horizon: a few seconds")
    ap.add_argument("--table", default=None, metavar="JSON", help="print the Markdown table of a results file and exit")
    a = ap.parse_args(argv)
    if a.table:
        print(markdown_table(json.loads(Path(a.table).read_text())))
        return 0
    if a.smoke:
        a.rows, a.nvy, a.nw, a.t_end, a.numpy_t_end, a.baseline_rev = "2", 4, 3, 0.2, 0.2, None
    rho_g, rho_t = a.rho_grid.split("@")
    rho_nvy, rho_nw = (int(v) for v in rho_g.split("x"))

    work = Path(tempfile.mkdtemp(prefix="vlyap-bench-"))
    base_dir = export_revision(a.baseline_rev, work / "baseline") if a.baseline_rev else None
    limit_exe, limit_note = (None, "limit row off (--no-limit)") if a.no_limit else limit.build_limit(work)
    print(f"limit: {limit_note}", flush=True)
    n_threads = (os.cpu_count() or 1) if a.threads == "all" else int(a.threads)
    rows = []
    limits: dict[tuple, float] = {}  # (dof, nvy, nw, t_end) -> C limit seconds
    for row in a.rows.split(","):
        dof = int(row.split("-")[0])
        method = "rk4-rho" if row.endswith("rho") else "rk4"
        nvy, nw, t_end = (rho_nvy, rho_nw, float(rho_t)) if method == "rk4-rho" else (a.nvy, a.nw, a.t_end)
        n_points = nvy * nw
        steps = int(round(t_end / a.dt))
        grid = [str(nvy), str(nw), repr(t_end), repr(a.dt)]
        cache = work / f"cache-{row}"
        cold = child(ROOT, cache, [str(dof), method, a.threads, "compile", "-", *grid])
        out = work / f"spec-{row}.npy"
        run = child(ROOT, cache, [str(dof), method, a.threads, "run", str(out), *grid])
        r = {
            "row": row,
            "dof": dof,
            "method": method,
            "points": n_points,
            "steps": steps,
            "compile_cold_s": cold["compile_s"],
            "compile_warm_s": run["compile_s"],
            "run_s": run["kernel_s"],
            "rk4_steps": run["rk4_steps"],
            "n_failed": run["n_failed"],
            "point_steps_per_s": n_points * steps / run["kernel_s"],
            "grid": [nvy, nw],
            "t_end": t_end,
        }
        full = a.nvy * a.nw * a.t_end / (n_points * t_end)
        if full != 1.0:
            r["run_s_scaled_to_paper_grid"] = run["kernel_s"] * full
        if method == "rk4":
            npy = numpy_time(dof, nvy, nw, min(a.numpy_t_end, t_end), a.dt)
            r["numpy"] = npy
            r["numpy_s_scaled"] = n_points * steps / npy["point_steps_per_s"]
            r["speedup_vs_numpy"] = r["numpy_s_scaled"] / r["run_s"]
        good = None
        if base_dir is not None:
            bcache = work / f"bcache-{row}"
            bout, bout2 = work / f"bspec-{row}.npy", work / f"bspec-ulp-{row}.npy"
            b = child(base_dir, bcache, [str(dof), method, a.threads, "run", str(bout), *grid])
            grid_ulp = grid[:3] + [repr(a.dt * (1 + 2.0**-52))]
            child(base_dir, bcache, [str(dof), method, a.threads, "run", str(bout2), *grid_ulp])
            s, s0, s1 = np.load(out), np.load(bout), np.load(bout2)
            diff = np.abs(s - s0).max(axis=1)
            sens = np.abs(s1 - s0).max(axis=1)
            good = sens <= 1e-12
            r["baseline"] = {
                "rev": a.baseline_rev,
                "run_s": b["kernel_s"],
                "compile_cold_s": b["compile_s"],
                "speedup": b["kernel_s"] / r["run_s"],
                "max_abs_change": float(np.nanmax(diff)),
                "points_changed_gt_1e-10": int(np.sum(diff > 1e-10)),
                "ill_conditioned_points": int(np.sum(~good)),
                "max_abs_change_well_conditioned": float(np.nanmax(diff[good], initial=0.0)),
                "nan_pattern_equal": bool(np.array_equal(np.isnan(s), np.isnan(s0))),
            }
        # the row's kernel, the C limit and the straightforward kernel, alternating, a.repeat times;
        # the minimum of each (the machine's load moves single runs by 10-30 %)
        runs, lim_runs, st_runs = [run["kernel_s"]], [], []
        for k in range(a.repeat):
            if k > 0:
                runs.append(child(ROOT, cache, [str(dof), method, a.threads, "run", str(out), *grid])["kernel_s"])
            if dof in (2, 3, 5) and method == "rk4" and limit_exe is not None:
                lim_runs.append(limit_row(limit_exe, dof, nvy, nw, t_end, a.dt, n_threads, np.load(out), good))
            if dof in (2, 3) and method == "rk4" and not a.no_straight:
                sout = work / f"straight-{row}.npy"
                st = limit.run_straight(dof, nvy, nw, t_end, a.dt, a.threads, sout, work / f"scache-{row}")
                st_runs.append(st)
        r["run_s"], r["run_s_all"] = min(runs), runs
        r["point_steps_per_s"] = n_points * steps / r["run_s"]
        if "baseline" in r:
            r["baseline"]["speedup"] = r["baseline"]["run_s"] / r["run_s"]
        if "numpy" in r:
            r["speedup_vs_numpy"] = r["numpy_s_scaled"] / r["run_s"]
        if lim_runs:
            r["limit"] = min(lim_runs, key=lambda x: x["run_s"])
            r["limit"]["run_s_all"] = [x["run_s"] for x in lim_runs]
            limits[(dof, nvy, nw, t_end)] = r["limit"]["run_s"]
        lim = limits.get((dof, nvy, nw, t_end)) or limits.get((3, nvy, nw, t_end))
        if lim:
            r["ratio_to_limit"] = r["run_s"] / lim
            r["limit_dof"] = dof if (dof, nvy, nw, t_end) in limits else 3
        if st_runs:
            sec = min(x["kernel_s"] for x in st_runs)
            r["straight"] = {
                "run_s": sec,
                "run_s_all": [x["kernel_s"] for x in st_runs],
                "compile_s": st_runs[0]["compile_s"],
                "speedup": sec / r["run_s"],
                "max_abs_change": limit.max_change(np.load(work / f"straight-{row}.npy"), np.load(out)),
            }
        rows.append(r)
        print(format_row(r), flush=True)
    doc = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": machine(),
        "settings": vars(a),
        "limit_build": limit_note,
        "rows": rows,
    }
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1))
    return 0


def limit_row(
    exe: Path, dof: int, nvy: int, nw: int, t_end: float, dt: float, threads: int, spec: np.ndarray, good
) -> dict:
    """Run the C limit on the row's grid; its time and the change of its exponents against vlyap's
    ``spec`` (all points, and the well-conditioned ones where ``good`` is known)."""
    from vlyap_taichi.api import model_params
    from vlyap_taichi.grid import Grid, full_states

    mp = model_params("sedan", "high")
    x0 = full_states(Grid(nvy=nvy, nw=nw).points(), dof, 30.0, mp)
    sec, lam = limit.run_limit(exe, dof, mp.vector(), x0, t_end, dt, threads)
    diff = np.abs(np.sort(lam, axis=1) - np.sort(spec, axis=1)).max(axis=1)
    res = {"run_s": sec, "threads": threads, "max_abs_change": float(np.nanmax(diff))}
    if good is not None:
        res["max_abs_change_well_conditioned"] = float(np.nanmax(diff[good], initial=0.0))
    return res


def markdown_table(doc: dict) -> str:
    """The results of one run as a Markdown table (README)."""
    st = doc["settings"]
    head = (
        "| row | points x T | compile cold / warm [s] | run [s] | M point-steps/s | NumPy [s] (ratio) "
        "| unoptimised [s] (ratio) | unoptimised cold compile [s] "
        "| max abs change of exponents [1/s]: all / well-conditioned (ill-conditioned points) "
        "| C limit [s] (row / limit) | straightforward [s] (straightforward / row) |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in doc["rows"]:
        b = r.get("baseline")
        run = f"{r['run_s']:.2f}"
        if "run_s_scaled_to_paper_grid" in r:
            run += f" (paper grid ~{r['run_s_scaled_to_paper_grid']:.0f})"
        npy = f"{r['numpy_s_scaled']:.1f} ({r['speedup_vs_numpy']:.1f}x)" if "numpy" in r else "-"
        base = f"{b['run_s']:.2f} ({b['speedup']:.2f}x)" if b else "-"
        bcold = f"{b['compile_cold_s']:.2f}" if b else "-"
        chg = (
            f"{b['max_abs_change']:.1e} / {b['max_abs_change_well_conditioned']:.1e} ({b['ill_conditioned_points']})"
            if b
            else "-"
        )
        lim = "-"
        if "ratio_to_limit" in r:
            own = r.get("limit", {}).get("run_s")
            lim = (f"{own:.2f} " if own else f"{r['limit_dof']}-DOF: ") + f"({r['ratio_to_limit']:.2f}x)"
        sk = f"{r['straight']['run_s']:.2f} ({r['straight']['speedup']:.2f}x)" if "straight" in r else "-"
        lines.append(
            f"| {r['row']} ({r['method']}) | {r['grid'][0]}x{r['grid'][1]} x {r['t_end']:g} s "
            f"| {r['compile_cold_s']:.2f} / {r['compile_warm_s']:.2f} | {run} | {r['point_steps_per_s'] / 1e6:.2f} "
            f"| {npy} | {base} | {bcold} | {chg} | {lim} | {sk} |"
        )
    lines.append("")
    lines.append(
        f"threads: {st['threads']}, dt = {st['dt']} s, baseline {st['baseline_rev']}, "
        f"NumPy timed over {st['numpy_t_end']} s; {doc['machine']['cpu']}, {doc['machine']['cores']} cores, "
        f"{doc['machine'].get('vector_doubles', '?')} doubles per vector register; "
        f"{doc['created']}"
    )
    if doc.get("limit_build"):
        lines.append(f"C limit: {doc['limit_build']}")
    return "\n".join(lines)


def format_row(r: dict) -> str:
    s = (
        f"{r['row']:>6}: compile cold {r['compile_cold_s']:5.2f} s, warm {r['compile_warm_s']:5.2f} s; "
        f"run {r['run_s']:7.2f} s ({r['point_steps_per_s'] / 1e6:6.2f} M point-steps/s)"
    )
    if "run_s_scaled_to_paper_grid" in r:
        s += (
            f" [{r['grid'][0]}x{r['grid'][1]}, T={r['t_end']:g} s; paper grid ~{r['run_s_scaled_to_paper_grid']:.0f} s]"
        )
    if "numpy" in r:
        s += f"; NumPy {r['numpy_s_scaled']:7.1f} s ({r['speedup_vs_numpy']:5.1f}x)"
    if "limit" in r:
        s += f"; C limit {r['limit']['run_s']:6.2f} s, max |d lambda| {r['limit']['max_abs_change']:.1e}"
        if "max_abs_change_well_conditioned" in r["limit"]:
            s += f" (well-conditioned {r['limit']['max_abs_change_well_conditioned']:.1e})"
    if "ratio_to_limit" in r:
        s += f"; {r['ratio_to_limit']:4.2f}x the {r['limit_dof']}-DOF limit"
    if "straight" in r:
        st = r["straight"]
        s += f"; straightforward {st['run_s']:6.2f} s ({st['speedup']:4.2f}x)"
    if "baseline" in r:
        b = r["baseline"]
        s += (
            f"; baseline {b['run_s']:6.2f} s ({b['speedup']:4.2f}x), max |d lambda| {b['max_abs_change']:.1e} "
            f"(well-conditioned {b['max_abs_change_well_conditioned']:.1e}, ill {b['ill_conditioned_points']})"
        )
    return s


if __name__ == "__main__":
    raise SystemExit(main())
