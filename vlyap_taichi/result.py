"""The result object and its ``.npz`` schema (atomic write, validated read).

Schema (format "vlyap-result", version 1): per-point arrays with the grid shape (nvy, nw) or the
points shape (N,) leading -- ``spectrum (..., n)``, ``lle``, ``lsum``, ``status``,
``trace_mean``, ``x0 (..., n)``, ``final_state (..., n)``, diagnostics (``min_abs_vx``,
``min_step``, ``vx_sign_changes``, ``rk4_steps``, ``kink_landings``, ``switch_crossings``,
``rest_steps``, ``fail_step``),
intermediate spectra
``snapshot_t (k,)`` / ``snapshot_spectrum (k, ..., n)`` / ``snapshot_trace_mean (k, ...)``; grid
coordinates ``vy`` and ``w``; and ``meta``, a JSON string (model, parameters, integrator, dt,
t_end, renorm, log_base, v_eps, initial_frame, arch, version, timings, status codes).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

FORMAT = "vlyap-result"
FORMAT_VERSION = 1


class ResultError(ValueError):
    """A file is not a readable vlyap result (one-line message)."""


@dataclass
class Result:
    """Every array of a run plus its metadata; ``meta`` is JSON-serialisable."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def __contains__(self, key: str) -> bool:
        return key in self.arrays

    @property
    def is_grid(self) -> bool:
        return "vy" in self.arrays and "w" in self.arrays

    @property
    def failed(self) -> np.ndarray:
        """Boolean mask of failed points (of a refined run: among the points computed)."""
        failed = self.arrays["status"] != 0
        return failed & self.arrays["computed"] if "computed" in self.arrays else failed

    @property
    def n_failed(self) -> int:
        return int(self.failed.sum())

    def save(self, path: str | Path) -> Path:
        """Write atomically: a temporary file in the target directory, then rename."""
        return save(self, path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place (never a
    half-written file; the temporary is removed on any error or interrupt)."""
    atomic_write(path, lambda fh: fh.write(data))


def atomic_write(path: Path, write: Callable[[BinaryIO], Any]) -> None:
    """Let ``write(fh)`` fill a temporary file beside ``path``, then rename it into place (as
    :func:`atomic_write_bytes`, for content written piece by piece instead of held whole)."""
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def npz_bytes(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> bytes:
    """A compressed ``.npz`` (readable by ``np.load``) whose bytes depend only on the content:
    fixed member timestamps, members in the given order, ``meta`` first as a JSON string with
    sorted keys (so the order in which a code path built a dict does not show)."""
    buf = io.BytesIO()
    write_npz(buf, arrays, meta)
    return buf.getvalue()


def write_npz(fh: BinaryIO, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write the bytes of :func:`npz_bytes` to ``fh`` as they are made (each array is read in
    pieces and compressed on the way: nothing is held whole but the arrays themselves)."""
    members = {"meta": np.array(json.dumps(meta, default=json_default, sort_keys=True)), **arrays}
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in members.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(arr), allow_pickle=False)


def save(result: Result, path: str | Path) -> Path:
    """Write ``result`` as one ``.npz`` (atomic); returns the path written."""
    path = Path(path)
    meta = dict(result.meta)
    meta.setdefault("format", FORMAT)
    meta.setdefault("format_version", FORMAT_VERSION)
    atomic_write(path, lambda fh: write_npz(fh, result.arrays, meta))
    return path


def json_bytes(obj: Any, indent: int | None = 1) -> bytes:
    """``obj`` as UTF-8 JSON text ending in a newline, NumPy values through :func:`json_default` (the one
    encoder of every JSON file the package writes: manifests, summary.json), keys sorted."""
    return (json.dumps(obj, indent=indent, default=json_default, sort_keys=True) + "\n").encode()


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for NumPy scalars and arrays and paths (result metadata, summary.json)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def load(path: str | Path, *, format: str = FORMAT) -> Result:
    """Read a vlyap result; a missing file or any other ``.npz`` is refused with a clear message.

    ``format`` names the expected ``meta["format"]`` (sweeps use "vlyap-sweep")."""
    path = Path(path)
    if not path.is_file():
        raise ResultError(f"result file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        raise ResultError(f"{path}: not a vlyap result file (not a NumPy .npz archive)") from None
    if "meta" not in arrays:
        raise ResultError(f"{path}: not a vlyap result file (no 'meta' entry)")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except json.JSONDecodeError:
        raise ResultError(f"{path}: not a vlyap result file (unreadable metadata)") from None
    if not isinstance(meta, dict) or meta.get("format") != format:
        raise ResultError(
            f"{path}: not a vlyap result file (format is {meta.get('format')!r})"
            if isinstance(meta, dict)
            else f"{path}: not a vlyap result file"
        )
    if int(meta.get("format_version", 0)) > FORMAT_VERSION:
        raise ResultError(f"{path}: result format version {meta['format_version']} is newer than this vlyap")
    absent = set(meta.get("absent_arrays", ())) if meta.get("sum_only") else set()
    for key in ("spectrum", "lle", "lsum", "status"):
        if key not in arrays and key not in absent:
            raise ResultError(f"{path}: vlyap result lacks the '{key}' array")
    return Result(arrays, meta)
