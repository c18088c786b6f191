"""Figures from results: exponent heat maps and phase portraits. Draws only; never computes exponents.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no display, no
global backend switch), rendered by Agg and written atomically. Each figure has a *data* function
(:func:`map_data`) returning exactly what is drawn, so tests can check that re-drawing a saved
result (``vlyap plot``) shows the same numbers as the run's own figure.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from .result import Result, atomic_write_bytes

FIGURE_FORMATS = ("png", "pdf", "svg")
DEFAULT_CMAP = "viridis"
FAILED_COLOR = "#ff00ff"  # magenta: in none of the default sequential maps
HIDDEN_COLOR = "0.85"  # light grey background shows through masked (below-threshold) cells
DPI = 110


class PlotError(ValueError):
    """Invalid figure settings (one-line message)."""


def check_cmap(name: str) -> str:
    """Refuse an unknown matplotlib colour-map name."""
    if name not in colormaps:
        raise PlotError(
            f"unknown colour map '{name}'; use a matplotlib colour-map name, e.g. viridis, magma, cividis, coolwarm"
        )
    return name


def check_threshold(value: float | None, option: str) -> float | None:
    if value is not None and not math.isfinite(value):
        raise PlotError(f"{option} must be a finite number, got {value}")
    return value


def figure_format(path: str | Path) -> str:
    """The file format from a figure path's suffix (png, pdf or svg)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise PlotError(
            f"unsupported figure format '{Path(path).suffix or '(none)'}' for {path}; "
            f"choose one of: {', '.join('.' + f for f in FIGURE_FORMATS)}"
        )
    return suffix


# ---------------------------------------------------------------------------------------------
# Exponent maps
# ---------------------------------------------------------------------------------------------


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


def run_title(meta: dict[str, Any]) -> str:
    """'3-DOF (paper eq. (2)...), road high (mu = 1), vehicle sedan / vx0 = ..., delta_f = ..., T, dt'."""
    model = meta.get("model", {})
    dof = model.get("dof", "?")
    road = meta.get("road", "?")
    mu = meta.get("mu")
    mu_s = f" (μ = {mu:g})" if isinstance(mu, (int, float)) else ""
    line1 = f"{dof}-DOF model, road {road}{mu_s}, vehicle {meta.get('vehicle', '?')}"
    line2 = (
        f"vx0 = {meta.get('vx0', float('nan')):g} m/s, δf = {meta.get('delta', float('nan')):g} rad, "
        f"T = {meta.get('t_end', float('nan')):g} s, dt = {meta.get('dt', float('nan')):g} s, "
        f"{meta.get('method', '?')}"
    )
    v_eps = meta.get("v_eps")
    if isinstance(v_eps, (int, float)) and v_eps > 0:
        line2 += f", v_eps = {v_eps:g} m/s"
    return f"{line1}\n{line2}"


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
    panels: tuple[str, str] = ("lle", "lsum"),
) -> MapData:
    """The two panels (largest exponent, exponent sum) of a result, masked where a point failed
    or where its value lies below ``lle_min`` / ``lsum_min`` (the paper's -30 / -300 views).

    ``panels`` picks other maps from :data:`PANELS` (``("asymptotic", "lsum")`` for
    ``vlyap plot --asymptotic``; ``("d_lle", "d_lsum")`` for ``vlyap converge``)."""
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
    out_panels = []
    for which, thr in zip(panels, (lle_min, lsum_min), strict=True):
        key, label = PANELS[which][0], PANELS[which][1].format(unit=unit)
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
        bad = failed.reshape(v.shape) | ~np.isfinite(v)
        hidden = ~bad & (v < thr) if thr is not None else np.zeros(v.shape, bool)
        out_panels.append(Panel(key, label, np.ma.masked_array(v, mask=bad | hidden), thr, hidden))
    shape = out_panels[0].values.shape
    return MapData(result.is_grid, x, y, failed.reshape(shape), out_panels, unit, run_title(meta), meta)


def map_figure(data: MapData | Result, *, cmap: str = DEFAULT_CMAP, **mask: float | None) -> Figure:
    """Two heat maps side by side over the vy-w plane: largest exponent and exponent sum."""
    if isinstance(data, Result):
        data = map_data(data, **mask)
    check_cmap(cmap)
    fig = Figure(figsize=(12.5, 5.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    failed_cmap = ListedColormap([FAILED_COLOR])
    for ax, panel in zip(axes, data.panels, strict=True):
        ax.set_facecolor(HIDDEN_COLOR)
        vals = panel.values
        finite = vals.compressed()
        norm = Normalize(*(float(finite.min()), float(finite.max()))) if finite.size else Normalize(0.0, 1.0)
        if norm.vmin == norm.vmax:
            norm = Normalize(norm.vmin - 0.5, norm.vmax + 0.5)
        if data.is_grid:
            mesh = ax.pcolormesh(data.x, data.y, vals.T, cmap=cmap, norm=norm, shading="nearest")
            if data.n_failed:
                fmask = np.ma.masked_array(np.ones(data.failed.shape), mask=~data.failed)
                ax.pcolormesh(data.x, data.y, fmask.T, cmap=failed_cmap, shading="nearest", vmin=0, vmax=1)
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
        ax.set_xlabel("initial lateral velocity vy [m/s]")
        ax.set_ylabel("initial yaw rate ω [rad/s]")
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
    return fig


# ---------------------------------------------------------------------------------------------
# Multi-panel maps (the paper's figures: roads side by side, snapshots side by side)
# ---------------------------------------------------------------------------------------------

BOUNDARY_COLOR = "white"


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
    fig = Figure(figsize=(6.0 * ncols + 0.5, 5.0 * nrows + 0.9), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, sharey=True)).ravel()
    failed_cmap = ListedColormap([FAILED_COLOR])
    for ax, item in zip(axes, items, strict=False):
        data, panel = panel_data(item)
        ax.set_facecolor(HIDDEN_COLOR)
        finite = panel.values.compressed()
        norm = Normalize(float(finite.min()), float(finite.max())) if finite.size else Normalize(0.0, 1.0)
        if norm.vmin == norm.vmax:
            norm = Normalize(norm.vmin - 0.5, norm.vmax + 0.5)
        mesh = ax.pcolormesh(data.x, data.y, panel.values.T, cmap=cmap, norm=norm, shading="nearest")
        if data.n_failed:
            fmask = np.ma.masked_array(np.ones(data.failed.shape), mask=~data.failed)
            ax.pcolormesh(data.x, data.y, fmask.T, cmap=failed_cmap, shading="nearest", vmin=0, vmax=1)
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
        ax.set_xlabel("initial lateral velocity vy [m/s]")
        ax.set_ylabel("initial yaw rate ω [rad/s]")
        ax.tick_params(labelleft=True, labelbottom=True)
        ax.set_title(item.title, fontsize=9)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=7.5,
                  frameon=False)  # fmt: skip
    for ax in axes[len(items) :]:
        ax.set_visible(False)
    fig.suptitle(suptitle, fontsize=10)
    return fig


def linear_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line y = a x + b over the finite pairs: (a, b, R²)."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2 or np.ptp(x) == 0:
        return float("nan"), float("nan"), float("nan")
    a, b = np.polyfit(x, y, 1)
    ss_res = float(np.sum((y - (a * x + b)) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return float(a), float(b), 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")


@dataclass
class ScatterItem:
    """One panel of :func:`scatter_fit_figure`: y against x over the points, coloured by ``stable``."""

    x: np.ndarray
    y: np.ndarray
    xlabel: str
    ylabel: str
    title: str
    stable: np.ndarray | None = None


def scatter_fit_figure(items: list[ScatterItem], *, suptitle: str) -> Figure:
    """Scatter plots side by side with the least-squares line and R² written on each (Fig. 4)."""
    fig = Figure(figsize=(6.0 * len(items), 5.4), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, len(items))).ravel()
    for ax, it in zip(axes, items, strict=True):
        x, y = np.asarray(it.x, float).ravel(), np.asarray(it.y, float).ravel()
        ok = np.isfinite(x) & np.isfinite(y)
        st = np.asarray(it.stable, bool).ravel() if it.stable is not None else np.zeros(x.shape, bool)
        ax.scatter(x[ok & ~st], y[ok & ~st], s=7, color="C1", alpha=0.7, label="unstable (spun round)")
        ax.scatter(x[ok & st], y[ok & st], s=7, color="C0", alpha=0.7, label="stable (outcome)")
        a, b, r2 = linear_fit(x, y)
        if math.isfinite(a):
            xs = np.array([x[ok].min(), x[ok].max()])
            sign = "+" if b >= 0 else "−"
            ax.plot(xs, a * xs + b, "k-", lw=1.2, label=f"least squares: y = {a:.4g} x {sign} {abs(b):.4g}")
            ax.text(0.04, 0.95, f"R² = {r2:.5f}\nslope {a:.4g}, intercept {b:.4g}\n{int(ok.sum())} points",
                    transform=ax.transAxes, va="top", fontsize=9, bbox=dict(facecolor="white", alpha=0.85))  # fmt: skip
        ax.set_xlabel(it.xlabel)
        ax.set_ylabel(it.ylabel)
        ax.set_title(it.title, fontsize=9)
        ax.legend(loc="lower right", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(suptitle, fontsize=10)
    return fig


# ---------------------------------------------------------------------------------------------
# Phase portraits
# ---------------------------------------------------------------------------------------------


def phase_figure(
    states: np.ndarray,
    *,
    title: str,
    equilibrium: tuple[float, float] = (0.0, 0.0),
    equilibrium_label: str = "straight driving (0, 0)",
    xlim: tuple[float, float] | None = None,
    ylim: tuple[float, float] | None = None,
    vx_as: str = "none",
    arrows: bool = True,
    fig: Figure | None = None,
    ax: Any = None,
) -> Figure:
    """Trajectories ``states`` (N, nsamples, n) in the vy-w plane: start points (o), end points (x),
    the equilibrium (star), one direction arrow per trajectory; ``vx_as`` 'colour' colours the
    lines by vx (state 2), 'axis' draws vy-w-vx in 3-D.

    With ``fig`` and ``ax`` given (a 2-D axes of ``fig``; 3-D axes for 'axis'), draws into that
    panel and uses ``title`` as the panel's title (multi-panel figures such as Fig. 6)."""
    from matplotlib.collections import LineCollection

    if vx_as not in ("none", "colour", "axis"):
        raise PlotError(f"unknown --vx-as '{vx_as}'; choose one of: none, colour, axis")
    if vx_as != "none" and states.shape[-1] < 3:
        raise PlotError("vx is fixed in the 2-DOF model; --vx-as colour/axis needs --dof 3 or 5")
    panel = ax is not None
    if fig is None:
        fig = Figure(figsize=(8.0, 6.4), dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
    vy, w = states[..., 0], states[..., 1]
    last = np.array([_last_finite(tr) for tr in states[..., :2]])
    if vx_as == "axis":
        ax = ax if panel else fig.add_subplot(projection="3d")
        vx = states[..., 2]
        for i in range(states.shape[0]):
            ax.plot(vy[i], w[i], vx[i], lw=0.7, color="C0", alpha=0.8)
        ax.scatter(vy[:, 0], w[:, 0], vx[:, 0], color="k", s=8, label="start points")
        lv = np.array([_last_finite(tr) for tr in states[..., :3]])
        ax.scatter(lv[:, 0], lv[:, 1], lv[:, 2], color="C3", marker="x", s=14, label="end points")
        ax.set_zlabel("longitudinal velocity vx [m/s]")
        ax.plot([equilibrium[0]] * 2, [equilibrium[1]] * 2, [np.nanmin(vx), np.nanmax(vx)], "r--", lw=1.5,
                label=equilibrium_label)  # fmt: skip
        if xlim:
            ax.set_xlim(*xlim)
        if ylim:
            ax.set_ylim(*ylim)
    else:
        ax = ax if panel else fig.add_subplot()
        if vx_as == "colour":
            vx = states[..., 2]
            norm = Normalize(float(np.nanmin(vx)), float(np.nanmax(vx)))
            segs = [np.stack([vy[i], w[i]], axis=1) for i in range(states.shape[0])]
            pieces = [np.stack([s[:-1], s[1:]], axis=1) for s in segs]
            lc = LineCollection(np.concatenate(pieces), cmap="plasma", norm=norm, lw=0.9)
            lc.set_array(np.concatenate([0.5 * (v[:-1] + v[1:]) for v in vx]))
            ax.add_collection(lc)
            fig.colorbar(lc, ax=ax, label="longitudinal velocity vx [m/s]")
            line_color = "0.3"
        else:
            for i in range(states.shape[0]):
                ax.plot(vy[i], w[i], lw=0.8, color="C0", alpha=0.85)
            line_color = "C0"
        ax.plot(vy[:, 0], w[:, 0], "o", color="k", ms=3, label="start points")
        ax.plot(last[:, 0], last[:, 1], "x", color="C3", ms=4, label="end points")
        if xlim:
            ax.set_xlim(*xlim)
        if ylim:
            ax.set_ylim(*ylim)
        if arrows:
            _direction_arrows(ax, states[..., :2], line_color)
        ax.plot(*equilibrium, "*", color="red", ms=15, mec="k", label=equilibrium_label, zorder=5)
    ax.set_xlabel("lateral velocity vy [m/s]")
    ax.set_ylabel("yaw rate ω [rad/s]")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.85)
    if panel:
        ax.set_title(title, fontsize=9)
    else:
        fig.suptitle(title, fontsize=10)
    return fig


def _last_finite(tr: np.ndarray) -> np.ndarray:
    ok = np.all(np.isfinite(tr), axis=1)
    return tr[np.nonzero(ok)[0][-1]] if ok.any() else np.full(tr.shape[1], np.nan)


def _direction_arrows(ax: Any, paths: np.ndarray, color: str) -> None:
    """One arrow per trajectory, at a third of its visible arc length, pointing along the motion."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    sx, sy = (x1 - x0) or 1.0, (y1 - y0) or 1.0
    for p in paths:
        ok = np.all(np.isfinite(p), axis=1) & (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        q = p[ok]
        if len(q) < 3:
            continue
        d = np.hypot(np.diff(q[:, 0]) / sx, np.diff(q[:, 1]) / sy)
        s = np.concatenate([[0.0], np.cumsum(d)])
        if s[-1] < 0.02:  # barely moves in view: no arrow
            continue
        k = int(np.searchsorted(s, s[-1] / 3.0))
        k = min(max(k, 0), len(q) - 2)
        j = k + 1
        while j < len(q) - 1 and np.hypot((q[j, 0] - q[k, 0]) / sx, (q[j, 1] - q[k, 1]) / sy) < 0.01:
            j += 1
        ax.annotate(
            "", xy=tuple(q[j]), xytext=tuple(q[k]),
            arrowprops=dict(arrowstyle="-|>", color=color, lw=0.8, mutation_scale=10),
        )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------


def figure_bytes(fig: Figure, fmt: str = "png") -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata={"Software": None} if fmt == "png" else None)
    return buf.getvalue()


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write a figure atomically (temporary file, then rename); the format follows the suffix."""
    path = Path(path)
    atomic_write_bytes(path, figure_bytes(fig, figure_format(path)))
    return path


def phase_limits(
    states: np.ndarray, vy_range: tuple[float, float], w_range: tuple[float, float], grow: float = 1.5
) -> tuple[tuple[float, float], tuple[float, float]]:
    """View of a phase portrait: the start box widened to the trajectories' finite extent, but at
    most ``grow`` times the box (so diverging trajectories run off the figure instead of
    squeezing it)."""
    lims = []
    for k, (lo, hi) in enumerate((vy_range, w_range)):
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        v = states[..., k]
        v = v[np.isfinite(v)]
        a, b = (float(v.min()), float(v.max())) if v.size else (lo, hi)
        a, b = max(min(a, lo), c - grow * h), min(max(b, hi), c + grow * h)
        pad = 0.03 * (b - a)
        lims.append((a - pad, b + pad))
    return lims[0], lims[1]
