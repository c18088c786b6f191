"""`vlyap plot`: re-draw the heat-map figure of a saved result, without recomputing."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import app, check_range_option, check_writable, log


@app.command()
def plot(
    result: Path = typer.Argument(..., metavar="RESULT.npz", help="A result file written by `vlyap run`."),
    out: Path | None = typer.Option(
        None, "--out", metavar="FIG.png", help="Figure file (.png, .pdf or .svg). [default: RESULT.png]"
    ),
    lle_min: float | None = typer.Option(
        None,
        "--lle-min",
        help="Hide largest-exponent values below this [the result's unit: 1/s or bit/s]. [default: none]",
    ),
    lsum_min: float | None = typer.Option(
        None,
        "--lsum-min",
        help="Hide exponent-sum values below this [the result's unit: 1/s or bit/s], e.g. -30 or -300 as in the "
        "paper. [default: none]",
    ),
    cmap: str = typer.Option("viridis", "--cmap", help="Matplotlib colour map."),
    asymptotic: bool = typer.Option(
        False,
        "--asymptotic",
        help="Left panel: the asymptotic estimate of λ1 (slope of T·λ1(T) over [T/2, T]) instead of λ1(T).",
    ),
) -> None:
    """Re-draw the two heat maps (largest exponent, exponent sum) from a result file."""
    from vlyap_taichi import plotting
    from vlyap_taichi.result import load

    check_range_option(lle_min, "--lle-min")
    check_range_option(lsum_min, "--lsum-min")
    plotting.check_cmap(cmap)
    fig_path = out if out is not None else result.with_suffix(".png")
    plotting.figure_format(fig_path)
    res = load(result)
    check_writable(fig_path)
    panels = ("asymptotic", "lsum") if asymptotic else ("lle", "lsum")
    fig = plotting.map_figure(plotting.map_data(res, lle_min=lle_min, lsum_min=lsum_min, panels=panels), cmap=cmap)
    plotting.save_figure(fig, fig_path)
    log(f"vlyap plot: {result} -> {fig_path}")
