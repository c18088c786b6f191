"""What every command shares besides its options: one-line errors, stderr logging, output and backend checks."""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, NoReturn, TextIO

EXIT_USAGE = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


class CLIError(Exception):
    """A problem with the user's input: one line on stderr, exit code 2."""


def fail(message: str) -> NoReturn:
    raise CLIError(message)


def log(message: str) -> None:
    """Everything human-facing goes to stderr; stdout is kept for results."""
    print(message, file=sys.stderr, flush=True)


def known_errors() -> tuple[type[BaseException], ...]:
    """The library's input errors (and CLIError): reported as one line with exit code 2, no traceback."""
    from vlyap_taichi.api import InputError
    from vlyap_taichi.backend import BackendError
    from vlyap_taichi.grid import GridError
    from vlyap_taichi.memory import MemoryLimitError
    from vlyap_taichi.params import ParameterError
    from vlyap_taichi.plotting import PlotError
    from vlyap_taichi.result import ResultError
    from vlyap_taichi.study import StudyError

    return (
        InputError,
        GridError,
        ParameterError,
        ResultError,
        BackendError,
        PlotError,
        StudyError,
        MemoryLimitError,
        CLIError,
    )


def failures() -> tuple[type[BaseException], ...]:
    """Failures of the machinery under a valid job (a Dask scheduler lost): one line, exit code 1."""
    from vlyap_taichi.cluster import ClusterError

    return (ClusterError,)


def require(module: str, what: str) -> None:
    """Refuse (one line) an option whose optional package is not installed."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        extra = {"xarray": "xarray", "distributed": "cluster"}.get(module, module)
        fail(f"{what} needs the '{module}' package: pip install 'vlyap-taichi[{extra}]'")


def check_writable(path: Path) -> None:
    """Refuse early (before a long run) an output whose directory cannot be written."""
    directory = path.parent if str(path.parent) else Path(".")
    if directory.exists() and not directory.is_dir():
        fail(f"output directory is not a directory: {directory}")
    if not directory.is_dir():
        fail(f"output directory does not exist: {directory}")
    if path.is_dir():
        fail(f"output path is a directory: {path}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".vlyap-write-test-", dir=directory)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        fail(f"cannot write to output directory {directory}: {exc.strerror}")


def npz_path(out: Path | None, default: str) -> Path:
    """The result path, with a .npz suffix."""
    p = out if out is not None else Path(default)
    if p.suffix != ".npz":
        p = p.with_suffix(p.suffix + ".npz") if p.suffix else p.with_suffix(".npz")
    return p


def check_range_option(value: float | None, option: str) -> float | None:
    if value is not None and not math.isfinite(value):
        fail(f"{option} must be a finite number, got {value}")
    return value


class ProgressBar:
    """A ``rich.progress`` bar on stderr (or ``console``'s stream) fed by ``bar(done, total)``; ``close()``
    ends it early (an interrupted run), leaving the terminal's cursor as it was."""

    def __init__(self, label: str, unit: str, console: Any) -> None:
        from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeRemainingColumn

        self._progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:.2f}/{task.total:g} " + unit),
            TaskProgressColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            auto_refresh=False,
        )
        self._label = label
        self._task: Any = None

    def __call__(self, done: float, total: float) -> None:
        if self._task is None:
            self._task = self._progress.add_task(self._label, total=total, completed=min(done, total))
            self._progress.start()
        self._progress.update(self._task, completed=min(done, total), total=total)
        self._progress.refresh()
        if done >= total:
            self.close()

    def close(self) -> None:
        if self._task is not None:
            self._progress.stop()


def progress_printer(quiet: bool, label: str, stream: TextIO | None = None, unit: str = "s") -> ProgressBar | None:
    """A progress bar (done / total ``unit``, percentage, ETA) on ``stream`` (default stderr), or None
    when ``quiet`` or when the stream is not a terminal (stdout stays for results)."""
    from rich.console import Console

    out = stream if stream is not None else sys.stderr
    if quiet or not out.isatty():
        return None
    return ProgressBar(label, unit, Console(file=out))


def check_arch(arch: str, threads: int | None) -> None:
    from vlyap_taichi.backend import ARCHS

    if arch not in ARCHS:
        fail(f"unknown --arch '{arch}'; choose one of: {', '.join(ARCHS)}")
    if threads is not None and threads < 1:
        fail(f"--threads must be >= 1, got {threads}")


def init_backend(arch: str, threads: int | None, command: str) -> str:
    """Initialise Taichi as asked; warn on stderr when it runs on another backend than requested."""
    from vlyap_taichi import backend

    check_arch(arch, threads)
    used = backend.init(arch, threads)
    if arch == "auto" and used == "cpu":
        log(f"vlyap {command}: warning: --arch auto found no GPU backend; running on cpu")
    elif arch != "auto" and used != arch:
        log(f"vlyap {command}: warning: asked for --arch {arch}, Taichi fell back to {used}")
    if threads is not None and used != "cpu":
        log(f"vlyap {command}: warning: --threads applies to the cpu backend only; ignored on {used}")
    return used
