"""How a sweep's cases are grouped into kernel launches: the cases per launch from the memory one
point needs and the memory available (:func:`auto_chunk_cases`, with :mod:`vlyap_taichi.memory`),
the chunks themselves (one DOF each, :func:`plan_chunks`) and the plan line printed before a run."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from ..api import get_model
from ..memory import MEMORY_SHARE, available_memory, launch_bytes_per_point
from .spec import SweepSpec

if TYPE_CHECKING:
    from ..cluster import ClusterInfo

#: points per launch aimed at: far more than the CPU needs to stay busy (smaller chunks lose
#: less work to an interruption); on a GPU as many as memory allows up to this
TARGET_POINTS = {"cpu": 65_536, "gpu": 4_194_304}
#: the memory a point takes in a launch (:func:`vlyap_taichi.memory.launch_bytes_per_point`)
bytes_per_point = launch_bytes_per_point


def auto_chunk_cases(points_per_case: int, n: int, arch: str = "cpu", memory: int | None = None) -> int:
    """Cases per launch: aim at :data:`TARGET_POINTS` points, never more than
    :data:`MEMORY_SHARE` of the available memory, and at least one case."""
    mem = available_memory() if memory is None else memory
    target = TARGET_POINTS["cpu" if arch == "cpu" else "gpu"]
    cap = min(target, int(mem * MEMORY_SHARE) // bytes_per_point(n), (2**31 - 1) // (n * n))
    return max(1, cap // points_per_case)


def plan_chunks(spec: SweepSpec, todo: Iterable[int], chunk_cases: int | dict[int, int]) -> list[list[int]]:
    """Group the case indices ``todo`` by DOF (one kernel per DOF), then split into chunks."""
    by_dof: dict[int, list[int]] = {}
    for i in todo:
        by_dof.setdefault(spec.cases[i].dof, []).append(i)
    chunks = []
    for dof, ids in by_dof.items():
        k = chunk_cases[dof] if isinstance(chunk_cases, dict) else chunk_cases
        chunks.extend(ids[j : j + k] for j in range(0, len(ids), k))
    return chunks


def plan_line(
    spec: SweepSpec,
    done: list[int],
    todo: list[int],
    chunks: dict[int, int],
    scheduler: str | None,
    n_tasks: int = 0,
    cluster: ClusterInfo | None = None,
) -> str:
    """The line printed before a sweep runs: cases, what is done, where, the launches and, on a
    cluster, how many tasks go to how many workers."""
    per = spec.points_per_case
    parts = []
    for d, k in chunks.items():
        n = get_model(d).n
        mib = k * per * bytes_per_point(n) / 2**20
        parts.append(f"{d}-DOF {k} case(s) = {k * per:,} points (~{mib:.1f} MiB) per launch")
    where = f"on Dask at {scheduler}" if scheduler else "in-process"
    if cluster is not None:
        where += f": {n_tasks} task(s) to {cluster.describe()}"
    resumed = f", {len(done)} already done (resuming)" if done else ""
    return (
        f"vlyap sweep: {len(spec.cases)} cases x {per:,} points{resumed}; computing {len(todo)} {where}; "
        f"chunks: {'; '.join(parts)}"
    )
