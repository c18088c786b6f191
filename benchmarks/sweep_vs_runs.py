"""Time one `vlyap sweep` against the same cases as separate `vlyap run` calls, and check that
both give the same numbers bit for bit.

    python benchmarks/sweep_vs_runs.py                      # 9-case delta_f sweep, 3-DOF paper grid
    python benchmarks/sweep_vs_runs.py --delta 0:0.08:100 --arch cuda --no-runs   # the GPU study

Every command is printed before it runs; wall times are measured around the whole process
(start-up, Taichi initialisation and kernel loading included), as a user would see them.
"""

import argparse
import os
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vlyap_taichi import load
from vlyap_taichi.sweep import load_sweep, parse_values


def timed(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the child) of one command."""
    print("$", shlex.join(cmd), flush=True)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", default="3")
    ap.add_argument("--road", default="high")
    ap.add_argument("--vx0", default="30")
    ap.add_argument("--delta", default="0:0.08:9")
    ap.add_argument("--t-end", default="100")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--no-runs", action="store_true", help="time the sweep only")
    ap.add_argument("--dir", type=Path, default=None)
    a = ap.parse_args()
    work = a.dir or Path(tempfile.mkdtemp(prefix="vlyap-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    vlyap = str(Path(sys.executable).with_name("vlyap"))
    common = ["--dof", a.dof, "--road", a.road, "--vx0", a.vx0, "--t-end", a.t_end, "--arch", a.arch, "-q"]
    sweep_dir = work / "sweep"
    print(f"load average before: {os.getloadavg()[0]:.2f}", flush=True)
    t_sweep, c_sweep = timed([vlyap, "sweep", *common, "--delta", a.delta, "--no-figures", "--out", str(sweep_dir)])
    ds = load_sweep(sweep_dir)
    n = ds["lle"][0, 0, 0, 0].shape[0]
    print(f"sweep: {n} cases x {ds.meta['points_per_case']} points: wall {t_sweep:.1f} s, CPU {c_sweep:.1f} s")
    if a.no_runs:
        return
    t_runs = c_runs = 0.0
    for k, d in enumerate(parse_values(a.delta, "delta")):
        out = work / f"run-{k}.npz"
        w, c = timed([vlyap, "run", *common, "--delta", repr(d), "--no-figure", "--out", str(out)])
        t_runs, c_runs = t_runs + w, c_runs + c
        r = load(out)
        for key in ("spectrum", "lle", "final_state", "outcome"):  # one DOF and vx0: no padding, index 0
            assert np.array_equal(ds[key][0, 0, 0, 0, k], r[key], equal_nan=True), (d, key)
    print(f"{n} separate runs: wall {t_runs:.1f} s, CPU {c_runs:.1f} s; ratio runs/sweep: wall {t_runs / t_sweep:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print("sweep and runs agree bit for bit")


if __name__ == "__main__":
    main()
