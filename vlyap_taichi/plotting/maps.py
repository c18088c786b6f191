"""Exponent heat maps over the plane of initial states (vy, ω): the two-panel map of one result
(``vlyap run`` / ``plot`` / ``converge``) and the multi-panel maps of the paper's figures (roads
or snapshot times side by side, with the stable-region boundary).

Each figure has a *data* function (:func:`map_data`, :func:`panel_data`) returning exactly what
is drawn, so tests can check that re-drawing a saved result (``vlyap plot``) shows the same
numbers as the run's own figure. Draws only; never computes exponents.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..refine import display_fill
from ..result import Result
from .common import (
    DEFAULT_CMAP,
    FAILED_COLOR,
    HIDDEN_COLOR,
    PlotError,
    check_cmap,
    check_threshold,
    draw_failed_cells,
    draw_grid,
    label_vy_w,
    new_figure,
    run_title,
    value_norm,
)

BOUNDARY_COLOR = "white"


@dataclass
class Panel:
    """One heat map: the masked values drawn and what was hidden."""

    key: str  # 'lle' or 'lsum'
    label: str  # colour-bar label (with unit)
    values: np.ma.MaskedArray  # masked where failed or below the threshold
    threshold: float | None
    hidden: np.ndarray  # bool: finite but below the threshold


@dataclass
class MapData:
    """Everything an exponent-map figure draws, as arrays (grid results: (nvy, nw); points: (N,))."""

    is_grid: bool
    x: np.ndarray  # vy [m/s]: grid coordinates (nvy,) or the points' initial vy (N,)
    y: np.ndarray  # w [rad/s]: grid coordinates (nw,) or the points' initial w (N,)
    failed: np.ndarray
    panels: list[Panel]
    unit: str
    title: str
    meta: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def n_failed(self) -> int:
        return int(self.failed.sum())


#: alternative panel sets: key -> (array name, colour-bar label with {unit})
PANELS = {
    "lle": ("lle", "largest Lyapunov exponent λ1 [{unit}]"),
    "lsum": ("lsum", "sum of Lyapunov exponents Σλi [{unit}]"),
    "asymptotic": ("lle_slope", "asymptotic λ1: slope of T·λ1(T) over [T/2, T] [{unit}]"),
    "d_lle": ("log10_abs_d_lle", "log10 |Δλ1| vs the 4x finer setting [log10 {unit}]"),
    "d_lsum": ("log10_d_lsum_rel", "log10 |ΔΣλ| / |Σλ| vs the 4x finer setting [-]"),
}


def map_data(
    result: Result,
    *,
    lle_min: float | None = None,
    lsum_min: float | None = None,
    panels: tuple[str, ...] = ("lle", "lsum"),
) -> MapData:
    """The two panels (largest exponent, exponent sum) of a result, masked where a point failed
    or where its value lies below ``lle_min`` / ``lsum_min`` (the paper's -30 / -300 views).

    ``panels`` picks other maps from :data:`PANELS` (``("asymptotic", "lsum")`` for
    ``vlyap plot --asymptotic``; ``("d_lle", "d_lsum")`` for ``vlyap converge``). A sum-only
    result has the sum panel alone."""
    check_threshold(lle_min, "--lle-min")
    check_threshold(lsum_min, "--lsum-min")
    meta = result.meta
    unit = str(meta.get("exponent_unit", "1/s"))
    failed = np.asarray(result.failed, dtype=bool)
    if result.is_grid:
        x, y = np.asarray(result["vy"], float), np.asarray(result["w"], float)
    else:
        x0 = np.asarray(result["x0"], float)
        x, y = x0[..., 0].ravel(), x0[..., 1].ravel()
    thresholds: tuple[float | None, ...] = (lle_min, lsum_min)
    if meta.get("sum_only") and panels == ("lle", "lsum"):
        if lle_min is not None:
            raise PlotError("--lle-min needs the largest exponent, which a sum-only result does not have")
        panels, thresholds = ("lsum",), (lsum_min,)
    out_panels = []
    for which, thr in zip(panels, thresholds[: len(panels)], strict=True):
        key, label = PANELS[which][0], PANELS[which][1].format(unit=unit)
        if meta.get("sum_only") and key == "lsum":
            label = label.replace(" [", " = time average of tr J [", 1)
        if key.startswith("log10_"):
            src = {"log10_abs_d_lle": "d_lle", "log10_d_lsum_rel": "d_lsum_rel"}[key]
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.log10(np.maximum(np.abs(np.asarray(result[src], dtype=float)), 1e-16))
        elif key not in result:
            raise PlotError(f"this result has no '{key}' array (made by an older vlyap?)")
        else:
            v = np.asarray(result[key], dtype=float)
        if not result.is_grid:
            v = v.ravel()
        elif "computed" in result and meta.get("refine"):
            v = display_fill(v, np.asarray(result["computed"], bool), int(meta["refine"]["levels"]))
        bad = failed.reshape(v.shape) | ~np.isfinite(v)
        hidden = ~bad & (v < thr) if thr is not None else np.zeros(v.shape, bool)
        out_panels.append(Panel(key, label, np.ma.masked_array(v, mask=bad | hidden), thr, hidden))
    shape = out_panels[0].values.shape
    return MapData(result.is_grid, x, y, failed.reshape(shape), out_panels, unit, run_title(meta), meta)


def refine_note(ref: dict[str, Any]) -> str:
    """The legend line of a refined run's heat map: what was computed and what is display fill."""
    return (
        f"refined {ref['levels']} levels: {ref['n_computed']} of {ref['n_equivalent']} points computed; "
        "the others drawn from their cell's computed corners (display only)"
    )


def map_figure(data: MapData | Result, *, cmap: str = DEFAULT_CMAP, **mask: float | None) -> Figure:
    """Heat maps side by side over the vy-w plane: largest exponent and exponent sum (the sum
    alone for a sum-only result)."""
    if isinstance(data, Result):
        data = map_data(data, **mask)
    check_cmap(cmap)
    k = len(data.panels)
    fig = new_figure((6.25 * k + (1.0 if k == 1 else 0.0), 5.6))
    axes = np.atleast_1d(fig.subplots(1, k))
    for ax, panel in zip(axes, data.panels, strict=True):
        ax.set_facecolor(HIDDEN_COLOR)
        vals = panel.values
        norm = value_norm(vals)
        if data.is_grid:
            mesh = draw_grid(ax, data.x, data.y, vals, cmap=cmap, norm=norm)
            draw_failed_cells(ax, data.x, data.y, data.failed)
            ax.set_xlim(data.x[0] - 0.5 * (data.x[1] - data.x[0]), data.x[-1] + 0.5 * (data.x[-1] - data.x[-2]))
            ax.set_ylim(data.y[0] - 0.5 * (data.y[1] - data.y[0]), data.y[-1] + 0.5 * (data.y[-1] - data.y[-2]))
        else:
            ok = ~vals.mask if np.ndim(vals.mask) else np.ones(vals.shape, bool)
            mesh = ax.scatter(data.x[ok], data.y[ok], c=vals.data[ok], cmap=cmap, norm=norm, s=18)
            if panel.hidden.any():
                ax.scatter(data.x[panel.hidden], data.y[panel.hidden], color=HIDDEN_COLOR, s=18, edgecolors="0.5")
            if data.n_failed:
                ax.scatter(data.x[data.failed], data.y[data.failed], color=FAILED_COLOR, marker="x", s=24)
            ax.set_facecolor("white")
            ax.margins(0.08)
        fig.colorbar(mesh, ax=ax, label=panel.label)
        label_vy_w(ax)
        ax.set_title(panel.label.split(" [")[0], fontsize=10)
        handles = [Patch(facecolor=FAILED_COLOR, edgecolor="k", label=f"failed points: {data.n_failed}")]
        if panel.threshold is not None:
            handles.append(
                Patch(
                    facecolor=HIDDEN_COLOR,
                    edgecolor="k",
                    label=f"below {panel.threshold:g} {data.unit} (hidden): {int(panel.hidden.sum())}",
                )
            )
        # below the axes, so that no cell is hidden behind it
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, frameon=False)
    fig.suptitle(data.title, fontsize=10)
    if data.is_grid and data.meta.get("refine"):
        fig.supxlabel(refine_note(data.meta["refine"]), fontsize=8)
    return fig


# ---------------------------------------------------------------------------------------------
# Multi-panel maps (the paper's figures: roads side by side, snapshots side by side)
# ---------------------------------------------------------------------------------------------


@dataclass
class MapItem:
    """One panel of :func:`maps_figure`: ``key`` ('lle', 'lsum' or 'asymptotic') of ``result``,
    hiding values below ``threshold``, under the panel title ``title``."""

    result: Result
    key: str
    title: str
    threshold: float | None = None


def panel_data(item: MapItem) -> tuple[MapData, Panel]:
    """The data drawn in one panel (the masked values, what was hidden, the failed points)."""
    other = "lsum" if item.key != "lsum" else "lle"
    data = map_data(item.result, lle_min=item.threshold, panels=(item.key, other))
    return data, data.panels[0]


def stable_mask(result: Result) -> np.ndarray | None:
    """The outcome label's stable region as a bool grid, or None without labels."""
    if "outcome" not in result:
        return None
    return np.asarray(result["outcome"]) == 0


def maps_figure(
    items: list[MapItem], *, suptitle: str, cmap: str = DEFAULT_CMAP, boundary: bool = True, ncols: int | None = None
) -> Figure:
    """Grid heat maps side by side over the same vy-w axes, each with its own colour bar (with
    unit), failed points in magenta, hidden (below-threshold) cells grey, and the outcome label's
    stable-region boundary as a contour line."""
    from matplotlib.lines import Line2D

    check_cmap(cmap)
    if not items or not all(it.result.is_grid for it in items):
        raise PlotError("maps_figure needs grid results")
    ncols = ncols or len(items)
    nrows = -(-len(items) // ncols)
    fig = new_figure((6.0 * ncols + 0.5, 5.0 * nrows + 0.9))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, sharey=True)).ravel()
    for ax, item in zip(axes, items, strict=False):
        data, panel = panel_data(item)
        ax.set_facecolor(HIDDEN_COLOR)
        norm = value_norm(panel.values)
        mesh = draw_grid(ax, data.x, data.y, panel.values, cmap=cmap, norm=norm)
        draw_failed_cells(ax, data.x, data.y, data.failed)
        handles: list[Any] = [Patch(facecolor=FAILED_COLOR, edgecolor="k", label=f"failed: {data.n_failed}")]
        st = stable_mask(item.result)
        if boundary and st is not None and st.any() and not st.all():
            ax.contour(data.x, data.y, st.T.astype(float), levels=[0.5], colors=BOUNDARY_COLOR, linewidths=1.6)
            ax.contour(data.x, data.y, st.T.astype(float), levels=[0.5], colors="k", linewidths=0.6)
            handles.append(Line2D([], [], color="k", lw=1.2, label="stable-region boundary (outcome)"))
        if panel.threshold is not None:
            handles.append(
                Patch(facecolor=HIDDEN_COLOR, edgecolor="k",
                      label=f"< {panel.threshold:g} {data.unit} (hidden): {int(panel.hidden.sum())}")
            )  # fmt: skip
        dx, dy = data.x[1] - data.x[0], data.y[1] - data.y[0]
        ax.set_xlim(data.x[0] - 0.5 * dx, data.x[-1] + 0.5 * dx)
        ax.set_ylim(data.y[0] - 0.5 * dy, data.y[-1] + 0.5 * dy)
        fig.colorbar(mesh, ax=ax, label=panel.label)
        label_vy_w(ax)
        ax.tick_params(labelleft=True, labelbottom=True)
        ax.set_title(item.title, fontsize=9)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=7.5,
                  frameon=False)  # fmt: skip
    for ax in axes[len(items) :]:
        ax.set_visible(False)
    fig.suptitle(suptitle, fontsize=10)
    return fig
