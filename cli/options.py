"""Every option that more than one command takes, declared once: flag, default, metavar and help (with units).

A command names a shared option in its signature (``arch: str = opt_arch()``) or takes a whole group of them
as one parameter (``model: Options = group(*MODEL)``); the decorator :func:`expand_groups` puts the group's
options into the command's signature in that place and hands the command their values as one :class:`Options`.
Where a flag means something else in one command (``vlyap sweep --delta`` takes a list, ``vlyap phase --nvy``
counts start points), its variant sits in the same factory, next to the common form.
Options that only one command has stay in that command's module.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import typer

_LIST = "START:STOP:COUNT or a comma list"


def _parse_dof(text: str | int) -> int:
    try:
        return int(text)
    except ValueError:
        raise typer.BadParameter(f"'{text}' is not a model; choose one of: 2, 3, 5") from None


def _simple(default: Any, *flags: str, **settings: Any) -> Callable[[], Any]:
    """The factory of an option with one form: a fresh ``typer.Option`` for each command that takes it."""
    return lambda: typer.Option(default, *flags, **settings)


def _forms(flag: str, common: tuple[Any, str], **other: tuple[Any, str]) -> Callable[..., Any]:
    """The factory of an option with the (default, help) ``common`` to most commands and another form in
    the command named by a keyword: ``opt_nvy()`` for `run`, ``opt_nvy(phase=True)`` for `phase`."""

    def factory(**form: bool) -> Any:
        chosen = [name for name, wanted in form.items() if wanted]
        default, text = other[chosen[0]] if chosen else common
        return typer.Option(default, flag, help=text)

    return factory


# ---------------------------------------------------------------------------------------------
# The model: DOF, vehicle, road, parameter changes, speed and steering
# ---------------------------------------------------------------------------------------------


def opt_dof(default: int = 3, sweep: bool = False) -> Any:
    if sweep:
        return typer.Option("3", "--dof", help="Model(s), comma list of 2, 3, 5 (one kernel per DOF).")
    return typer.Option(
        default,
        "--dof",
        parser=_parse_dof,
        metavar="{2,3,5}",
        help="Model: 2 (eq. 1), 3 (eq. 2) or 5 (eq. 3) degrees of freedom.",
    )


opt_road = _forms(
    "--road",
    ("high", "Road adhesion preset: high (mu = 1.0) or low (mu = 0.3)."),
    sweep=("high", "Road preset(s), comma list: high (mu = 1.0), low (mu = 0.3)."),
)
opt_vehicle = _forms(
    "--vehicle",
    ("sedan", "Vehicle preset: sedan, sedan-balanced, or commonroad:1|2|3 (CommonRoad's sets; extra [commonroad])."),
    sweep=("sedan", "Vehicle preset(s), commonroad:1|2|3 or .toml file(s), comma list."),
)


opt_params = _simple(
    None, "--params", metavar="FILE.toml", help="TOML parameter file (replaces --vehicle). [default: none]"
)

_TIR = "Pacejka tyre property file (.tir, MF 5.2 / PAC2002): pure-slip B, C, D, E at the static load"
opt_tyre = _simple(
    None,
    "--tyre",
    metavar="FILE.tir",
    help=f"{_TIR} of both axles; 'commonroad' = CommonRoad's PAC2002 set. [default: the vehicle's tyres]",
)
opt_tyre_front = _simple(None, "--tyre-front", metavar="FILE.tir", help=f"{_TIR}, front axle. [default: none]")
opt_tyre_rear = _simple(None, "--tyre-rear", metavar="FILE.tir", help=f"{_TIR}, rear axle. [default: none]")

opt_set = _simple(
    [],
    "--set",
    metavar="NAME=VALUE",
    help="Override one parameter in SI units, e.g. m=1200 or mu=0.5 (repeatable; names: `vlyap params`). "
    "[default: none]",
    show_default=False,
)


opt_vx0 = _forms(
    "--vx0",
    (30.0, "Initial (2-DOF: fixed) longitudinal speed vx0 [m/s]."),
    sweep=("30", f"Initial (2-DOF: fixed) speeds vx0 [m/s]: {_LIST}."),
)
opt_delta = _forms(
    "--delta",
    (0.0, "Front-wheel steering angle delta_f [rad]."),
    sweep=("0", f"Front-wheel steering angles delta_f [rad]: {_LIST}."),
)


def opt_v_eps() -> Any:
    from vlyap_taichi.api import DEFAULT_V_EPS

    return typer.Option(
        DEFAULT_V_EPS,
        "--v-eps",
        help="Low-speed floor of the slip denominators and of vx in the slip angles [m/s] "
        "(0 = the paper's equations exactly).",
    )


def opt_saltation() -> Any:
    return typer.Option(
        True,
        "--saltation/--no-saltation",
        help="Land on the jumps of f (the sgn factors of eq. 7 where delta != 0) and map the tangent frame "
        "across each by the saltation matrix; --no-saltation integrates straight across them (the paper's "
        "convention). No effect at delta = 0.",
    )


# ---------------------------------------------------------------------------------------------
# The initial points: a vy-w grid (or, for `phase`, the trajectories' start points) or a CSV file
# ---------------------------------------------------------------------------------------------

# axis -> (flag, what, unit, run grid range, half-width of the --zoom box around the equilibrium)
_RANGES = {
    "vy": ("--vy-range", "lateral speed", "m/s", "-10:10", "1.5"),
    "w": ("--w-range", "yaw-rate", "rad/s", "-1:1", "0.15"),
}


def _range(axis: str, phase: bool) -> Any:
    flag, what, unit, default, zoom = _RANGES[axis]
    if not phase:
        return typer.Option(default, flag, metavar="LOW:HIGH", help=f"Initial {what} range [{unit}].")
    return typer.Option(
        None,
        flag,
        metavar="LOW:HIGH",
        help=f"Start points' {what} range [{unit}]. [default: {default}; with --zoom: equilibrium +- {zoom}]",
        show_default=False,
    )


def opt_vy_range(phase: bool = False) -> Any:
    return _range("vy", phase)


def opt_w_range(phase: bool = False) -> Any:
    return _range("w", phase)


opt_nvy = _forms(
    "--nvy",
    (81, "Number of vy grid points (>= 2; nvy x nw <= 1e8)."),
    phase=(11, "Start points along vy (>= 2; a coarse version of the run grid)."),
)
opt_nw = _forms(
    "--nw", (51, "Number of yaw-rate grid points (>= 2)."), phase=(9, "Start points along the yaw rate (>= 2).")
)


opt_points = _simple(
    None,
    "--points",
    metavar="FILE.csv",
    help="CSV of initial points, rows vy,w | vy,w,vx | all states [m/s, rad/s, m/s, rad/s, rad/s], "
    "evaluated instead of the grid. [default: none]",
)


def opt_refine() -> Any:
    from vlyap_taichi.refine import MAX_REFINE

    return typer.Option(
        0,
        "--refine",
        metavar="N",
        help=f"Refine the grid N levels (0..{MAX_REFINE}; 0: none) along the outcome boundaries: split every cell "
        "whose corners disagree, plus a one-cell halo, one launch per level; the result is the "
        "(nvy-1)*2^N+1 x (nw-1)*2^N+1 grid, NaN where a point was not computed.",
    )


# ---------------------------------------------------------------------------------------------
# Integration and the exponents
# ---------------------------------------------------------------------------------------------


opt_t_end = _forms("--t-end", (100.0, "Horizon T [s]."), phase=(20.0, "Length of each trajectory [s]."))
opt_dt = _forms(
    "--dt",
    (
        None,
        "Output step [s]: the RK4 step (rk4) or the largest sub-step (rk4-rho, exp-midpoint); T/dt whole. "
        "[default: the method's: 0.01, exp-midpoint 0.02]",
    ),
    phase=(0.01, "Output step [s]; RK4 sub-steps resolve stiff modes as in `vlyap run --method rk4-rho`."),
)


opt_renorm = _simple(
    1, "--renorm", help="Gram-Schmidt every N steps (>= 1; rk4 only, rk4-rho and exp-midpoint: every sub-step)."
)


def opt_method() -> Any:
    from vlyap_taichi.api import DEFAULT_METHODS
    from vlyap_taichi.models import VEHICLE_MODELS
    from vlyap_taichi.steppers import STEPPERS

    def used(stepper: Any) -> str:
        """The step bound each model gets, for methods that scale one per model."""
        recs = {dof: stepper.model_record(m) for dof, m in sorted(VEHICLE_MODELS.items())}
        zmax = [f"{dof}-DOF {r['zmax_used']:g}" for dof, r in recs.items() if "zmax_used" in r]
        return f" (zmax: {', '.join(zmax)})" if zmax else ""

    methods = "; ".join(f"{name}: {st.description}{used(st)}" for name, st in STEPPERS.items())
    by_dof = ", ".join(f"{dof}-DOF {name}" for dof, name in sorted(DEFAULT_METHODS.items()))
    return typer.Option(None, "--method", help=f"Integration method. {methods}. [default: by model: {by_dof}]")


opt_log_base = _simple("e", "--log-base", help="Logarithm base of the exponents: e (1/s) or 2 (bit/s, eq. 9).")

opt_initial_frame = _simple(
    "identity",
    "--initial-frame",
    metavar="identity|random[:SEED]",
    help="Initial tangent frame: identity (the paper's) or a random orthonormal frame (seeded).",
)

# ---------------------------------------------------------------------------------------------
# Outputs, figures, backend, progress
# ---------------------------------------------------------------------------------------------


def opt_out_result(default: str) -> Any:
    return typer.Option(None, "--out", metavar="FILE.npz", help=f"Result file. [default: {default}]")


def opt_out_figure(default: str) -> Any:
    return typer.Option(
        None, "--out", metavar="FIG.png", help=f"Figure file (.png, .pdf or .svg). [default: {default}]"
    )


def opt_figure(what: str) -> Any:
    return typer.Option(True, "--figure/--no-figure", help=f"Also write {what} FILE.png next to the result.")


def opt_out_dir(default: str, note: str) -> Any:
    return typer.Option(Path(default), "--out", metavar="DIR", help=f"Output folder ({note}).")


_UNIT = "1/s, or bit/s with --log-base 2"


opt_lle_min = _simple(
    None, "--lle-min", help=f"Hide largest-exponent values in the figure below this [{_UNIT}]. [default: none]"
)

opt_lsum_min = _simple(
    None,
    "--lsum-min",
    help=f"Hide exponent-sum values in the figure below this [{_UNIT}], e.g. -30 or -300 as in the paper. "
    "[default: none]",
)

opt_cmap = _simple("viridis", "--cmap", help="Matplotlib colour map of the heat maps.")


def opt_json(what: str) -> Any:
    return typer.Option(False, "--json", help=f"Print {what} as JSON (for scripts).")


opt_arch = _simple("cpu", "--arch", help="Taichi backend: cpu, cuda, vulkan or auto (GPU if any, else CPU).")

opt_threads = _simple(None, "--threads", help="CPU threads for the cpu backend (>= 1). [default: all cores]")

opt_quiet = _simple(False, "--quiet", "-q", help="No progress bars (the summary lines stay).")

opt_scheduler = _simple(
    None,
    "--scheduler",
    metavar="ADDRESS",
    help="Dask scheduler ADDRESS (tcp://host:8786): run the launches there as tasks sized from its workers "
    "(needs [cluster]; README 'Running on a cluster'). [default: this process]",
)

# ---------------------------------------------------------------------------------------------
# Groups: several shared options taken as one parameter
# ---------------------------------------------------------------------------------------------

# parameter name -> (type, option factory) of every option a group may hold
_GROUPABLE: dict[str, tuple[Any, Callable[..., Any]]] = {
    "dof": (int, opt_dof), "road": (str, opt_road), "vehicle": (str, opt_vehicle),
    "params_file": (Path | None, opt_params), "tyre": (Path | None, opt_tyre),
    "tyre_front": (Path | None, opt_tyre_front), "tyre_rear": (Path | None, opt_tyre_rear),
    "set_": (list[str], opt_set), "vx0": (float, opt_vx0),
    "delta": (float, opt_delta), "v_eps": (float, opt_v_eps), "vy_range": (str, opt_vy_range),
    "w_range": (str, opt_w_range), "nvy": (int, opt_nvy), "nw": (int, opt_nw), "points": (Path | None, opt_points),
    "t_end": (float, opt_t_end), "dt": (float | None, opt_dt), "renorm": (int, opt_renorm),
    "method": (str | None, opt_method),
    "log_base": (str, opt_log_base), "initial_frame": (str, opt_initial_frame), "saltation": (bool, opt_saltation),
}  # fmt: skip

TYRES = ("tyre", "tyre_front", "tyre_rear")
MODEL = ("dof", "road", "vehicle", "params_file", *TYRES, "set_", "vx0", "delta")
GRID = ("vy_range", "w_range", "nvy", "nw")
INTEGRATION = ("t_end", "dt", "renorm", "method", "v_eps", "log_base", "initial_frame", "saltation")
CASE = (*MODEL, *GRID, "points", *INTEGRATION)  # one case of `run` and `converge`, in their help's order


class Options(SimpleNamespace):
    """The values of a group of options, by parameter name (``opts.dof``, ``opts.params_file``)."""


class _Group:
    def __init__(self, names: tuple[str, ...], defaults: dict[str, Any]) -> None:
        unknown = [n for n in (*names, *defaults) if n not in _GROUPABLE]
        if unknown or not set(defaults) <= set(names):
            raise ValueError(f"cannot group options {unknown or sorted(set(defaults) - set(names))}")
        self.names = names
        self.defaults = defaults

    def parameters(self) -> list[inspect.Parameter]:
        out = []
        for name in self.names:
            annotation, factory = _GROUPABLE[name]
            option = factory(self.defaults[name]) if name in self.defaults else factory()
            out.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=annotation))
        return out


def group(*names: str, **defaults: Any) -> Any:
    """A parameter default standing for the named shared options (``dof=2``: another default for --dof)."""
    return _Group(names, defaults)


def expand_groups(command: Callable[..., Any]) -> Callable[..., Any]:
    """Replace each ``group(...)`` parameter of ``command`` by its options (in that place of the signature,
    so of the help) and call ``command`` with their values collected in one :class:`Options`."""
    signature = inspect.signature(command, eval_str=True)
    parameters: list[inspect.Parameter] = []
    groups: dict[str, tuple[str, ...]] = {}
    for p in signature.parameters.values():
        if isinstance(p.default, _Group):
            groups[p.name] = p.default.names
            parameters += p.default.parameters()
        else:
            parameters.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY))

    @functools.wraps(command)
    def wrapper(**kwargs: Any) -> Any:
        for name, names in groups.items():
            kwargs[name] = Options(**{n: kwargs.pop(n) for n in names})
        return command(**kwargs)

    wrapper.__signature__ = signature.replace(parameters=parameters)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in parameters} | {"return": signature.return_annotation}
    return wrapper
