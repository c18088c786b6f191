"""`vlyap converge`: the same case at the chosen setting and a 4x finer one, compared per point."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from .app import (
    app,
    case_settings,
    check_arch,
    check_writable,
    init_backend,
    log,
    npz_path,
    opt_arch,
    opt_delta,
    opt_dof,
    opt_dt,
    opt_initial_frame,
    opt_log_base,
    opt_method,
    opt_nvy,
    opt_nw,
    opt_params,
    opt_points,
    opt_renorm,
    opt_road,
    opt_set,
    opt_t_end,
    opt_threads,
    opt_v_eps,
    opt_vehicle,
    opt_vx0,
    opt_vy_range,
    opt_w_range,
)


@app.command()
def converge(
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
    out: Path | None = typer.Option(
        None, "--out", metavar="FILE.npz", help="Result file. [default: vlyap-converge-<dof>dof-<road>.npz]"
    ),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
) -> None:
    """Run a case at the chosen setting and at a 4x finer one (dt/4; rk4-rho also zmax/4) and report,
    per point and in summary, the change of the largest exponent and of the exponent sum; writes the
    coarse result with d_lle, d_lsum_rel, converged arrays and a PNG map of the changes."""
    from vlyap_taichi import api, plotting

    check_arch(arch, threads)
    case, n_points = case_settings(
        dof, road, vehicle, params_file, set_, vx0, delta, v_eps, vy_range, w_range, nvy, nw, points, t_end, dt,
        renorm, method, log_base, initial_frame,
    )  # fmt: skip
    out_path = npz_path(out, f"vlyap-converge-{dof}dof-{road}.npz")
    check_writable(out_path)
    init_backend(arch, threads, "converge")
    log(f"vlyap converge: {n_points} points at the chosen and the 4x finer setting ...")
    t0 = time.perf_counter()
    coarse, _fine, s = api.converge(**case, arch=arch, threads=threads)
    coarse.save(out_path)
    fig_path = out_path.with_suffix(".png")
    data = plotting.map_data(coarse, panels=("d_lle", "d_lsum"))
    plotting.save_figure(plotting.map_figure(data, cmap="magma"), fig_path)
    print(json.dumps({k: v for k, v in s.items() if k != "fine_setting"}, indent=1))
    log(
        f"vlyap converge: {100 * s['share_converged']:.1f} % of {s['n_points']} points converged "
        f"(|dLLE| <= {s['lle_tol']:g}: {100 * s['share_lle_within']:.1f} %, |dsum|/|sum| <= {s['sum_tol_rel']:g}: "
        f"{100 * s['share_sum_within']:.1f} %), {s['n_failed']} failed, came to rest "
        f"{100 * s['share_came_to_rest']:.1f} %, wall {time.perf_counter() - t0:.1f} s -> {out_path} + {fig_path}"
    )
