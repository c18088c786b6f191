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
#: half-widths of the --zoom box around the equilibrium (Fig. 6b)
ZOOM_HALF = (1.5, 0.15)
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
    import numpy as np

    from vlyap_taichi import api, plotting
    from vlyap_taichi.grid import Grid, full_states, parse_range
    from vlyap_taichi.models import VEHICLE_MODELS
    from vlyap_taichi.trajectory import equilibrium_2dof, trajectories

    check_arch(arch, threads)
    vx_as = "colour" if vx_as == "color" else vx_as
    if vx_as not in VX_AS:
        fail(f"unknown --vx-as '{vx_as}'; choose one of: {', '.join(VX_AS)}")
    if vx_as != "none" and dof == 2:
        fail("vx is fixed in the 2-DOF model; --vx-as colour/axis needs --dof 3 or 5")
    _src, _ov, mp = resolve_params(dof, road, vehicle, params_file, set_, vx0, delta, v_eps)
    nsteps = api.validate_times(t_end, dt, 1)
    if not 2 <= samples <= MAX_SAMPLES:
        fail(f"--samples must be between 2 and {MAX_SAMPLES}, got {samples}")
    if nvy * nw > MAX_TRAJECTORIES and nvy >= 2 and nw >= 2:
        fail(f"{nvy} x {nw} = {nvy * nw} trajectories is more than a readable portrait ({MAX_TRAJECTORIES} at most)")
    fig_path = out if out is not None else Path(f"phase-{dof}dof-{road}{'-zoom' if zoom else ''}.png")
    plotting.figure_format(fig_path)
    check_writable(fig_path)
    init_backend(arch, threads, "phase")

    eq = equilibrium_2dof(mp.vector()) if mp.vx > 0 else None
    if eq is None or mp.delta == 0.0:
        eq_xy = (0.0, 0.0)
        label = "straight driving (0, 0)" + (", any vx" if dof != 2 else "")
        if eq is None and mp.delta != 0.0:
            label += f"; no 2-DOF steady turn at δf = {mp.delta:g} rad"
    else:
        eq_xy = (float(eq[0]), float(eq[1]))
        label = f"{'2-DOF ' if dof != 2 else ''}steady turn ({eq_xy[0]:.3g} m/s, {eq_xy[1]:.3g} rad/s)"
    if zoom:
        vy_r = parse_range(vy_range, "vy-range") if vy_range else (eq_xy[0] - ZOOM_HALF[0], eq_xy[0] + ZOOM_HALF[0])
        w_r = parse_range(w_range, "w-range") if w_range else (eq_xy[1] - ZOOM_HALF[1], eq_xy[1] + ZOOM_HALF[1])
    else:
        vy_r = parse_range(vy_range or "-10:10", "vy-range")
        w_r = parse_range(w_range or "-1:1", "w-range")
    grid = Grid(vy_r, w_r, nvy, nw)
    model = VEHICLE_MODELS[dof]
    x0 = full_states(grid.points(), model.n, vx0, mp)
    every = max(1, -(-nsteps // (samples - 1)))
    tr = trajectories(model, x0, mp.vector(), t_end=t_end, dt=dt, every=every)
    xlim, ylim = plotting.phase_limits(tr.states, vy_r, w_r, grow=1.2 if zoom else 1.5)
    meta = {"model": {"dof": dof}, "road": mp.road.name, "mu": mp.road.mu, "vehicle": mp.vehicle.name,
            "vx0": vx0, "delta": mp.delta, "t_end": t_end, "dt": dt, "method": "rk4-rho"}  # fmt: skip
    title = "Phase portrait" + (" near the equilibrium" if zoom else "") + ": " + plotting.run_title(meta)
    fig = plotting.phase_figure(
        tr.states, title=title, equilibrium=eq_xy, equilibrium_label=label, xlim=xlim, ylim=ylim, vx_as=vx_as
    )
    plotting.save_figure(fig, fig_path)
    escaped = int(np.sum(tr.status != 0))
    log(
        f"vlyap phase: {x0.shape[0]} trajectories of {t_end:g} s, {escaped} left the finite range "
        f"(|x| > 1e8), equilibrium {label} -> {fig_path}"
    )
