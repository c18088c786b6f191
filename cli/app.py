"""The Typer app: parses options, reports progress on stderr, writes files. No numerics here."""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

import typer

from vlyap_taichi._version import __version__

app = typer.Typer(
    name="vlyap",
    help="Lyapunov-exponent maps of nonlinear 2-, 3- and 5-DOF single-track vehicle models (Taichi).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class CLIError(Exception):
    """A problem with the user's input: one line on stderr, exit code 2."""


def fail(message: str) -> NoReturn:
    raise CLIError(message)


def log(message: str) -> None:
    """Everything human-facing goes to stderr; stdout is kept for results."""
    print(message, file=sys.stderr, flush=True)


def _known_errors() -> tuple[type[BaseException], ...]:
    from vlyap_taichi.api import InputError
    from vlyap_taichi.backend import BackendError
    from vlyap_taichi.grid import GridError
    from vlyap_taichi.params import ParameterError
    from vlyap_taichi.result import ResultError

    return (InputError, GridError, ParameterError, ResultError, BackendError, CLIError)


def check_writable(path: Path) -> None:
    """Refuse early (before a long run) an output whose directory cannot be written."""
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        fail(f"output directory does not exist: {directory}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".vlyap-write-test-", dir=directory)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        fail(f"cannot write to output directory {directory}: {exc.strerror}")


def progress_printer(quiet: bool, label: str) -> Callable[[float, float], None] | None:
    """A progress callback drawing a one-line bar on stderr when it is a terminal."""
    if quiet or not sys.stderr.isatty():
        return None
    start = time.perf_counter()

    def show(t: float, t_end: float) -> None:
        frac = min(t / t_end, 1.0) if t_end > 0 else 1.0
        el = time.perf_counter() - start
        eta = el / frac * (1 - frac) if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{label} [{bar:<30}] {t:7.2f}/{t_end:g} s  ETA {eta:5.1f} s ")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _version_callback(value: bool) -> None:
    if value:
        print(f"vlyap {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Lyapunov-exponent maps of nonlinear vehicle models (paper eqs. 1-9)."""


@app.command()
def run(
    dof: int = typer.Option(3, "--dof", help="Model: 2 (eq. 1), 3 (eq. 2) or 5 (eq. 3) degrees of freedom."),
    road: str = typer.Option("high", "--road", help="Road adhesion preset: high (mu = 1.0) or low (mu = 0.3)."),
    vehicle: str = typer.Option("sedan", "--vehicle", help="Vehicle preset (sedan, sedan-balanced)."),
    params_file: Path | None = typer.Option(None, "--params", help="TOML parameter file (overrides --vehicle)."),
    set_: list[str] = typer.Option([], "--set", help="Override one parameter, NAME=VALUE (repeatable)."),
    vx0: float = typer.Option(30.0, "--vx0", help="Initial (2-DOF: fixed) longitudinal speed vx0 [m/s]."),
    delta: float = typer.Option(0.0, "--delta", help="Front-wheel steering angle delta_f [rad]."),
    vy_range: str = typer.Option("-10:10", "--vy-range", help="Initial lateral speed range LOW:HIGH [m/s]."),
    w_range: str = typer.Option("-1:1", "--w-range", help="Initial yaw-rate range LOW:HIGH [rad/s]."),
    nvy: int = typer.Option(81, "--nvy", help="Number of vy grid points (>= 2)."),
    nw: int = typer.Option(51, "--nw", help="Number of yaw-rate grid points (>= 2)."),
    points: Path | None = typer.Option(
        None, "--points", help="CSV of initial points (vy,w | vy,w,vx | all states) evaluated instead of a grid."
    ),
    t_end: float = typer.Option(100.0, "--t-end", help="Horizon T [s]."),
    dt: float = typer.Option(0.01, "--dt", help="Output / RK4 step [s]."),
    renorm: int = typer.Option(1, "--renorm", help="Gram-Schmidt every N steps (rk4 method)."),
    method: str = typer.Option(
        "rk4",
        "--method",
        help="Integrator: rk4 (fixed step, the paper's) or rk4-rho "
        "(sub-steps bounded by the Jacobian's spectral radius).",
    ),
    v_eps: float = typer.Option(
        0.0, "--v-eps", help="Low-speed floor of the slip denominators [m/s] (0 = the paper's equations)."
    ),
    log_base: str = typer.Option(
        "e", "--log-base", help="Logarithm base of the exponents: e (1/s) or 2 (bit/s, eq. 9)."
    ),
    out: Path | None = typer.Option(None, "--out", help="Result file (.npz) [default: vlyap-<dof>dof-<road>.npz]."),
    arch: str = typer.Option("cpu", "--arch", help="Taichi backend: cpu, cuda, vulkan or auto."),
    threads: int | None = typer.Option(None, "--threads", help="CPU threads (default: all cores)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar (the summary line stays)."),
) -> None:
    """Compute the Lyapunov spectrum of every point of a vy-w grid and write a result file."""
    from vlyap_taichi import api, backend
    from vlyap_taichi.grid import Grid, parse_range
    from vlyap_taichi.params import parse_set_options

    if dof not in (2, 3, 5):
        fail(f"unknown --dof {dof}; choose one of: 2, 3, 5")
    if arch not in backend.ARCHS:
        fail(f"unknown --arch '{arch}'; choose one of: {', '.join(backend.ARCHS)}")
    overrides = parse_set_options(set_)
    api.parse_log_base(log_base)
    api.get_integrator(method)
    api.validate_times(t_end, dt, renorm)
    grid = (
        None
        if points is not None
        else Grid(parse_range(vy_range, "vy-range"), parse_range(w_range, "w-range"), nvy, nw)
    )
    vehicle_src: str | Path = params_file if params_file is not None else vehicle
    if params_file is not None and not params_file.is_file():
        fail(f"parameter file not found: {params_file}")
    api.model_params(vehicle_src, road, overrides=overrides, delta=delta, vx=vx0, v_eps=v_eps)
    out_path = out if out is not None else Path(f"vlyap-{dof}dof-{road}.npz")
    if out_path.suffix != ".npz":
        out_path = out_path.with_suffix(out_path.suffix + ".npz") if out_path.suffix else out_path.with_suffix(".npz")
    check_writable(out_path)

    t0 = time.perf_counter()
    res = api.compute(
        dof=dof, road=road, vehicle=vehicle_src, overrides=overrides, vx0=vx0, delta=delta, v_eps=v_eps,
        grid=grid, points=points, t_end=t_end, dt=dt, renorm=renorm, method=method, log_base=log_base,
        arch=arch, threads=threads, progress=progress_printer(quiet, f"{dof}-DOF {road}"),
    )  # fmt: skip
    res.save(out_path)
    wall = time.perf_counter() - t0
    lle = res["lle"]
    finite = lle[~res.failed]
    rng = f"LLE {finite.min():.4g}..{finite.max():.4g} {res.meta['exponent_unit']}" if finite.size else "no finite LLE"
    log(
        f"vlyap run: {res.meta['n_points']} points, {res.n_failed} failed, {rng}, "
        f"compile {res.meta['timings']['compile_s']:.2f} s, wall {wall:.2f} s "
        f"[{res.meta['arch']}] -> {out_path}"
    )
    if backend.current()["arch"] != arch and arch != "auto":
        log(f"vlyap run: warning: asked for --arch {arch}, Taichi ran on {backend.current()['arch']}")


def _is_usage_error(exc: BaseException) -> bool:
    """Typer's (vendored) click UsageError and its subclasses, without importing private modules."""
    return any(c.__name__ == "UsageError" for c in type(exc).__mro__) and hasattr(exc, "format_message")


def main(argv: list[str] | None = None) -> int:
    """Entry point: one-line errors with exit code 2, Ctrl-C exits 130, no tracebacks for users."""
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="vlyap")
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt):
        log("vlyap: interrupted; no result written")
        return EXIT_INTERRUPTED
    except _known_errors() as exc:
        log(f"vlyap: error: {exc}")
        return EXIT_USAGE
    except Exception as exc:
        if _is_usage_error(exc):
            msg = " ".join(exc.format_message().split())
            log(f"vlyap: error: {msg}")
            return EXIT_USAGE
        raise
    return int(rv) if isinstance(rv, int) else 0


# Command modules register themselves on `app` when imported (one module per command group).
from . import commands  # noqa: E402,F401

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
