"""How much memory a run may use and what it needs: :func:`available_memory` (the smallest of the
machine's available memory, the cgroup limit and the address-space limit), the bytes a point
takes during a launch (:func:`launch_bytes_per_point`) and in the result
(:func:`result_bytes_per_point`), and :func:`plan_points`, which splits a run's points into
launches that fit -- or refuses, in one line before any work, a run whose result cannot be held
(or, :func:`check_disk`, written).

Launches are independent (every point is its own thread), so a run split into several launches
gives the same numbers, bit for bit, as one launch of all its points.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
from dataclasses import dataclass
from pathlib import Path

#: share of the memory left beside the result arrays that one launch may use
MEMORY_SHARE = 0.25
#: share of the available memory the result arrays of a run may take (they are held until written)
RESULT_SHARE = 0.8
#: bytes per point allowed beyond the arrays counted in :func:`result_bytes_per_point`
RESULT_MARGIN = 32
GIB = 2**30


class MemoryLimitError(ValueError):
    """A run that cannot fit the memory or the disk (one line, before any work)."""


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None  # "max" (cgroup v2: no limit) is not a number


def _cgroup_dirs(root: Path, controller: str | None) -> list[Path]:
    """This process's cgroup directory under ``root`` and its ancestors (each may hold a limit);
    ``root`` itself where the cgroup's own path is not visible (a container's namespace)."""
    try:
        lines = Path("/proc/self/cgroup").read_text(encoding="ascii").splitlines()
    except OSError:
        return [root]
    dirs = [root]
    for line in lines:
        _, controllers, path = line.split(":", 2)
        if (controller is None and controllers == "") or (
            controller is not None and controller in controllers.split(",")
        ):
            parts = [p for p in path.split("/") if p]
            dirs += [root.joinpath(*parts[:k]) for k in range(1, len(parts) + 1)]
    return [d for d in dirs if d.is_dir()]


def cgroup_memory(base: Path = Path("/sys/fs/cgroup")) -> int | None:
    """Bytes this process's cgroup may still take (its limit less its usage, the tightest along
    its ancestors), cgroup v2 or v1 mounted at ``base``; None where no limit is set."""
    free = []
    for d in _cgroup_dirs(base, None):  # v2
        limit, used = _read_int(d / "memory.max"), _read_int(d / "memory.current")
        if limit is not None:
            free.append(limit - (used or 0))
    for d in _cgroup_dirs(base / "memory", "memory"):  # v1 (a huge number means no limit)
        limit, used = _read_int(d / "memory.limit_in_bytes"), _read_int(d / "memory.usage_in_bytes")
        if limit is not None and limit < 2**60:
            free.append(limit - (used or 0))
    return max(0, min(free)) if free else None


def address_space_left() -> int | None:
    """Bytes of address space left under ``ulimit -v`` (RLIMIT_AS, less what this process maps
    already); None when unlimited."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    mapped = 0
    try:
        for line in Path("/proc/self/status").read_text(encoding="ascii").splitlines():
            if line.startswith("VmSize:"):
                mapped = int(line.split()[1]) * 1024
    except OSError:
        pass
    return max(0, soft - mapped)


def machine_memory() -> int:
    """Bytes of memory available now (Linux MemAvailable, else total physical memory)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 8 * GIB


def available_memory() -> int:
    """Bytes this process can use now: the smallest of the machine's available memory, the
    cgroup's room (containers, batch schedulers) and the address space left (``ulimit -v``)."""
    return min(m for m in (machine_memory(), cgroup_memory(), address_space_left()) if m is not None)


def launch_bytes_per_point(n: int) -> int:
    """Device arrays of one thread (state, frame, logs, trace, status, diagnostics, case) plus the
    host copies made when a launch is read back, for an n-state model."""
    device = 8 * (n * n + 2 * n + 6) + 4 * 4
    host = 8 * (3 * n * n + 6 * n + 12)
    return device + host


def result_bytes_per_point(n: int, n_snapshots: int, sum_only: bool = False) -> int:
    """Bytes of a result's per-point arrays for an n-state model with ``n_snapshots`` snapshots
    (the final one included): spectrum, states and diagnostics, the finite-time fit, the snapshot
    spectra, plus :data:`RESULT_MARGIN`."""
    if sum_only:  # the snapshots' spectra (NaN) are held until the result drops them
        return 16 * n + 67 + (8 * n + 8) * n_snapshots + RESULT_MARGIN
    return 24 * n + 92 + (8 * n + 8) * n_snapshots + RESULT_MARGIN


@dataclass(frozen=True)
class PointPlan:
    """How a run's ``points`` go to the device: launches of at most ``chunk`` points; the bytes
    its result arrays take and the memory the plan was made for."""

    points: int
    chunk: int
    result_bytes: int
    memory: int

    @property
    def launches(self) -> int:
        return math.ceil(self.points / self.chunk) if self.points else 0

    def describe(self) -> str:
        return (
            f"{self.points:,} points in {self.launches} launches of <= {self.chunk:,} points "
            f"(result {self.result_bytes / GIB:.1f} GiB; {self.memory / GIB:.1f} GiB available)"
        )


def plan_points(
    points: int, n: int, n_snapshots: int, sum_only: bool = False, memory: int | None = None, most: int | None = None
) -> PointPlan:
    """Launches for ``points`` points of an n-state model in ``memory`` bytes (default: what is
    available now): one launch when it fits :data:`MEMORY_SHARE` of the memory the result leaves,
    else the most points that do (and at most ``most`` per launch, where given). A result that
    would take more than :data:`RESULT_SHARE` of the memory is refused (:class:`MemoryLimitError`)."""
    mem = available_memory() if memory is None else memory
    result = points * result_bytes_per_point(n, n_snapshots, sum_only)
    if result > RESULT_SHARE * mem:
        raise MemoryLimitError(
            f"the result of {points:,} points needs {result / GIB:.1f} GiB of memory; {mem / GIB:.1f} GiB is "
            f"available (the least of free memory, the cgroup limit and ulimit -v): use a coarser grid"
        )
    room = launch_points(mem - result, n, n_snapshots, sum_only)
    chunk = max(1, min(points, room, most or points))
    return PointPlan(points, chunk, result, mem)


def launch_points(memory: int, n: int, n_snapshots: int, sum_only: bool = False) -> int:
    """The most points one launch may take in :data:`MEMORY_SHARE` of ``memory`` bytes (its
    device arrays and host copies, and its share of the result while it is copied in), within
    the kernel's 32-bit indexing."""
    per = launch_bytes_per_point(n) + result_bytes_per_point(n, n_snapshots, sum_only)
    return min(int(memory * MEMORY_SHARE) // per, (2**31 - 1) // (n * n))


def check_disk(path: Path, nbytes: int) -> None:
    """Refuse (one line) writing a file of up to ``nbytes`` where the disk has less room."""
    directory = path.parent if str(path.parent) else Path(".")
    try:
        free = shutil.disk_usage(directory).free
    except OSError:
        return
    if nbytes > free:
        raise MemoryLimitError(
            f"the result file {path} may need up to {nbytes / GIB:.1f} GiB; the disk has {free / GIB:.1f} GiB free"
        )
