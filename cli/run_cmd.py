"""`vlyap run`: the Lyapunov spectrum of every point of a grid (or a points file), its result file and figure."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from .app import app
from .common import (
    EXIT_INTERRUPTED,
    check_arch,
    check_range_option,
    check_writable,
    fail,
    init_backend,
    log,
    npz_path,
    progress_printer,
    require,
)
from .options import (
    CASE,
    Options,
    expand_groups,
    group,
    opt_arch,
    opt_cmap,
    opt_figure,
    opt_lle_min,
    opt_lsum_min,
    opt_out_result,
    opt_quiet,
    opt_refine,
    opt_scheduler,
    opt_threads,
)
from .settings import case_settings


@app.command()
@expand_groups
def run(
    opts: Options = group(*CASE),
    check: bool = typer.Option(
        False, "--check", help="Also rerun a sample of up to 64 points at the 4x finer setting and report the change."
    ),
    sum_only: bool = typer.Option(
        False,
        "--sum-only",
        help="Integrate the states alone (no tangent frame, no Gram-Schmidt) and report only the exponent "
        "sum, as the time average of tr J [1/s]; the result file lists the arrays it lacks.",
    ),
    refine: int = opt_refine(),
    out: Path | None = opt_out_result("vlyap-<dof>dof-<road>.npz"),
    figure: bool = opt_figure("the heat-map figure"),
    lle_min: float | None = opt_lle_min(),
    lsum_min: float | None = opt_lsum_min(),
    cmap: str = opt_cmap(),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
    scheduler: str | None = opt_scheduler(),
    quiet: bool = opt_quiet(),
) -> None:
    """Compute the Lyapunov spectrum of every point of a vy-w grid; write a result file and its figure."""
    from vlyap_taichi import api, memory, plotting

    check_arch(arch, threads)
    case, n_points = case_settings(opts)
    if sum_only and check:
        fail("--check compares the largest exponent, which --sum-only does not compute; drop one of them")
    if sum_only and lle_min is not None:
        fail("--lle-min needs the largest exponent, which --sum-only does not compute")
    if refine and opts.points is not None:
        fail("--refine needs a grid: scattered --points have no cells to split")
    what = f"{n_points} points"
    if case["grid"] is not None:
        from vlyap_taichi.refine import fine_grid

        fine = fine_grid(case["grid"], refine)
        what += f", refined {refine} levels to {fine.nvy} x {fine.nw}, one launch per level" if refine else ""
    check_range_option(lle_min, "--lle-min")
    check_range_option(lsum_min, "--lsum-min")
    plotting.check_cmap(cmap)
    dof, road = opts.dof, opts.road
    out_path = npz_path(out, f"vlyap-{dof}dof-{road}.npz")
    fig_path = out_path.with_suffix(".png")
    check_writable(out_path)
    if scheduler is not None:
        require("distributed", "--scheduler")
    # what cannot fit is refused before any work: the result in memory, then its file on the disk
    n_held = fine.nvy * fine.nw if refine else n_points
    plan = api.plan_run(dof, n_held, opts.t_end, case["dt"], sum_only=sum_only)
    memory.check_disk(out_path, plan.result_bytes)
    init_backend(arch, threads, "run")

    bar = progress_printer(quiet, f"{dof}-DOF {road}, {what}")
    reached = [0.0]

    def progress(t: float, total: float) -> None:
        reached[0] = t
        if bar is not None:
            bar(t, total)

    t0 = time.perf_counter()
    try:
        res = api.compute(
            **case, arch=arch, threads=threads, progress=progress, sum_only=sum_only, refine=refine,
            scheduler=scheduler, log=log,
        )  # fmt: skip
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
        getattr(bar, "close", lambda: None)()  # end the bar's line
        log(f"vlyap run: interrupted at t = {reached[0]:g} of {opts.t_end:g} s; no result written")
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
    key, name = ("lsum", "sum") if sum_only else ("lle", "LLE")
    finite = res[key][~res.failed]
    finite = finite[np.isfinite(finite)]
    unit = res.meta["exponent_unit"]
    rng = f"{name} {finite.min():.4g}..{finite.max():.4g} {unit}" if finite.size else f"no finite {name}"
    ref = res.meta.get("refine")
    if ref is not None:
        log(
            f"vlyap run: refined {ref['levels']} levels: {ref['n_computed']} of {ref['n_equivalent']} points computed "
            f"({100 * ref['share_computed']:.1f} %), stable area {ref['stable_area']:.4g} "
            f"+- {ref['stable_area_bound']:.3g}"
        )
    log(
        f"vlyap run: {res.meta['n_points']} points, {res.n_failed} failed, {rng}, "
        f"compile {res.meta['timings']['compile_s']:.2f} s, wall {wall:.2f} s "
        f"[{res.meta['arch']}] -> {written}"
    )
