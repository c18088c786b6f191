"""The shortened debug information of Taichi's front end: in effect on the pinned Taichi, and an
error in a kernel still names its file, line and function."""

import functools
import inspect

import pytest
import taichi as ti
from taichi.lang.ast import ast_transformer_utils

from vlyap_taichi import frontend


def test_in_effect_on_the_pinned_taichi():
    assert tuple(ti.__version__) == frontend.PATCHED_VERSION
    assert frontend.short_debug_info() is True
    assert ast_transformer_utils.ASTTransformerContext.get_pos_info is frontend._position


def test_a_kernel_error_still_names_file_line_and_function():
    @ti.kernel
    def broken_kernel(x: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            x[i] = not_a_name_anywhere  # noqa: F821

    with pytest.raises(ti.TaichiNameError) as err:
        broken_kernel(ti.ndarray(ti.f64, (2,)))
    msg = str(err.value)
    assert 'Name "not_a_name_anywhere" is not defined' in msg
    assert __file__ in msg and "in broken_kernel" in msg
    # the line of the offending statement, not only the kernel's
    src, start = inspect.getsourcelines(test_a_kernel_error_still_names_file_line_and_function)
    bad = start + next(i for i, text in enumerate(src) if "= not_a_name_anywhere" in text)
    assert f"line {bad}," in msg


def test_full_debug_info_on_request(monkeypatch):
    monkeypatch.setenv("VLYAP_TAICHI_DEBUG_INFO", "full")
    monkeypatch.setattr(frontend, "_applied", {})
    assert frontend.short_debug_info() is False


def _make_closure(k):
    def closure(x):
        return x + k

    return closure


def test_sources_are_read_once_per_code_object():
    from taichi.lang import kernel_impl

    assert frontend.cached_sources() is True
    assert hasattr(kernel_impl.getsourcelines, "uncached") and hasattr(kernel_impl.getsourcefile, "uncached")
    # the text Taichi parses is what inspect reads
    assert kernel_impl.getsourcelines(_make_closure) == inspect.getsourcelines(_make_closure)
    reads = []

    def reader(obj):
        reads.append(obj)
        return inspect.getsourcelines(obj)

    cached = frontend._per_code_object(reader)
    a, b = _make_closure(1), _make_closure(2)  # one def: one code object
    first = cached(a)
    first[0].append("changed by a caller")
    assert cached(b) == inspect.getsourcelines(a) and len(reads) == 1
    no_code = functools.partial(_make_closure, 3)  # no __code__: read every time
    with pytest.raises(TypeError):
        cached(no_code)
    assert len(reads) == 2
