"""Work on a Dask distributed cluster, shared by ``vlyap sweep --scheduler`` (chunks of cases)
and ``vlyap run --scheduler`` (chunks of points).

:func:`connect` reaches the scheduler, :func:`cluster_info` asks it for its workers (threads,
memory, hosts) so that the caller can size its tasks, and :func:`run_tasks` sends the tasks and
hands each result back as it finishes. Faults are handled here:

* a worker that dies is logged (one line); Dask runs its tasks again on the others;
* a lost scheduler, or a broken connection to it, raises :class:`SchedulerLost` (the caller
  words the one-line error: what is stored, how to resume).

On a worker each task first starts Taichi (once per worker process, :func:`on_worker`) and
runs under a per-process lock: Taichi's runtime is one per process and not thread-safe, so a
worker with several Dask threads runs its tasks one after the other, each launch using the
worker's share of the machine's cores. ``dask.distributed`` is imported only here, and only
when a scheduler is given.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from .api import InputError


class ClusterError(RuntimeError):
    """The cluster failed under a running job (one line for people, exit code 1)."""


class SchedulerLost(ClusterError):
    """The connection to the scheduler broke while tasks were out."""


@dataclass(frozen=True)
class ClusterInfo:
    """What the scheduler says of its workers at the start: how many, their Dask threads in all,
    the smallest memory limit of one worker (None: unlimited) and the worker processes per host."""

    workers: int
    threads: int
    memory: int | None
    per_host: dict[str, int]

    def describe(self) -> str:
        return f"{self.workers} worker(s), {self.threads} thread(s)"


def connect(scheduler: str, what: str = "--scheduler") -> Any:
    """A ``dask.distributed.Client`` for the scheduler at ``scheduler`` (one-line error if not)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError(f"{what} needs Dask: pip install 'vlyap-taichi[cluster]'") from None
    try:
        return Client(scheduler, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


@contextlib.contextmanager
def quiet_dask() -> Iterator[None]:
    """Silence ``distributed``'s own log records in this process while a job runs: the faults it
    reports (a lost worker, a lost scheduler) are reported here in one line each instead."""
    with contextlib.suppress(ImportError):  # its import configures its loggers: first, then silence them
        import distributed  # noqa: F401
    names = ["distributed"] + [n for n in logging.Logger.manager.loggerDict if n.startswith("distributed.")]
    loggers = [logging.getLogger(n) for n in names]  # Dask's config gives some their own level
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@contextlib.contextmanager
def session(scheduler: str) -> Iterator[tuple[Any, ClusterInfo]]:
    """A client of the scheduler at ``scheduler`` and what it says of its workers, with
    ``distributed``'s log records silenced (:func:`quiet_dask`) until the client is closed; the
    close does not wait long for a scheduler that is gone."""
    with quiet_dask():
        client = connect(scheduler)
        try:
            yield client, cluster_info(client)
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=2)


def cluster_info(client: Any) -> ClusterInfo:
    """Ask the scheduler for its workers now."""
    workers = client.scheduler_info(n_workers=-1).get("workers", {})
    per_host: dict[str, int] = {}
    for w in workers.values():
        per_host[w.get("host", "")] = per_host.get(w.get("host", ""), 0) + 1
    limits = [int(w.get("memory_limit") or 0) for w in workers.values()]
    memory = min((m for m in limits if m > 0), default=None)
    threads = sum(int(w.get("nthreads", 1)) for w in workers.values())
    return ClusterInfo(len(workers), threads, memory, per_host)


#: points a task should carry at least, so that a launch keeps a worker's cores (or its GPU)
#: busy and the task's fixed costs (sending it, building the states, reading back) stay small --
#: never at the price of fewer than 2 tasks per worker thread
MIN_TASK_POINTS = {"cpu": 4096, "gpu": 262_144}


def units_per_task(units: int, unit_points: int, info: ClusterInfo, arch: str = "cpu") -> int:
    """How many of ``units`` work units (cases, or points: ``unit_points`` points each) one task
    carries: 4 tasks per worker thread, fewer (down to 2 per thread) where that keeps
    :data:`MIN_TASK_POINTS` points in a task (for ``arch``). More than one task per thread keeps every worker
    busy to the end although tasks cost unequally, and loses less to a lost worker. (At least one
    thread is assumed, for a cluster whose workers have not joined yet.)"""
    threads = max(1, info.threads)
    least = MIN_TASK_POINTS["cpu" if arch == "cpu" else "gpu"]
    spread = max(math.ceil(units / (4 * threads)), math.ceil(least / max(1, unit_points)))
    return max(1, min(spread, math.ceil(units / (2 * threads))))


_LOCK = threading.Lock()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def on_worker(fn: Callable[..., Any], arch: str, threads: int | None, per_host: dict[str, int], *args: Any) -> Any:
    """Run ``fn(*args)`` on a Dask worker: start Taichi in this process on first use (``arch``;
    ``threads`` or this worker's share of the host's cores, as many worker processes as the
    scheduler listed on this host sharing them), then call under the process's lock."""
    from vlyap_taichi import backend

    with _LOCK:
        if backend.initialised():
            backend.init(arch)  # the same arch is a no-op; another is refused (one line)
        else:
            if threads is None and arch == "cpu":
                from dask.distributed import get_worker

                host = get_worker().address.split("://")[-1].rsplit(":", 1)[0]
                threads = max(1, _cores() // max(1, per_host.get(host, 1)))
            backend.init(arch, threads)
        return fn(*args)


def run_tasks(
    client: Any,
    fn: Callable[..., Any],
    tasks: Sequence[tuple[Any, ...]],
    done: Callable[[Any], None],
    *,
    arch: str,
    threads: int | None,
    info: ClusterInfo,
    log: Callable[[str], None] | None = None,
) -> None:
    """Submit ``fn(*task)`` for every task (through :func:`on_worker`) and call ``done(result)``
    in this thread as each finishes, in the order they finish. A worker that dies is logged;
    Dask reruns its tasks elsewhere. Raises :class:`SchedulerLost` when the scheduler goes away,
    :class:`ClusterError` when a task keeps killing its workers; a task's own exception (bad
    input on the worker) is raised as it is."""
    from dask.distributed import as_completed
    from distributed.comm.core import CommClosedError
    from distributed.scheduler import KilledWorker
    from distributed.utils import CancelledError

    def lost_worker(event: tuple[float, dict[str, Any]]) -> None:
        msg = event[1]
        if msg.get("action") == "remove-worker" and not msg.get("expected") and log is not None:
            busy = len(msg.get("processing-tasks") or ())
            worker = msg.get("worker")
            what = f"its {busy} unfinished task(s) are rerun on the others" if busy else "it had no unfinished task"
            log(f"vlyap: lost Dask worker {worker}; {what}")

    client.subscribe_topic("all", lost_worker)
    try:
        with warnings.catch_warnings():  # a task's data goes with it, so that Dask can rerun it elsewhere
            warnings.filterwarnings("ignore", message="Sending large graph", category=UserWarning)
            futures = [client.submit(on_worker, fn, arch, threads, info.per_host, *t, pure=False) for t in tasks]
        for fut in as_completed(futures, loop=client.loop):
            try:
                result = fut.result()
            except (CancelledError, CommClosedError):
                raise SchedulerLost("lost the Dask scheduler") from None
            except (OSError, TimeoutError):
                if client.status == "running":
                    raise  # the task's own error
                raise SchedulerLost("lost the Dask scheduler") from None
            except KilledWorker as exc:
                raise ClusterError(f"a task killed every Dask worker that ran it ({exc})") from None
            fut.release()
            done(result)
    finally:
        with contextlib.suppress(Exception):
            client.unsubscribe_topic("all")
