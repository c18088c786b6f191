"""``vlyap sweep``: parameter studies over delta_f, vx0, road, DOF and vehicle (resumable)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from .app import app
from .common import EXIT_INTERRUPTED, check_arch, fail, init_backend, log, progress_printer, require
from .options import (
    opt_arch,
    opt_delta,
    opt_dof,
    opt_dt,
    opt_initial_frame,
    opt_log_base,
    opt_method,
    opt_nvy,
    opt_nw,
    opt_out_dir,
    opt_params,
    opt_quiet,
    opt_refine,
    opt_renorm,
    opt_road,
    opt_saltation,
    opt_scheduler,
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
def sweep(
    delta: str = opt_delta(sweep=True),
    vx0: str = opt_vx0(sweep=True),
    road: str = opt_road(sweep=True),
    dof: str = opt_dof(sweep=True),
    vehicle: str = opt_vehicle(sweep=True),
    params_file: Path | None = opt_params(),
    set_: list[str] = opt_set(),
    vy_range: str = opt_vy_range(),
    w_range: str = opt_w_range(),
    nvy: int = opt_nvy(),
    nw: int = opt_nw(),
    t_end: float = opt_t_end(),
    dt: float | None = opt_dt(),
    renorm: int = opt_renorm(),
    method: str | None = opt_method(),
    v_eps: float = opt_v_eps(),
    log_base: str = opt_log_base(),
    initial_frame: str = opt_initial_frame(),
    saltation: bool = opt_saltation(),
    refine: int = opt_refine(),
    refine_param: str | None = typer.Option(
        None,
        "--refine-param",
        metavar="PARAM:TOL",
        help="Bisect PARAM (delta or vx0) where the stable area falls to zero between neighbouring values, "
        "adding cases until every such jump is bracketed to TOL; the brackets go to meta['critical']. [default: none]",
    ),
    out: Path = opt_out_dir("vlyap-sweep", "created; rerun to resume"),
    restart: bool = typer.Option(
        False, "--restart", help="Discard the sweep already in --out (its manifest, cases, dataset, figures) first."
    ),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
    chunk_cases: int | None = typer.Option(
        None, "--chunk-cases", help="Cases per kernel launch. [default: from the memory and the backend]"
    ),
    scheduler: str | None = opt_scheduler(),
    netcdf: bool = typer.Option(False, "--netcdf", help="Also write DIR/sweep.nc through xarray (needs [xarray])."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Write the figures into DIR/figures."),
    quiet: bool = opt_quiet(),
) -> None:
    """Sweep the cartesian product of the given values, each case a full vy-w grid, all cases of
    one DOF in one kernel launch; print per-case stability metrics and write DIR/sweep.npz."""
    from vlyap_taichi import sweep as sw
    from vlyap_taichi.grid import Grid, parse_range
    from vlyap_taichi.params import parse_set_options

    check_arch(arch, threads)
    if chunk_cases is not None and chunk_cases < 1:
        fail(f"--chunk-cases must be >= 1, got {chunk_cases}")
    if params_file is not None and not params_file.is_file():
        fail(f"parameter file not found: {params_file}")
    grid = Grid(parse_range(vy_range, "vy-range"), parse_range(w_range, "w-range"), nvy, nw)
    spec = sw.make_spec(
        dof=dof, road=road, vehicle=str(params_file) if params_file is not None else vehicle, vx0=vx0, delta=delta,
        grid=grid, t_end=t_end, dt=dt, renorm=renorm, method=method, log_base=log_base,
        initial_frame=initial_frame, v_eps=v_eps, overrides=parse_set_options(set_), refine=refine,
        refine_param=refine_param, saltation=saltation,
    )  # fmt: skip
    if netcdf:
        require("xarray", "--netcdf")
    if scheduler is not None:
        require("distributed", "--scheduler")
    target = sw.SweepDir.open(out, spec, restart=restart)  # refuses a mismatched or unwritable DIR before any work
    if scheduler is None:
        init_backend(arch, threads, "sweep")

    t0 = time.perf_counter()
    bar = progress_printer(quiet, "sweep", unit="cases")
    try:
        runner = sw.run_refine_param if spec.refine_param else sw.run_sweep
        res = runner(
            spec, target, arch=arch, threads=threads, chunk_cases=chunk_cases, scheduler=scheduler, netcdf=netcdf,
            progress=bar, log=log,
        )  # fmt: skip
    except KeyboardInterrupt:
        getattr(bar, "close", lambda: None)()  # end the bar's line
        done = len(target.done_cases()) if target.path.is_dir() else 0
        log(
            f"vlyap sweep: interrupted; {done} of {len(target.spec.cases)} cases are stored in {out}; "
            "rerun the same command to compute the rest"
        )
        raise typer.Exit(EXIT_INTERRUPTED) from None
    ds = res.dataset
    print(format_table(ds))
    written = [str(res.path)]
    if netcdf:
        written.append(str(out / sw.NETCDF))
    if figures:
        from vlyap_taichi import sweep_plots

        written += [str(p) for p in sweep_plots.write_figures(ds, out / "figures")]
    log(
        f"vlyap sweep: {len(target.spec.cases)} cases ({len(res.computed)} computed, {len(res.reused)} reused), "
        f"kernel {res.kernel_s:.2f} s, wall {time.perf_counter() - t0:.2f} s [{', '.join(ds.meta['arch'])}] "
        f"-> {', '.join(written)}"
    )


def format_table(ds) -> str:
    """Per-case metrics, one row per case, then where the stable region disappears."""
    import numpy as np

    from vlyap_taichi.sweep import CASE_DIMS

    m = ds.meta
    unit = m["exponent_unit"]
    shape = ds["stable_area"].shape
    head = (
        f"{'vehicle':<16} {'dof':>3} {'road':<5} {'vx0':>6} {'delta':>8} {'stable_area':>11} {'stable%':>7} "
        f"{'LLE_in':>9} {'LLE_out':>9} {'sum_in':>9} {'sum_out':>9} {'failed':>6}"
    )
    units = (
        f"{'':<16} {'':>3} {'':<5} {'m/s':>6} {'rad':>8} {'m/s*rad/s':>11} {'%':>7} "
        f"{unit:>9} {unit:>9} {unit:>9} {unit:>9} {'points':>6}"
    )
    bound = ds["stable_area_bound"] if "stable_area_bound" in ds else None
    if bound is not None:  # a refined sweep: the area of the cells still mixed, and the points computed
        head += f" {'area_bound':>10} {'computed%':>9}"
        units += f" {'m/s*rad/s':>10} {'%':>9}"
    rows = [head, units]
    for idx in np.ndindex(*shape):
        veh, dof, road, vx, de = (ds[d][i] for d, i in zip(CASE_DIMS, idx, strict=True))
        rows.append(
            f"{str(veh):<16} {int(dof):>3} {str(road):<5} {vx:>6g} {de:>8.4g} {ds['stable_area'][idx]:>11.4g} "
            f"{100 * ds['stable_fraction'][idx]:>7.2f} {ds['lle_median_stable'][idx]:>9.4g} "
            f"{ds['lle_median_unstable'][idx]:>9.4g} {ds['lsum_median_stable'][idx]:>9.4g} "
            f"{ds['lsum_median_unstable'][idx]:>9.4g} {int(ds['n_failed'][idx]):>6}"
        )
        if bound is not None:
            share = 100 * ds["n_computed"][idx] / m["points_per_case"]
            rows[-1] += f" {bound[idx]:>10.3g} {share:>9.1f}"
    if shape[-1] > 1:
        for idx in np.ndindex(*shape[:-1]):
            veh, dof, road, vx = (ds[d][i] for d, i in zip(CASE_DIMS[:-1], idx, strict=True))
            v, last = ds["delta_vanish"][idx], ds["delta_last_stable"][idx]
            if np.isfinite(v):
                what = f"stable region gone at delta = {v:.4g} rad (last stable at {last:.4g} rad)"
            elif ds["n_stable"][idx].any():
                what = "the stable region does not disappear in the delta range"
            else:
                what = "no stable point at any delta"
            rows.append(f"# {veh} {int(dof)}-DOF {road} vx0 = {vx:g} m/s: {what}")
    for b in m.get("critical", []):
        other = "vx0" if b["param"] == "delta" else "delta"
        at = f"vx0 = {b['vx0']:g} m/s" if other == "vx0" else f"delta = {b['delta']:.6g} rad"
        unit = "rad" if b["param"] == "delta" else "m/s"
        rows.append(
            f"# critical {b['param']}: {b['vehicle']} {b['dof']}-DOF {b['road']} {at}: "
            f"{b['lower']:.6g} < {b['param']}* <= {b['upper']:.6g} {unit} (width {b['upper'] - b['lower']:.3g})"
        )
    return "\n".join(rows)
