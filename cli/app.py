"""The Typer app: parses options, reports progress on stderr, writes files. No numerics here."""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TextIO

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
    from vlyap_taichi.plotting import PlotError
    from vlyap_taichi.result import ResultError
    from vlyap_taichi.study import StudyError

    return (InputError, GridError, ParameterError, ResultError, BackendError, PlotError, StudyError, CLIError)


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


def progress_printer(quiet: bool, label: str, stream: TextIO | None = None) -> Callable[[float, float], None] | None:
    """A progress callback drawing a one-line bar (simulated s / total, ETA) on ``stream``
    (default stderr), or None when ``quiet`` or when the stream is not a terminal."""
    out = stream if stream is not None else sys.stderr
    if quiet or not out.isatty():
        return None
    start = time.perf_counter()
    first: list[float] = []  # (wall, simulated) at the first call: the rate excludes compile time

    def show(t: float, t_end: float) -> None:
        frac = min(t / t_end, 1.0) if t_end > 0 else 1.0
        now = time.perf_counter()
        if not first:
            first.extend((now, t))
            eta = (now - start) / frac * (1 - frac) if frac > 0 else float("nan")
        else:
            rate = (t - first[1]) / (now - first[0]) if now > first[0] else 0.0
            eta = (t_end - t) / rate if rate > 0 else float("nan")
        bar = "#" * int(30 * frac)
        out.write(f"\r{label} [{bar:<30}] {t:7.2f}/{t_end:g} s  {100 * frac:3.0f}%  ETA {eta:5.1f} s ")
        if frac >= 1.0:
            out.write("\n")
        out.flush()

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


# ---------------------------------------------------------------------------------------------
# Options and checks shared by the commands (run, phase, params)
# ---------------------------------------------------------------------------------------------


def _parse_dof(text: str | int) -> int:
    try:
        return int(text)
    except ValueError:
        raise typer.BadParameter(f"'{text}' is not a model; choose one of: 2, 3, 5") from None


def opt_dof(default: int = 3) -> Any:
    return typer.Option(
        default,
        "--dof",
        parser=_parse_dof,
        metavar="{2,3,5}",
        help="Model: 2 (eq. 1), 3 (eq. 2) or 5 (eq. 3) degrees of freedom.",
    )


def opt_road() -> Any:
    return typer.Option("high", "--road", help="Road adhesion preset: high (mu = 1.0) or low (mu = 0.3).")


def opt_vehicle() -> Any:
    return typer.Option("sedan", "--vehicle", help="Vehicle preset: sedan or sedan-balanced.")


def opt_params() -> Any:
    return typer.Option(
        None, "--params", metavar="FILE.toml", help="TOML parameter file (replaces --vehicle). [default: none]"
    )


def opt_set() -> Any:
    return typer.Option(
        [],
        "--set",
        metavar="NAME=VALUE",
        help="Override one parameter in SI units, e.g. m=1200 or mu=0.5 (repeatable; names: `vlyap params`). "
        "[default: none]",
        show_default=False,
    )


def opt_vx0() -> Any:
    return typer.Option(30.0, "--vx0", help="Initial (2-DOF: fixed) longitudinal speed vx0 [m/s].")


def opt_delta() -> Any:
    return typer.Option(0.0, "--delta", help="Front-wheel steering angle delta_f [rad].")


def opt_v_eps() -> Any:
    from vlyap_taichi.api import DEFAULT_V_EPS

    return typer.Option(
        DEFAULT_V_EPS,
        "--v-eps",
        help="Low-speed floor of the slip denominators and of vx in the slip angles [m/s] "
        "(0 = the paper's equations exactly).",
    )


def opt_vy_range() -> Any:
    return typer.Option("-10:10", "--vy-range", metavar="LOW:HIGH", help="Initial lateral speed range [m/s].")


def opt_w_range() -> Any:
    return typer.Option("-1:1", "--w-range", metavar="LOW:HIGH", help="Initial yaw-rate range [rad/s].")


def opt_nvy() -> Any:
    return typer.Option(81, "--nvy", help="Number of vy grid points (>= 2; nvy x nw <= 1e8).")


def opt_nw() -> Any:
    return typer.Option(51, "--nw", help="Number of yaw-rate grid points (>= 2).")


def opt_points() -> Any:
    return typer.Option(
        None,
        "--points",
        metavar="FILE.csv",
        help="CSV of initial points, rows vy,w | vy,w,vx | all states [m/s, rad/s, m/s, rad/s, rad/s], "
        "evaluated instead of the grid. [default: none]",
    )


def opt_t_end() -> Any:
    return typer.Option(100.0, "--t-end", help="Horizon T [s].")


def opt_dt() -> Any:
    return typer.Option(
        0.01, "--dt", help="Output step [s]: the RK4 step (rk4) or the largest sub-step (rk4-rho); T/dt whole."
    )


def opt_renorm() -> Any:
    return typer.Option(1, "--renorm", help="Gram-Schmidt every N steps (>= 1; rk4 only, rk4-rho: every sub-step).")


def opt_method() -> Any:
    from vlyap_taichi.api import DEFAULT_METHOD
    from vlyap_taichi.integrators import RK4_RHO
    from vlyap_taichi.models import VEHICLE_MODELS

    zmax = ", ".join(f"{dof}-DOF {RK4_RHO.zmax * m.zmax_factor:g}" for dof, m in sorted(VEHICLE_MODELS.items()))
    return typer.Option(
        DEFAULT_METHOD,
        "--method",
        help=f"Integrator: rk4-rho (RK4 sub-steps with h * spectral bound of J <= zmax: {zmax}; resolving the "
        "stiff wheel-spin and low-speed modes) or rk4 (fixed step dt, the paper's procedure).",
    )


def opt_log_base() -> Any:
    return typer.Option("e", "--log-base", help="Logarithm base of the exponents: e (1/s) or 2 (bit/s, eq. 9).")


def opt_initial_frame() -> Any:
    return typer.Option(
        "identity",
        "--initial-frame",
        metavar="identity|random[:SEED]",
        help="Initial tangent frame: identity (the paper's) or a random orthonormal frame (seeded).",
    )


def build_source(
    dof: int, vx0: float, mp: Any, points: Path | None, vy_range: str, w_range: str, nvy: int, nw: int
) -> tuple[Any, int]:
    """The grid (or None for a points file, which is validated here) and the number of points."""
    from vlyap_taichi.grid import Grid, full_states, parse_range, read_points

    if points is not None:
        return None, full_states(read_points(points), dof, vx0, mp).shape[0]
    return Grid(parse_range(vy_range, "vy-range"), parse_range(w_range, "w-range"), nvy, nw), nvy * nw


def npz_path(out: Path | None, default: str) -> Path:
    """The result path, with a .npz suffix."""
    p = out if out is not None else Path(default)
    if p.suffix != ".npz":
        p = p.with_suffix(p.suffix + ".npz") if p.suffix else p.with_suffix(".npz")
    return p


def case_settings(
    dof: int,
    road: str,
    vehicle: str,
    params_file: Path | None,
    set_: list[str],
    vx0: float,
    delta: float,
    v_eps: float,
    vy_range: str,
    w_range: str,
    nvy: int,
    nw: int,
    points: Path | None,
    t_end: float,
    dt: float,
    renorm: int,
    method: str,
    log_base: str,
    initial_frame: str,
) -> tuple[dict[str, Any], int]:
    """Validate the options shared by `run` and `converge` (one-line errors, before any compute);
    returns the keyword arguments of :func:`vlyap_taichi.api.compute` and the number of points."""
    from vlyap_taichi import api

    vehicle_src, overrides, mp = resolve_params(dof, road, vehicle, params_file, set_, vx0, delta, v_eps)
    api.parse_log_base(log_base)
    api.parse_frame(initial_frame)
    api.get_integrator(method)
    api.validate_times(t_end, dt, renorm)
    grid, n_points = build_source(dof, vx0, mp, points, vy_range, w_range, nvy, nw)
    kwargs = dict(
        dof=dof, road=road, vehicle=vehicle_src, overrides=overrides, vx0=vx0, delta=delta, v_eps=v_eps,
        grid=grid, points=points, t_end=t_end, dt=dt, renorm=renorm, method=method, log_base=log_base,
        initial_frame_kind=initial_frame,
    )  # fmt: skip
    return kwargs, n_points


def opt_arch() -> Any:
    return typer.Option("cpu", "--arch", help="Taichi backend: cpu, cuda, vulkan or auto (GPU if any, else CPU).")


def opt_threads() -> Any:
    return typer.Option(None, "--threads", help="CPU threads for the cpu backend (>= 1). [default: all cores]")


def opt_quiet() -> Any:
    return typer.Option(False, "--quiet", "-q", help="No progress bar (the summary line stays).")


def resolve_params(
    dof: int | None,
    road: str,
    vehicle: str,
    params_file: Path | None,
    set_: list[str],
    vx0: float,
    delta: float,
    v_eps: float,
) -> tuple[str | Path, dict[str, float], Any]:
    """Validate the model inputs shared by the commands: (vehicle source, overrides, ModelParams)."""
    from vlyap_taichi import api
    from vlyap_taichi.params import parse_set_options

    if dof is not None and dof not in (2, 3, 5):
        fail(f"unknown --dof {dof}; choose one of: 2, 3, 5")
    overrides = parse_set_options(set_)
    if params_file is not None and not params_file.is_file():
        what = "is a directory, not a file" if params_file.is_dir() else "not found"
        fail(f"parameter file {what}: {params_file}")
    vehicle_src: str | Path = params_file if params_file is not None else vehicle
    if not math.isfinite(vx0):
        fail(f"--vx0 must be a finite speed in m/s, got {vx0}")
    if dof == 2 and not vx0 > 0:
        fail(f"the 2-DOF model needs --vx0 > 0 m/s (vx is fixed), got {vx0:g}")
    mp = api.model_params(vehicle_src, road, overrides=overrides, delta=delta, vx=vx0, v_eps=v_eps)
    return vehicle_src, overrides, mp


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


def check_range_option(value: float | None, option: str) -> float | None:
    if value is not None and not math.isfinite(value):
        fail(f"{option} must be a finite number, got {value}")
    return value


# ---------------------------------------------------------------------------------------------
# vlyap run
# ---------------------------------------------------------------------------------------------


@app.command()
def run(
    dof: int = opt_dof(),
    road: str = opt_road(),
    vehicle: str = opt_vehicle(),
    params_file: Path | None = opt_params(),
    set_: list[str] = opt_set(),
    vx0: float = opt_vx0(),
    delta: float = opt_delta(),
    vy_range: str = opt_vy_range(),
    w_range: str = opt_w_range(),
    nvy: int = opt_nvy(),
    nw: int = opt_nw(),
    points: Path | None = opt_points(),
    t_end: float = opt_t_end(),
    dt: float = opt_dt(),
    renorm: int = opt_renorm(),
    method: str = opt_method(),
    v_eps: float = opt_v_eps(),
    log_base: str = opt_log_base(),
    initial_frame: str = opt_initial_frame(),
    check: bool = typer.Option(
        False, "--check", help="Also rerun a sample of up to 64 points at the 4x finer setting and report the change."
    ),
    out: Path | None = typer.Option(
        None, "--out", metavar="FILE.npz", help="Result file. [default: vlyap-<dof>dof-<road>.npz]"
    ),
    figure: bool = typer.Option(
        True, "--figure/--no-figure", help="Also write the heat-map figure FILE.png next to the result."
    ),
    lle_min: float | None = typer.Option(
        None,
        "--lle-min",
        help="Figure: hide largest-exponent values below this [1/s; bit/s with --log-base 2]. [default: none]",
    ),
    lsum_min: float | None = typer.Option(
        None,
        "--lsum-min",
        help="Figure: hide exponent-sum values below this [exponent unit], e.g. -30 as in the paper. [default: none]",
    ),
    cmap: str = typer.Option("viridis", "--cmap", help="Figure: matplotlib colour map."),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
    quiet: bool = opt_quiet(),
) -> None:
    """Compute the Lyapunov spectrum of every point of a vy-w grid; write a result file and its figure."""
    from vlyap_taichi import api, plotting

    check_arch(arch, threads)
    case, n_points = case_settings(
        dof, road, vehicle, params_file, set_, vx0, delta, v_eps, vy_range, w_range, nvy, nw, points, t_end, dt,
        renorm, method, log_base, initial_frame,
    )  # fmt: skip
    check_range_option(lle_min, "--lle-min")
    check_range_option(lsum_min, "--lsum-min")
    plotting.check_cmap(cmap)
    out_path = npz_path(out, f"vlyap-{dof}dof-{road}.npz")
    fig_path = out_path.with_suffix(".png")
    check_writable(out_path)
    init_backend(arch, threads, "run")

    bar = progress_printer(quiet, f"{dof}-DOF {road}, {n_points} points")
    reached = [0.0]

    def progress(t: float, total: float) -> None:
        reached[0] = t
        if bar is not None:
            bar(t, total)

    t0 = time.perf_counter()
    try:
        res = api.compute(**case, arch=arch, threads=threads, progress=progress)
        if check:
            summary = api.check_sample(res, **case)
            log(
                f"vlyap run --check: {summary['n_points']} sampled points at the {summary['factor']}x finer "
                f"setting: {100 * summary['share_converged']:.1f} % converged (|dLLE| <= {summary['lle_tol']:g}, "
                f"|dsum|/|sum| <= {summary['sum_tol_rel']:g}); max |dLLE| {summary['max_abs_d_lle']:.2e}, "
                f"max dsum {summary['max_d_lsum_rel']:.2e}"
            )
        res.save(out_path)
    except KeyboardInterrupt:
        if bar is not None:
            sys.stderr.write("\n")
        log(f"vlyap run: interrupted at t = {reached[0]:g} of {t_end:g} s; no result written")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    wall = time.perf_counter() - t0
    written = str(out_path)
    if figure:
        try:
            plotting.save_figure(plotting.map_figure(res, cmap=cmap, lle_min=lle_min, lsum_min=lsum_min), fig_path)
        except KeyboardInterrupt:
            log(f"vlyap run: interrupted while drawing; result {out_path} written, no figure")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        written += f" + {fig_path}"
    lle = res["lle"]
    finite = lle[~res.failed]
    rng = f"LLE {finite.min():.4g}..{finite.max():.4g} {res.meta['exponent_unit']}" if finite.size else "no finite LLE"
    log(
        f"vlyap run: {res.meta['n_points']} points, {res.n_failed} failed, {rng}, "
        f"compile {res.meta['timings']['compile_s']:.2f} s, wall {wall:.2f} s "
        f"[{res.meta['arch']}] -> {written}"
    )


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
