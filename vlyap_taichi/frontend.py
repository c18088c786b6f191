"""Taichi's Python front end without the per-node source excerpts: a cheaper warm compile.

Taichi 1.7.4 attaches to every statement it builds from a kernel's Python AST the message a
compile error would print: file, line and function, then the node's source lines with carets under
it, wrapped by :class:`textwrap.TextWrapper` (``ASTTransformerContext.get_pos_info``). The
product's kernels are large unrolled lane code (tens of thousands of nodes), so that formatting was
40 % of a warm compile (a kernel loaded from the offline cache still goes through the front end):
the 2- and 3-DOF fixed-step kernels 1.34 / 1.46-1.61 s with it, 0.72-0.97 / 0.84-1.25 s without
(benchmarks/README.md, "Warm compile"). :func:`short_debug_info` keeps the first line of that
message (file, line, function), so an error in a kernel still names where it is; the compiled code
and its cache key do not depend on it. ``VLYAP_TAICHI_DEBUG_INFO=full`` keeps Taichi's own. Applied
only to the pinned Taichi version, whose internals it replaces.

The same front end reads and tokenises a ``ti.func``'s source again at every call it inlines
(``_get_tree_and_ctx``: 189 calls in the 5-DOF fixed-step kernel, 0.08 s of its 1.1 s warm
compile). :func:`cached_sources` keeps what ``getsourcelines`` and ``getsourcefile`` returned for
each function's code object, so each is read once per process; the text Taichi parses is the same.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from typing import Any

import taichi as ti

#: the Taichi version whose ``get_pos_info`` this replaces
PATCHED_VERSION = (1, 7, 4)
_applied: dict[str, bool] = {}


def _position(self: Any, node: Any) -> str:
    """File, line and function of an AST node (the first line of Taichi's own message)."""
    return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'


def short_debug_info() -> bool:
    """Replace Taichi's per-node debug message by its first line; returns whether it is in effect
    (not for another Taichi version, nor with ``VLYAP_TAICHI_DEBUG_INFO=full``)."""
    if "on" in _applied:
        return _applied["on"]
    on = tuple(ti.__version__) == PATCHED_VERSION and os.environ.get("VLYAP_TAICHI_DEBUG_INFO", "") != "full"
    if on:
        from taichi.lang.ast import ast_transformer_utils

        ctx = getattr(ast_transformer_utils, "ASTTransformerContext", None)
        on = ctx is not None and callable(getattr(ctx, "get_pos_info", None))
        if on:
            ctx.get_pos_info = _position
    _applied["on"] = on
    return on


def _per_code_object(read: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """``read(obj)`` remembered per code object of ``obj`` (closures of one ``def`` share it;
    a reloaded module has new ones); objects without one are read each time."""
    seen: dict[Any, Any] = {}

    @functools.wraps(read)
    def cached(obj: Any) -> Any:
        code = getattr(obj, "__code__", None)
        if code is None:
            return read(obj)
        if code not in seen:
            seen[code] = read(obj)
        got = seen[code]
        return (list(got[0]), got[1]) if isinstance(got, tuple) else got

    cached.uncached = read  # type: ignore[attr-defined]
    return cached


def cached_sources() -> bool:
    """Read each ``ti.func``'s source once per process instead of at every inlined call; returns
    whether it is in effect (on the pinned Taichi version only)."""
    if "sources" in _applied:
        return _applied["sources"]
    on = tuple(ti.__version__) == PATCHED_VERSION
    if on:
        from taichi.lang import kernel_impl

        names = ("getsourcelines", "getsourcefile")
        on = all(callable(getattr(kernel_impl, n, None)) for n in names)
        if on:
            for n in names:
                if not hasattr(getattr(kernel_impl, n), "uncached"):
                    setattr(kernel_impl, n, _per_code_object(getattr(kernel_impl, n)))
    _applied["sources"] = on
    return on
