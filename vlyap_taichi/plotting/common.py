"""What every figure of :mod:`vlyap_taichi.plotting` shares: colours, the checks of the figure
options, the run title, the vy-w axes helpers, and writing a figure to a file.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no display, no
global backend switch) and rendered by Agg; :func:`save_figure` writes them atomically, and PNGs
carry no software tag, so the same figure gives the same bytes.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure

from ..result import atomic_write_bytes

FIGURE_FORMATS = ("png", "pdf", "svg")
DEFAULT_CMAP = "viridis"
FAILED_COLOR = "#ff00ff"  # magenta: in none of the default sequential maps
HIDDEN_COLOR = "0.85"  # light grey background shows through masked (below-threshold) cells
DPI = 110
VY_LABEL = "initial lateral velocity vy [m/s]"
W_LABEL = "initial yaw rate ω [rad/s]"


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


# ---------------------------------------------------------------------------------------------
# Figure, axes and colour helpers
# ---------------------------------------------------------------------------------------------


def new_figure(figsize: tuple[float, float]) -> Figure:
    """An empty figure at :data:`DPI` with constrained layout and an Agg canvas."""
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def value_norm(values: np.ma.MaskedArray) -> Normalize:
    """The colour scale over the values shown (0..1 when none is; widened by 1 when all are equal)."""
    finite = values.compressed()
    norm = Normalize(float(finite.min()), float(finite.max())) if finite.size else Normalize(0.0, 1.0)
    if norm.vmin == norm.vmax:
        norm = Normalize(norm.vmin - 0.5, norm.vmax + 0.5)
    return norm


#: grids of more cells than this are drawn as one image: a mesh of one polygon per cell would
#: take minutes and gigabytes (a 7000 x 7000 grid), the image is resampled to the figure's pixels
MESH_CELLS_MAX = 1_000_000


def draw_grid(ax: Any, x: np.ndarray, y: np.ndarray, values: np.ndarray, **kw: Any) -> Any:
    """Draw values (nx, ny) on the uniform grid x (nx,), y (ny,), one cell per value centred on
    its point (a mesh up to :data:`MESH_CELLS_MAX` cells, an image beyond); returns the mappable."""
    if values.size <= MESH_CELLS_MAX:
        return ax.pcolormesh(x, y, values.T, shading="nearest", **kw)
    hx, hy = 0.5 * (x[-1] - x[0]) / max(len(x) - 1, 1), 0.5 * (y[-1] - y[0]) / max(len(y) - 1, 1)
    extent = (x[0] - hx, x[-1] + hx, y[0] - hy, y[-1] + hy)
    return ax.imshow(values.T, origin="lower", extent=extent, aspect="auto", interpolation="nearest", **kw)


def draw_failed_cells(ax: Any, x: np.ndarray, y: np.ndarray, failed: np.ndarray) -> None:
    """Paint the failed cells of a grid map in :data:`FAILED_COLOR` (nothing when none failed)."""
    if failed.sum():
        fmask = np.ma.masked_array(np.ones(failed.shape), mask=~failed)
        draw_grid(ax, x, y, fmask, cmap=ListedColormap([FAILED_COLOR]), vmin=0, vmax=1)


def label_vy_w(ax: Any) -> None:
    """The axis labels of the plane of initial states."""
    ax.set_xlabel(VY_LABEL)
    ax.set_ylabel(W_LABEL)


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
