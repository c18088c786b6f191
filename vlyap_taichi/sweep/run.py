"""Running a sweep: :func:`compute_cases` runs cases of one DOF in one chunked launch over
cases x points (in this process or on a Dask worker); :func:`run_sweep` computes the cases a
sweep directory lacks, chunk by chunk, stores each as it finishes and writes the dataset.

Threads are independent, so a case's numbers do not depend on which other cases shared its
launch: resumed, re-chunked and Dask runs give the same bits as one uninterrupted run.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import backend
from ..api import get_model
from ..cluster import ClusterInfo, SchedulerLost, session
from ..grid import full_states
from ..pipeline import run_cases
from ..refine import Refinement
from ..result import Result, atomic_write_bytes
from .cluster import cluster_chunk_cases, run_on_dask
from .dataset import assemble, dataset_bytes, write_netcdf
from .parse import SweepError
from .schedule import auto_chunk_cases, plan_chunks, plan_line
from .spec import SweepSpec
from .storage import CASES_DIR, DATASET, NETCDF, CaseOutput, SweepDir, utc_now


def compute_cases(
    spec: SweepSpec,
    case_ids: Sequence[int],
    arch: str | None = None,
    threads: int | None = None,
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
) -> list[CaseOutput]:
    """Run the cases ``case_ids`` (all of one DOF) in ONE chunked launch over cases x points.

    Initialises Taichi on first use in this process (a Dask worker does so once and keeps its
    compiled kernels); ``progress(t, t_end)`` is called after every launch of ``chunk_steps``.
    """
    cases = [spec.cases[i] for i in case_ids]
    dofs = {c.dof for c in cases}
    if len(dofs) != 1:
        raise ValueError(f"one launch runs one model; got DOFs {sorted(dofs)}")
    model = get_model(dofs.pop())
    mps = [spec.params(c) for c in cases]
    kw = dict(arch=arch, threads=threads, chunk_steps=chunk_steps, progress=progress)
    if spec.refine:
        return _refined_cases(spec, cases, mps, model, kw)
    pts = spec.grid.points()
    done = run_cases(
        model, [full_states(pts, model.n, c.vx0, mp) for c, mp in zip(cases, mps, strict=True)], mps, spec.run,
        **kw,
    )  # fmt: skip
    info = _info(len(cases), [done.info])
    out = []
    for c, flat in zip(cases, done.arrays, strict=True):
        arrays = {n: v.reshape(*spec.grid.shape, *v.shape[1:]) for n, v in flat.items()}
        out.append(CaseOutput(c.index, arrays, info))
    return out


def _info(n_cases: int, launches: list[dict[str, Any]]) -> dict[str, Any]:
    """A chunk's bookkeeping from its launches' ``info`` (one, or one per refinement level)."""
    info = {"arch": launches[0]["arch"], "host": platform.node(), "pid": os.getpid(), "chunk_cases": n_cases}
    info |= {"chunk_points": sum(i["points"] for i in launches), "compile_s": launches[0]["compile_s"]}
    return info | {k: sum(i[k] for i in launches) for k in ("kernel_s", "wall_s")}


def _refined_cases(
    spec: SweepSpec, cases: list[Any], mps: list[Any], model: Any, kw: dict[str, Any]
) -> list[CaseOutput]:
    """Each case refined on its own, the new points of all cases of one level in ONE launch."""
    refs = [Refinement(spec.grid, spec.refine) for _ in cases]
    launches: list[dict[str, Any]] = []
    while not refs[0].finished:
        pending = [r.pending() for r in refs]
        busy = [k for k, (flat, _) in enumerate(pending) if flat.size]
        got: dict[int, dict[str, Any]] = {}
        if busy:
            blocks = [full_states(pending[k][1], model.n, cases[k].vx0, mps[k]) for k in busy]
            done = run_cases(model, blocks, [mps[k] for k in busy], spec.run, **kw)
            launches.append(done.info)
            got = dict(zip(busy, done.arrays, strict=True))
        for k, r in enumerate(refs):
            r.take(got.get(k, {}))
    info = _info(len(cases), launches)
    pts = spec.case_grid.points()
    out = []
    for c, mp, r in zip(cases, mps, refs, strict=True):
        res = r.result()
        x0 = full_states(pts, model.n, c.vx0, mp).reshape(*res.grid.shape, -1)
        out.append(CaseOutput(c.index, res.arrays | {"x0": x0, "computed": res.computed}, info))
    return out


def _cases_per_chunk(
    spec: SweepSpec, todo: list[int], chunk_cases: int | None, arch: str, info: ClusterInfo | None
) -> dict[int, int]:
    """Cases per launch by DOF: ``chunk_cases`` when given; on a cluster, from its size
    (:func:`.cluster.cluster_chunk_cases`); in this process, from the memory and the backend."""
    out = {}
    for d in spec.dofs:
        n_d = sum(c.dof == d for c in spec.cases)
        n_todo = sum(spec.cases[i].dof == d for i in todo)
        n = get_model(d).n
        if chunk_cases is not None:
            k = chunk_cases
        elif info is not None:
            k = cluster_chunk_cases(max(n_todo, 1), spec.points_per_case, n, arch, info)
        else:
            k = auto_chunk_cases(spec.points_per_case, n, arch)
        out[d] = min(n_d, k)
    return out


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: the dataset and the bookkeeping around it."""

    dataset: Result
    path: Path
    computed: list[int]
    reused: list[int]
    chunk_cases: dict[int, int]
    wall_s: float
    kernel_s: float
    scheduler: str | None = None


def run_sweep(
    spec: SweepSpec,
    out: str | Path | SweepDir,
    *,
    arch: str | None = None,
    threads: int | None = None,
    chunk_cases: int | None = None,
    scheduler: str | None = None,
    netcdf: bool = False,
    restart: bool = False,
    chunk_steps: int = 500,
    progress: Callable[[float, int], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> SweepRun:
    """Compute every case of ``spec`` not yet finished in ``out`` and write the dataset.

    ``progress(cases_done, n_cases)`` is called while cases run (``cases_done`` is fractional
    within a chunk) and after each chunk is stored. Without ``scheduler`` everything runs in this
    process; with it, chunks go to the Dask cluster at that address (``dask.distributed``).
    ``restart`` discards a sweep already in ``out`` first (see :meth:`SweepDir.open`).
    """
    t0 = time.perf_counter()
    sd = out if isinstance(out, SweepDir) else SweepDir.open(out, spec, restart=restart)
    if chunk_cases is not None and chunk_cases < 1:
        raise SweepError(f"--chunk-cases must be >= 1, got {chunk_cases}")
    done = sd.done_cases()
    todo = [c.index for c in spec.cases if c.index not in set(done)]
    with contextlib.ExitStack() as stack:
        client, info = None, None
        if scheduler is not None and todo:  # connect before anything is written
            client, info = stack.enter_context(session(scheduler))
        sd.create()
        assert sd.manifest is not None
        for entry in sd.manifest["cases"]:  # the files are the truth (a kill may have beaten the manifest)
            entry["done"] = entry["index"] in set(done)
        if todo and scheduler is None:
            arch_name = backend.init(arch, threads) if arch is not None else backend.ensure()
        else:
            arch_name = arch or "cpu"
        chunks_by_dof = _cases_per_chunk(spec, todo, chunk_cases, arch_name, info)
        chunks = plan_chunks(spec, todo, chunks_by_dof)
        run_entry: dict[str, Any] = {
            "started": utc_now(),
            "computed": len(todo),
            "reused": len(done),
            "chunk_cases": {str(d): k for d, k in chunks_by_dof.items()},
            "points_per_launch": {str(d): k * spec.points_per_case for d, k in chunks_by_dof.items()},
            "scheduler": scheduler,
            "arch": arch_name,
        }
        if log is not None:
            log(plan_line(spec, done, todo, chunks_by_dof, scheduler, len(chunks), info))
        n_total = len(spec.cases)
        finished = len(done)
        kernel_s = 0.0

        def stored(outputs: list[CaseOutput]) -> None:
            nonlocal finished, kernel_s
            sd.store(outputs)
            finished += len(outputs)
            kernel_s += outputs[0].info["kernel_s"]
            if progress is not None:
                progress(float(finished), n_total)

        def within(k0: int, kn: int) -> Callable[[float, float], None] | None:
            if progress is None:
                return None
            return lambda t, t_end: progress(k0 + kn * t / t_end, n_total)

        if chunks and scheduler is None:
            for ids in chunks:
                stored(compute_cases(spec, ids, arch, threads, chunk_steps, within(finished, len(ids))))
        elif chunks:
            try:
                run_on_dask(
                    client, compute_cases, spec, chunks, arch=arch_name, threads=threads, chunk_steps=chunk_steps,
                    info=info, stored=stored, log=log,
                )  # fmt: skip
            except SchedulerLost:
                raise SchedulerLost(
                    f"lost the Dask scheduler at {scheduler} after {finished} of {n_total} cases; "
                    f"they are stored in {sd.path}; rerun to resume"
                ) from None
        run_entry["finished"] = utc_now()
        sd.manifest["runs"].append(run_entry)

        arrays = {i: sd.load_case(i) for i in range(n_total)}
        missing = [i for i, a in arrays.items() if a is None]
        if missing:  # pragma: no cover - a case file vanished or was replaced while we ran
            raise SweepError(f"{len(missing)} case file(s) in {sd.path / CASES_DIR} are missing or unreadable; rerun")
        arches = [sd.manifest["cases"][i].get("arch", arch_name) for i in range(n_total)]
        dataset = assemble(spec, arrays, arches)  # type: ignore[arg-type]
        data = dataset_bytes(dataset)
        atomic_write_bytes(sd.dataset_path, data)
        if netcdf:
            write_netcdf(dataset, sd.path / NETCDF)
        sd.manifest.update(complete=True, dataset=DATASET, dataset_sha256=hashlib.sha256(data).hexdigest())
        sd.write_manifest()
        return SweepRun(
            dataset, sd.dataset_path, todo, done, chunks_by_dof, time.perf_counter() - t0, kernel_s, scheduler
        )
