"""`vlyap phase`: phase portraits in the vy-w plane (the paper's Figs. 6, 8 and 12)."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import (
    app,
    check_arch,
    check_writable,
    fail,
    init_backend,
    log,
    opt_arch,
    opt_delta,
    opt_dof,
    opt_params,
    opt_road,
    opt_set,
    opt_threads,
    opt_v_eps,
    opt_vehicle,
    opt_vx0,
    resolve_params,
)

MAX_TRAJECTORIES = 2500
MAX_SAMPLES = 5000
VX_AS = ("none", "colour", "axis")


@app.command()
def phase(
    dof: int = opt_dof(2),
    road: str = opt_road(),
    vehicle: str = opt_vehicle(),
    params_file: Path | None = opt_params(),
    set_: list[str] = opt_set(),
    vx0: float = opt_vx0(),
    delta: float = opt_delta(),
    v_eps: float = opt_v_eps(),
    vy_range: str | None = typer.Option(
        None,
        "--vy-range",
        metavar="LOW:HIGH",
        help="Start points' lateral speed range [m/s]. [default: -10:10; with --zoom: equilibrium +- 1.5]",
        show_default=False,
    ),
    w_range: str | None = typer.Option(
        None,
        "--w-range",
        metavar="LOW:HIGH",
        help="Start points' yaw-rate range [rad/s]. [default: -1:1; with --zoom: equilibrium +- 0.15]",
        show_default=False,
    ),
    nvy: int = typer.Option(11, "--nvy", help="Start points along vy (>= 2; a coarse version of the run grid)."),
    nw: int = typer.Option(9, "--nw", help="Start points along the yaw rate (>= 2)."),
    t_end: float = typer.Option(20.0, "--t-end", help="Length of each trajectory [s]."),
    dt: float = typer.Option(
        0.01, "--dt", help="Output step [s]; RK4 sub-steps resolve stiff modes as in `vlyap run --method rk4-rho`."
    ),
    samples: int = typer.Option(1000, "--samples", help=f"Recorded points per trajectory (2..{MAX_SAMPLES})."),
    zoom: bool = typer.Option(False, "--zoom", help="Start points in a small box around the equilibrium (Fig. 6b)."),
    vx_as: str = typer.Option(
        "none", "--vx-as", help="3-, 5-DOF: show vx [m/s] as line colour ('colour'), as a third axis ('axis') or not."
    ),
    out: Path | None = typer.Option(
        None, "--out", metavar="FIG.png", help="Figure file (.png, .pdf, .svg). [default: phase-<dof>dof-<road>.png]"
    ),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
) -> None:
    """Draw trajectories from a grid of start points in the vy-w plane, with the equilibrium marked."""
    from vlyap_taichi import api, plotting
    from vlyap_taichi.grid import parse_range
    from vlyap_taichi.phase import draw_phase, phase_portrait

    check_arch(arch, threads)
    vx_as = "colour" if vx_as == "color" else vx_as
    if vx_as not in VX_AS:
        fail(f"unknown --vx-as '{vx_as}'; choose one of: {', '.join(VX_AS)}")
    if vx_as != "none" and dof == 2:
        fail("vx is fixed in the 2-DOF model; --vx-as colour/axis needs --dof 3 or 5")
    _src, _ov, mp = resolve_params(dof, road, vehicle, params_file, set_, vx0, delta, v_eps)
    api.validate_times(t_end, dt, 1)
    if not 2 <= samples <= MAX_SAMPLES:
        fail(f"--samples must be between 2 and {MAX_SAMPLES}, got {samples}")
    if nvy * nw > MAX_TRAJECTORIES and nvy >= 2 and nw >= 2:
        fail(f"{nvy} x {nw} = {nvy * nw} trajectories is more than a readable portrait ({MAX_TRAJECTORIES} at most)")
    vy_r = parse_range(vy_range, "vy-range") if vy_range else None
    w_r = parse_range(w_range, "w-range") if w_range else None
    fig_path = out if out is not None else Path(f"phase-{dof}dof-{road}{'-zoom' if zoom else ''}.png")
    plotting.figure_format(fig_path)
    check_writable(fig_path)
    init_backend(arch, threads, "phase")

    pp = phase_portrait(dof, mp, vy_range=vy_r, w_range=w_r, nvy=nvy, nw=nw, t_end=t_end, dt=dt, samples=samples,
                        zoom=zoom)  # fmt: skip
    plotting.save_figure(draw_phase(pp, vx_as=vx_as), fig_path)
    log(
        f"vlyap phase: {pp.n} trajectories of {t_end:g} s, {pp.escaped} left the finite range "
        f"(|x| > 1e8), equilibrium {pp.label} -> {fig_path}"
    )
