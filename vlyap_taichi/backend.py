"""One ``ti.init`` per process, with float64 and the offline cache; records the backend used."""

from __future__ import annotations

import contextlib
import os
import sys

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
os.environ.setdefault("TI_LOG_LEVEL", "warn")

import taichi as ti  # noqa: E402

from .engine.lanes import vector_doubles  # noqa: E402
from .frontend import cached_sources, short_debug_info  # noqa: E402

ARCHS = ("cpu", "cuda", "vulkan", "auto")
_state: dict[str, object] = {}


class BackendError(RuntimeError):
    """Taichi could not be initialised as asked (or was already initialised differently)."""


#: the ``ti.init`` options of every vlyap process (besides arch and threads).
#: advanced_optimization=False: Taichi's own IR optimiser is superlinear in kernel size and
#: took most of the compile time of the multi-lane kernels (2-DOF, 8 lanes: 10 s -> 2.3 s
#: cold), while LLVM's -O3 that runs after it gives the same machine code speed.
#: fast_math=False: with it Taichi marks the CPU arithmetic ``reassoc ninf nsz`` and lets LLVM
#: fuse multiplies and adds (FMA); the 2-DOF kernel ran up to 2x faster, but a point's exponents
#: then depended on the launch it ran in (six bitwise launch-grouping tests failed), while vlyap's
#: results must not depend on how points are grouped (benchmarks/README.md).
#: ``make_cpu_multithreading_loop`` off: Taichi's CPU pass of that name cuts a parallel loop into
#: one contiguous block per thread of at least 512 iterations, so a paper grid of 517 threads of 8
#: lanes ran on one core and sub-stepping points sorted by cost left one core with the costly half;
#: without it the loop's iterations are handed out one by one (``block_dim=1``) to the pool.
INIT_OPTIONS: dict[str, object] = dict(
    default_fp=ti.f64,
    default_ip=ti.i32,
    fast_math=False,
    offline_cache=True,
    advanced_optimization=False,
    make_cpu_multithreading_loop=False,
)


def init(arch: str = "cpu", threads: int | None = None) -> str:
    """Initialise Taichi once (:data:`INIT_OPTIONS`: float64, fast_math off, offline cache on,
    Taichi IR optimiser off, loop iterations handed out one by one on the CPU); return the arch in
    use.

    Later calls with the same request are no-ops; a different request after initialisation is
    refused, since Taichi cannot be re-initialised without discarding compiled kernels.
    """
    if arch not in ARCHS:
        raise BackendError(f"unknown arch '{arch}'; choose one of: {', '.join(ARCHS)}")
    req = (arch, threads)
    if "arch" in _state:
        if _state["request"] != req and not (arch == "auto" or _state["request"][0] == arch and threads is None):
            raise BackendError(
                f"Taichi is already initialised with {_state['request']}, cannot switch to {req} in this process"
            )
        return str(_state["arch"])
    kwargs: dict[str, object] = dict(INIT_OPTIONS)
    if threads is not None:
        if threads < 1:
            raise BackendError(f"threads must be >= 1, got {threads}")
        kwargs["cpu_max_num_threads"] = threads
    short_debug_info()  # a cheaper front end (:mod:`vlyap_taichi.frontend`)
    cached_sources()
    target = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "auto": ti.gpu}[arch]
    with contextlib.redirect_stdout(sys.stderr):  # ti.init prints a banner to stdout
        ti.init(arch=target, **kwargs)
    used = ti.lang.impl.current_cfg().arch
    name = {ti.x64: "cpu", ti.arm64: "cpu", ti.cuda: "cuda", ti.vulkan: "vulkan"}.get(used, str(used))
    _state.update(arch=name, request=req, threads=threads)
    return name


def current() -> dict[str, object]:
    """{'arch': 'cpu'|'cuda'|..., 'requested': ..., 'threads': ...} of the initialised backend."""
    if "arch" not in _state:
        raise BackendError("Taichi is not initialised; call vlyap_taichi.backend.init() first")
    return {
        "arch": _state["arch"],
        "requested": _state["request"][0],
        "threads": _state["threads"],
        "taichi": ".".join(map(str, ti.__version__)),
        "cpu_vector_doubles": vector_doubles(),
    }


def initialised() -> bool:
    """Whether Taichi has been initialised in this process (by :func:`init`)."""
    return "arch" in _state


def ensure() -> str:
    """Initialise with the defaults if nobody has yet; return the arch in use."""
    return str(_state["arch"]) if "arch" in _state else init()
