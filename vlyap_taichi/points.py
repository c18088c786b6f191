"""A run's points in launches that fit the memory: :func:`run_points` runs the points of one case
in chunks of :class:`vlyap_taichi.memory.PointPlan` (in this process, or as tasks on a Dask
cluster) and places each chunk's per-point arrays and snapshots into arrays allocated once for
all points, so no per-point array is held twice.

Every point is its own thread, so the numbers do not depend on the chunks: a run in several
launches equals one launch of all its points bit for bit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .cluster import ClusterInfo, run_tasks, units_per_task
from .lyapunov import Snapshot
from .memory import PointPlan, launch_points
from .params import ModelParams
from .pipeline import CasesRun, run_cases
from .settings import Settings


@dataclass
class PointsRun:
    """The per-point arrays of all points (flat, (N, ...)), the snapshots keyed by time (the
    final one included; their arrays are views of ``stacked``), the snapshot arrays stacked over
    the times as a result keeps them (``snapshot_spectrum`` (k, N, n), ``snapshot_trace_mean``
    (k, N)), and ``info`` summed over the launches (``launches`` their number)."""

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    snapshots: dict[float, Snapshot] = field(default_factory=dict)
    stacked: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def as_cases_run(self) -> CasesRun:
        return CasesRun([self.arrays], [self.snapshots], self.info)

    def take(self, start: int, total: int, part: CasesRun) -> None:
        """Place the chunk ``part`` (one case) computed for the points from ``start`` on."""
        flat, snaps = part.arrays[0], part.snapshots[0]
        if not self.arrays:
            self.arrays = {k: np.empty((total, *v.shape[1:]), v.dtype) for k, v in flat.items()}
            times = sorted(snaps)
            sn = snaps[times[0]]
            self.stacked = {
                "snapshot_spectrum": np.empty((len(times), total, *sn.spectrum.shape[1:]), sn.spectrum.dtype),
                "snapshot_trace_mean": np.empty((len(times), total), sn.trace_mean.dtype),
            }
            status = np.empty((len(times), total), sn.status.dtype)
            self.snapshots = {
                t: Snapshot(t, self.stacked["snapshot_spectrum"][i], self.stacked["snapshot_trace_mean"][i], status[i])
                for i, t in enumerate(times)
            }
            self.info = dict(part.info, points=0, kernel_s=0.0, wall_s=0.0, launches=0)
        end = start + len(next(iter(flat.values())))
        for k, v in flat.items():
            self.arrays[k][start:end] = v
        for t, sn in snaps.items():
            mine = self.snapshots[t]
            mine.spectrum[start:end], mine.trace_mean[start:end], mine.status[start:end] = (
                sn.spectrum, sn.trace_mean, sn.status,
            )  # fmt: skip
        for k in ("points", "kernel_s", "wall_s"):
            self.info[k] += part.info[k]
        self.info["launches"] += 1


def _chunk(
    dof: int, x0: np.ndarray, mp: ModelParams, settings: Settings, chunk_steps: int, start: int
) -> tuple[int, CasesRun]:
    """One chunk's launch (in this process or on a worker): its first point's index and its run."""
    from .api import get_model

    return start, run_cases(get_model(dof), [x0], [mp], settings, chunk_steps=chunk_steps)


def run_points(
    dof: int,
    x0: np.ndarray,
    mp: ModelParams,
    settings: Settings,
    plan: PointPlan,
    *,
    arch: str | None = None,
    threads: int | None = None,
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
    cluster: tuple[Any, Any] | None = None,
    log: Callable[[str], None] | None = None,
) -> PointsRun:
    """Run the initial states ``x0`` (N, n) of one case in launches of ``plan.chunk`` points;
    ``cluster`` = (client, :class:`vlyap_taichi.cluster.ClusterInfo`) sends them to Dask workers.
    ``progress(t, t_end)`` reports the share of all launches done as time along the horizon."""
    from .api import get_model

    total = x0.shape[0]
    starts = list(range(0, total, plan.chunk)) or [0]
    out = PointsRun()
    t_end = settings.t_end
    if cluster is None:
        for k, s in enumerate(starts):
            part = run_cases(
                get_model(dof), [x0[s : s + plan.chunk]], [mp], settings, arch=arch, threads=threads,
                chunk_steps=chunk_steps, progress=_within(progress, k, len(starts), t_end),
            )  # fmt: skip
            out.take(s, total, part)
        return out
    client, info = cluster
    tasks = [(dof, x0[s : s + plan.chunk], mp, settings, chunk_steps, s) for s in starts]

    def done(result: tuple[int, CasesRun]) -> None:
        out.take(result[0], total, result[1])
        if progress is not None:
            progress(t_end * out.info["launches"] / len(starts), t_end)

    run_tasks(client, _chunk, tasks, done, arch=arch or "cpu", threads=threads, info=info, log=log)
    return out


def _within(
    progress: Callable[[float, float], None] | None, k: int, n: int, t_end: float
) -> Callable[[float, float], None] | None:
    """Launch k of n's progress as a share of the whole run's."""
    if progress is None or n == 1:
        return progress
    return lambda t, _end: progress(t_end * (k + t / t_end) / n, t_end)


def cluster_plan(
    plan: PointPlan, info: ClusterInfo, n: int, n_snapshots: int, sum_only: bool, arch: str = "cpu"
) -> PointPlan:
    """``plan`` (the result held here) with its launches sized for the cluster
    (:func:`vlyap_taichi.cluster.units_per_task`), never more points than a launch may take in
    the smallest worker's memory."""
    room = launch_points(info.memory, n, n_snapshots, sum_only) if info.memory else plan.points
    chunk = min(units_per_task(plan.points, 1, info, arch), room, plan.points)
    return dataclasses.replace(plan, chunk=max(1, chunk))
