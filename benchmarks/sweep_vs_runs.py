"""Time one `vlyap sweep` against the same cases as separate `vlyap run` calls, and check that
both give the same numbers bit for bit.

    python benchmarks/sweep_vs_runs.py                      # 9-case delta_f sweep, 3-DOF paper grid
    python benchmarks/sweep_vs_runs.py --delta 0:0.08:100 --arch cuda --no-runs   # the GPU study

Every command is printed before it runs; wall times are measured around the whole process
(start-up, Taichi initialisation and kernel loading included), as a user would see them.
"""

import argparse
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vlyap_taichi import load
from vlyap_taichi.sweep import load_sweep, parse_values


def timed(cmd: list[str]) -> float:
    print("$", shlex.join(cmd), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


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
    vlyap = str(Path(sys.executable).with_name("vlyap"))
    common = ["--dof", a.dof, "--road", a.road, "--vx0", a.vx0, "--t-end", a.t_end, "--arch", a.arch, "-q"]
    sweep_dir = work / "sweep"
    t_sweep = timed([vlyap, "sweep", *common, "--delta", a.delta, "--no-figures", "--out", str(sweep_dir)])
    ds = load_sweep(sweep_dir)
    n = ds["lle"][0, 0, 0, 0].shape[0]
    print(f"sweep: {n} cases x {ds.meta['points_per_case']} points in {t_sweep:.1f} s", flush=True)
    if a.no_runs:
        return
    t_runs = 0.0
    for k, d in enumerate(parse_values(a.delta, "delta")):
        out = work / f"run-{k}.npz"
        t_runs += timed([vlyap, "run", *common, "--delta", repr(d), "--out", str(out)])
        r = load(out)
        for key in ("spectrum", "lle", "final_state", "outcome"):  # one DOF and vx0: no padding, index 0
            assert np.array_equal(ds[key][0, 0, 0, 0, k], r[key], equal_nan=True), (d, key)
    print(f"{n} separate runs: {t_runs:.1f} s; sweep: {t_sweep:.1f} s; ratio {t_runs / t_sweep:.2f}")
    print("sweep and runs agree bit for bit")


if __name__ == "__main__":
    main()
