"""Runs split into launches that fit the memory: the same bytes as one launch, the memory the
estimate counts, the limits read (cgroup, ulimit -v) and the runs refused before any work."""

import io
import shutil
import subprocess
import sys
import zipfile

import pytest
from helpers import refused

from vlyap_taichi import compute, memory
from vlyap_taichi.api import get_model, n_snapshots
from vlyap_taichi.grid import Grid
from vlyap_taichi.result import npz_bytes

GRID = Grid(nvy=7, nw=5)


def members(result):
    """The result file's members: every array's bytes, and the metadata without what differs
    between two runs of the same settings (when the file was made, how long it took)."""
    meta = {k: v for k, v in result.meta.items() if k not in ("created", "timings")}
    with zipfile.ZipFile(io.BytesIO(npz_bytes(result.arrays, meta))) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


@pytest.mark.parametrize("dof, kw", [(2, {}), (3, {"sum_only": True}), (3, {"snapshot_times": (0.2,)})])
def test_run_in_several_launches_equals_one_launch(dof, kw):
    one = compute(dof=dof, grid=GRID, t_end=0.5, **kw)
    n = get_model(dof).n
    per = memory.result_bytes_per_point(
        n, n_snapshots(0.5, 0.01, kw.get("snapshot_times", ())), kw.get("sum_only", False)
    )
    lines = []
    # room for the result and for 8 points per launch: 35 points in 5 launches
    mem = GRID.nvy * GRID.nw * per + int(8 * (memory.launch_bytes_per_point(n) + per) / memory.MEMORY_SHARE) + 8
    split = compute(dof=dof, grid=GRID, t_end=0.5, memory=mem, log=lines.append, **kw)
    assert lines and " in 5 launches of <= 8 points" in lines[0], lines
    assert members(split) == members(one)


@pytest.mark.parametrize("dof, sum_only", [(2, False), (3, True), (5, False)])
def test_result_estimate_counts_every_array(dof, sum_only):
    r = compute(dof=dof, grid=Grid(nvy=3, nw=3), t_end=0.5, sum_only=sum_only)
    held = sum(v.nbytes for k, v in r.arrays.items() if k not in ("vy", "w", "snapshot_t")) / 9
    n, k = get_model(dof).n, len(r["snapshot_t"])
    assert k == n_snapshots(0.5, r.meta["dt"])
    est = memory.result_bytes_per_point(n, k, sum_only)
    absent = (8 * n + 8) * k if sum_only else 0  # a sum-only run holds NaN spectra until it drops them
    assert held <= est <= held + memory.RESULT_MARGIN + absent


def test_cgroup_limits_are_read(tmp_path):
    v2 = tmp_path / "v2"
    v2.mkdir()
    (v2 / "memory.max").write_text("1000000\n")
    (v2 / "memory.current").write_text("400000\n")
    assert memory.cgroup_memory(v2) == 600000
    (v2 / "memory.max").write_text("max\n")
    assert memory.cgroup_memory(v2) is None
    v1 = tmp_path / "v1" / "memory"
    v1.mkdir(parents=True)
    (v1 / "memory.limit_in_bytes").write_text("3000000\n")
    (v1 / "memory.usage_in_bytes").write_text("1000000\n")
    assert memory.cgroup_memory(tmp_path / "v1") == 2000000
    (v1 / "memory.limit_in_bytes").write_text(f"{2**63 - 4096}\n")  # v1's "no limit"
    assert memory.cgroup_memory(tmp_path / "v1") is None


def test_ulimit_v_bounds_the_available_memory():
    code = (
        "import resource; from vlyap_taichi import memory; "
        "resource.setrlimit(resource.RLIMIT_AS, (6 << 30, resource.getrlimit(resource.RLIMIT_AS)[1])); "
        "print(memory.address_space_left(), memory.available_memory())"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert p.returncode == 0, p.stderr
    left, avail = map(int, p.stdout.split())
    assert 0 < left < 6 << 30 and avail <= left


def test_cli_refuses_what_cannot_fit_before_any_work(tmp_path, capfd, monkeypatch):
    monkeypatch.setattr(memory, "available_memory", lambda: 1 << 30)
    line = refused(
        capfd,
        ["run", "--dof", "5", "--nvy", "7000", "--nw", "7000", "--out", str(tmp_path / "r.npz")],
        "of memory; 1.0 GiB is available",
    )
    assert "needs 22.1 GiB" in line and not list(tmp_path.iterdir())
    monkeypatch.setattr(memory, "available_memory", lambda: 1 << 40)
    monkeypatch.setattr(memory.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(1 << 40, 1 << 40, 1 << 20))
    refused(
        capfd,
        ["run", "--dof", "2", "--nvy", "300", "--nw", "300", "--out", str(tmp_path / "r.npz")],
        "may need up to 0.0 GiB; the disk has 0.0 GiB free",
    )
