"""vlyap: Lyapunov-exponent maps of nonlinear single-track vehicle models, in Taichi.

Quick use::

    import vlyap_taichi as vl
    res = vl.compute(dof=3, road="high")          # the paper's 81 x 51 grid, T = 100 s
    res["lle"], res["lsum"], res.meta["timings"]
"""

from __future__ import annotations

from . import backend  # noqa: F401  (sets Taichi's quiet environment before taichi is imported)
from ._version import __version__
from .api import compute, model_params
from .grid import FIG3_GRID, PAPER_GRID, Grid
from .result import Result, load, save

__all__ = ["__version__", "compute", "model_params", "Grid", "PAPER_GRID", "FIG3_GRID", "Result", "load", "save"]
