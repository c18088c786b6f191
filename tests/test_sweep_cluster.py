"""Sweeps on a Dask cluster (a LocalCluster of two single-thread worker processes on 127.0.0.1,
started and stopped here): tasks sized from the cluster and spread over both workers, a worker
killed mid-sweep, the scheduler stopped mid-sweep, and the same bytes as in-process every time.

The faults are injected when a given number of cases is stored (an event of the sweep itself),
not after a sleep."""

import hashlib
import importlib.util
import json
import logging
import os
import signal
import time
from pathlib import Path

import pytest
from vlyap_taichi.cli.main import main

from vlyap_taichi import sweep as sw
from vlyap_taichi.grid import Grid
from vlyap_taichi.sweep import storage

distributed = pytest.importorskip("distributed")
#: the NetCDF copy is compared too where the [xarray] extra is installed
NETCDF = all(importlib.util.find_spec(m) for m in ("xarray", "netCDF4"))

#: 16 cases of the 2-DOF model; tasks of 4 cases take about a second on one worker thread, so a
#: fault injected after the first task is stored meets the others still running
ARGS = dict(dof=2, road="high", vx0="20,30", delta="0:0.03:8", grid=Grid(nvy=20, nw=20), t_end=20.0)
CLI = ["--dof", "2", "--vx0", "20,30", "--delta", "0:0.03:8", "--nvy", "20", "--nw", "20", "--t-end", "20"]
CLI += ["--no-figures", "--quiet"]


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def cluster():
    """Two single-thread worker processes; the last test stops its scheduler (the workers then give
    up reconnecting after the short connect timeout, so the cluster closes in seconds)."""
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as c:  # fmt: skip
            yield c


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    """The sweep computed in this process: the bytes every other path must give."""
    return sw.run_sweep(sw.make_spec(**ARGS), tmp_path_factory.mktemp("local") / "s", netcdf=NETCDF).path


def pids(out):
    """The worker process of each case, from the manifest's per-case records."""
    return [c["pid"] for c in json.loads((Path(out) / "manifest.json").read_text())["cases"]]


def test_cluster_sizes_tasks_and_uses_both_workers(cluster, in_process, tmp_path, capfd):
    out = tmp_path / "s"
    assert main(["sweep", *CLI, "--scheduler", cluster.scheduler_address, "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert "4 task(s) to 2 worker(s), 2 thread(s)" in err, err
    per_case = pids(out)
    assert len(set(per_case)) == 2 and os.getpid() not in per_case
    assert json.loads((out / "manifest.json").read_text())["runs"][-1]["scheduler"] == cluster.scheduler_address
    assert sha(out / "sweep.npz") == sha(in_process)
    # --chunk-cases still decides: one case per task
    one = sw.run_sweep(sw.make_spec(**ARGS), tmp_path / "one", chunk_cases=1, scheduler=cluster.scheduler_address)
    assert one.chunk_cases == {2: 1} and sha(one.path) == sha(in_process)


def test_worker_killed_mid_sweep_completes_with_the_same_bytes(cluster, in_process, tmp_path):
    logs = []
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        worker_pids = client.run(os.getpid)
        killed = []

        def kill_a_busy_worker(done, total):
            if done == 4 and not killed:  # the first task is stored; the others are out
                busy = [w for w, keys in client.processing().items() if keys]
                killed.append(busy[0])
                os.kill(worker_pids[busy[0]], signal.SIGKILL)

        res = sw.run_sweep(
            sw.make_spec(**ARGS), tmp_path / "s", scheduler=cluster.scheduler_address, progress=kill_a_busy_worker,
            log=logs.append,
        )  # fmt: skip
        # the tests after this one want two workers again: the dead one gone, its restart joined
        deadline = time.monotonic() + 60
        while killed[0] in (workers := client.scheduler_info(n_workers=-1)["workers"]) or len(workers) < 2:
            assert time.monotonic() < deadline, f"the cluster did not recover: {list(workers)}"
            time.sleep(0.1)
    assert killed and any(f"lost Dask worker {killed[0]}" in line for line in logs), logs
    assert res.computed == list(range(16))
    assert sha(res.path) == sha(in_process)


def test_run_on_the_cluster_equals_one_launch(cluster, tmp_path, capfd):
    """`vlyap run --scheduler`: the grid's points as tasks (4 per worker thread), the same result."""
    from test_run_chunks import members

    from vlyap_taichi import compute

    grid = Grid(nvy=64, nw=128)  # 8192 points: 4 tasks of 2048 (two per thread, at least 4096 points a task)
    lines = []
    remote = compute(dof=2, grid=grid, t_end=0.5, scheduler=cluster.scheduler_address, log=lines.append)
    assert "in 4 launches of <= 2,048 points" in lines[0] and "4 task(s) to 2 worker(s)" in lines[0], lines
    assert members(remote) == members(compute(dof=2, grid=grid, t_end=0.5))
    run = ["run", "--dof", "2", "--nvy", "64", "--nw", "128", "--t-end", "0.5", "--no-figure", "-q"]
    assert main([*run, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "r.npz")]) == 0
    assert "4 task(s) to 2 worker(s)" in capfd.readouterr().err


def test_scheduler_stopped_mid_sweep_one_line_then_local_resume(cluster, in_process, tmp_path, capfd, monkeypatch):
    """(The last test of the module: the cluster has no scheduler afterwards.)"""
    out = tmp_path / "s"
    real_store = storage.SweepDir.store

    def store_then_stop_scheduler(self, outputs):
        real_store(self, outputs)
        cluster.sync(cluster.scheduler.close)

    monkeypatch.setattr(storage.SweepDir, "store", store_then_stop_scheduler)
    capfd.readouterr()
    assert main(["sweep", *CLI, "--scheduler", cluster.scheduler_address, "--out", str(out)]) == 1
    err = [e for e in capfd.readouterr().err.splitlines() if e.strip() and not e.startswith("[Taichi]")]
    monkeypatch.setattr(storage.SweepDir, "store", real_store)
    assert err[1:] == [
        f"vlyap: error: lost the Dask scheduler at {cluster.scheduler_address} after 4 of 16 cases; "
        f"they are stored in {out}; rerun to resume"
    ], err
    assert err[0].startswith("vlyap sweep: 16 cases")  # the plan line
    assert len(list((out / "cases").glob("c*.npz"))) == 4 and not (out / "sweep.npz").exists()
    assert main(["sweep", *CLI, *(["--netcdf"] if NETCDF else []), "--out", str(out)]) == 0
    assert "(12 computed, 4 reused)" in capfd.readouterr().err
    assert sha(out / "sweep.npz") == sha(in_process)
    if NETCDF:  # xarray's NetCDF output holds no time stamps: the same bytes too (same library versions)
        assert sha(out / "sweep.nc") == sha(in_process.with_name("sweep.nc"))
