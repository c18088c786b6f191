"""Time the same `vlyap sweep` in one process (Taichi on every core) and on a local Dask cluster
of single-thread worker processes (one per core), and check that both write the same bytes.

    python benchmarks/sweep_cluster.py            # 16-case 2-DOF delta_f x vx0 sweep, 41 x 26, T 100 s
    python benchmarks/sweep_cluster.py --t-end 20 --workers 2

The cluster (scheduler and workers on 127.0.0.1) is started before the timings and closed after;
each sweep is timed as a whole `vlyap sweep` process, as a user would see it. The cluster is timed
twice: with fresh workers (each starts Taichi and loads the kernel: the first sweep a user sends)
and again with the same workers (kernels loaded: every later sweep). Tasks per worker come from
the manifest's per-case records.
"""

import argparse
import hashlib
import json
import logging
import os
import shlex
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path


def timed(cmd: list[str]) -> float:
    print("$", shlex.join(cmd), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tasks_per_worker(out: Path) -> dict[int, int]:
    """Tasks each worker process ran (cases by pid, divided by the cases per task)."""
    cases = json.loads((out / "manifest.json").read_text())["cases"]
    by_pid = Counter(c["pid"] for c in cases)
    per_task = {c["pid"]: c["chunk_cases"] for c in cases}
    return {pid: n // per_task[pid] for pid, n in sorted(by_pid.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", default="2")
    ap.add_argument("--vx0", default="20,30")
    ap.add_argument("--delta", default="0:0.07:8")
    ap.add_argument("--nvy", default="41")
    ap.add_argument("--nw", default="26")
    ap.add_argument("--t-end", default="100")
    ap.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    a = ap.parse_args()
    from distributed import LocalCluster

    work = Path(tempfile.mkdtemp(prefix="vlyap-cluster-bench-"))
    vlyap = str(Path(sys.executable).with_name("vlyap"))
    args = ["--dof", a.dof, "--vx0", a.vx0, "--delta", a.delta, "--nvy", a.nvy, "--nw", a.nw, "--t-end", a.t_end]
    args += ["--no-figures", "-q"]
    print(f"load average before: {os.getloadavg()[0]:.2f}", flush=True)
    t_local = timed([vlyap, "sweep", *args, "--out", str(work / "local")])
    with LocalCluster(
        n_workers=a.workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster:  # fmt: skip
        addr = ["--scheduler", cluster.scheduler_address]
        t_cold = timed([vlyap, "sweep", *args, *addr, "--out", str(work / "cold")])
        t_warm = timed([vlyap, "sweep", *args, *addr, "--out", str(work / "warm")])
    same = {sha(work / d / "sweep.npz") for d in ("local", "cold", "warm")}
    assert len(same) == 1, "the cluster's sweep.npz differs from the in-process one"
    print(f"in-process (Taichi on {len(os.sched_getaffinity(0))} cores): wall {t_local:.1f} s")
    print(f"cluster of {a.workers} single-thread workers, fresh: wall {t_cold:.1f} s (ratio {t_cold / t_local:.2f})")
    print(f"cluster, workers warm: wall {t_warm:.1f} s (ratio {t_warm / t_local:.2f})")
    print(f"tasks per worker: {list(tasks_per_worker(work / 'warm').values())}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print("all three sweep.npz files are byte-identical")


if __name__ == "__main__":
    main()
