"""Chunks of cases on a Dask distributed cluster: how many cases one task carries, from the
cluster's size (:func:`cluster_chunk_cases`), and :func:`run_on_dask`, one task per chunk.
The connection, the workers' set-up and the faults are :mod:`vlyap_taichi.cluster`'s."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..cluster import ClusterInfo, connect, run_tasks, units_per_task
from .schedule import auto_chunk_cases
from .spec import SweepSpec

__all__ = ["cluster_chunk_cases", "connect", "run_on_dask"]

#: the memory taken for a worker without a memory limit (the backend's target then decides)
UNLIMITED = 1 << 62


def cluster_chunk_cases(n_todo: int, points_per_case: int, n: int, arch: str, info: ClusterInfo) -> int:
    """Cases per task for ``n_todo`` cases of one n-state model: as
    :func:`vlyap_taichi.cluster.units_per_task` spreads them, never more than one launch may hold
    in the smallest worker's memory (or the backend's target, :func:`.schedule.auto_chunk_cases`)."""
    k = units_per_task(n_todo, points_per_case, info, arch)
    return max(1, min(k, auto_chunk_cases(points_per_case, n, arch, memory=info.memory or UNLIMITED)))


def run_on_dask(
    client: Any,
    compute: Callable[..., list[Any]],
    spec: SweepSpec,
    chunks: list[list[int]],
    *,
    arch: str,
    threads: int | None,
    chunk_steps: int,
    info: ClusterInfo,
    stored: Callable[[list[Any]], None],
    log: Callable[[str], None] | None = None,
) -> None:
    """Send each chunk to the cluster as one task ``compute(spec, ids, None, None, chunk_steps)``
    (Taichi started by the worker); hand each result to ``stored`` as it comes back."""
    tasks = [(spec, ids, None, None, chunk_steps) for ids in chunks]
    run_tasks(client, compute, tasks, stored, arch=arch, threads=threads, info=info, log=log)
