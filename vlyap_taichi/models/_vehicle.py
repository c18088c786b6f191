"""Shared pieces of the single-track vehicle models: parameter access, axle forces, lane helpers.

Lane form (see ``vlyap_taichi.engine.lanes``): a model's ``*_lanes`` function takes the states of W
points as a ``ti.Matrix`` (n, W) (row a = state component a of every lane) and their parameters
as (N_PARAMS, W), and returns f as (n, W) and J as (n*n, W) (row a*n + b = dJ_ab of every lane).
The :class:`~vlyap_taichi.models.base.Model` derives the one-point ``(x, p) -> (f, J)`` function
from it, so both paths run the same arithmetic.
"""

from typing import Any

import taichi as ti

from ..engine.lanes import part, stack
from ..params import PARAM_INDEX as I
from ..params import PARAM_NAMES
from ..tyres import combined_weight, magic_formula, slip_ratio

N_PARAMS = len(PARAM_NAMES)


@ti.func
def rows_div(G, c):
    """The block G (k, W) with every row divided lane-wise by c (W)."""
    return ti.Matrix.rows([G[r, :] / c for r in ti.static(range(G.n))])


#: parameter indices (B, C, D, E) of the magic formula per direction and axle (front = True)
_LAT = {front: tuple(I[k + ("f" if front else "r") + "y"] for k in "BCDE") for front in (True, False)}
_LON = {front: tuple(I[k + ("f" if front else "r") + "x"] for k in "BCDE") for front in (True, False)}


@ti.func
def lateral_force(alpha, p: ti.template(), front: ti.template(), equal_tests: ti.template() = False):
    """Steady-state axle lateral force F_s0 [N] and dF/dalpha [N/rad] (eq. 4, lateral coefficients)."""
    k = ti.static(_LAT[front])
    return magic_formula(alpha, p[k[0], :], p[k[1], :], p[k[2], :], p[k[3], :], equal_tests)


@ti.func
def longitudinal_force(kappa, p: ti.template(), front: ti.template(), equal_tests: ti.template() = False):
    """Steady-state axle longitudinal force F_l0 [N] and dF/dkappa [N] (eq. 4, longitudinal)."""
    k = ti.static(_LON[front])
    return magic_formula(kappa, p[k[0], :], p[k[1], :], p[k[2], :], p[k[3], :], equal_tests)


# Sparse gradients (the 5-DOF model): a gradient over the state is a Python list of n lane vectors,
# None where it is zero at every state (a slip angle does not depend on the wheel speeds, the rear
# slip ratio only on vx and wr), so no instruction is spent on those products; the values are the
# dense ones (a sum's other terms in the same order). 5-DOF fixed-step RK4 1.10x faster, with
# J Q's zeros (Model.jacobian_zeros) 1.17x (benchmarks/README.md). These helpers run as plain
# Python at trace time. A ti.func binds such a list with ``x = ti.static(...)``: a plain
# assignment would declare a Taichi variable for each None (``expr_init``).


def gscale(c: Any, g: list) -> list:
    """c g entry by entry; None (a structural zero) stays None."""
    return [None if e is None else c * e for e in g]


def gdense(g: list, zero: Any) -> list:
    """The entries of g with each structural zero (None) as ``zero``."""
    return [zero if e is None else e for e in g]


def gadd(g: list, h: list, sign: float = 1.0) -> list:
    """g + h (``sign`` -1: g - h) entry by entry, a None entry a structural zero left out."""
    out = []
    for a, b in zip(g, h, strict=True):
        if b is None:
            out.append(a)
        elif a is None:
            out.append(b if sign > 0 else -b)
        else:
            out.append(a + b if sign > 0 else a - b)
    return out


@ti.func
def combined_axle_forces(alpha, dalpha: ti.template(), kappa, dkappa: ti.template(), p: ti.template(),
                         front: ti.template(), equal_tests: ti.template() = False):  # fmt: skip
    """(F_l [N], grad F_l, F_s [N], grad F_s) of one axle under combined slip (eqs. 4 and 8);
    gradients w.r.t. the 5-DOF state [vy, w, vx, wf, wr] as sparse lists (:func:`gscale`), from
    those of alpha and kappa."""
    Fs0, dFs0 = lateral_force(alpha, p, front, equal_tests)
    Fl0, dFl0 = longitudinal_force(kappa, p, front, equal_tests)
    Gx, dGx_da, dGx_dk = combined_weight(alpha, kappa, p[I["rx1"], :], p[I["rx2"], :])
    Gy, dGy_dk, dGy_da = combined_weight(kappa, alpha, p[I["ry1"], :], p[I["ry2"], :])
    Fl = Fl0 * Gx
    Fs = Fs0 * Gy
    cl_k = dFl0 * Gx + Fl0 * dGx_dk
    cl_a = Fl0 * dGx_da
    cs_a = dFs0 * Gy + Fs0 * dGy_da
    cs_k = Fs0 * dGy_dk
    dFl = ti.static(gadd(gscale(cl_k, dkappa), gscale(cl_a, dalpha)))
    dFs = ti.static(gadd(gscale(cs_a, dalpha), gscale(cs_k, dkappa)))
    return Fl, dFl, Fs, dFs


@ti.func
def magic_formulas(xs: ti.template(), p: ti.template(), sets: ti.template(), equal_tests: ti.template() = False):
    """[(Y_k [N], dY_k/dx_k)] of eq. (4) at xs[k] with the coefficients sets[k] (indices of B, C, D,
    E), as one stacked call (:func:`~vlyap_taichi.engine.lanes.stack`): the bits of one call each
    (``equal_tests``: the form of sincos's quadrant decisions, same values)."""
    W = ti.static(xs[0].n)
    coef = [stack([p[c[j], :] for c in ti.static(sets)]) for j in ti.static(range(4))]
    Y, dY = magic_formula(stack(xs), coef[0], coef[1], coef[2], coef[3], equal_tests)
    return [(part(Y, k, W), part(dY, k, W)) for k in ti.static(range(len(xs)))]


@ti.func
def lateral_forces(af, ar, p: ti.template(), equal_tests: ti.template() = False):
    """(F_s0 [N], dF/dalpha [N/rad]) of the front, then of the rear axle (eq. 4, lateral), in one
    stacked call."""
    mf = magic_formulas([af, ar], p, ti.static((_LAT[True], _LAT[False])), equal_tests)
    return mf[0][0], mf[0][1], mf[1][0], mf[1][1]


@ti.func
def lateral_forces_apart(af, ar, p: ti.template(), equal_tests: ti.template() = False):
    """:func:`lateral_forces` in one call per axle (the same bits)."""
    Fsf, kf = lateral_force(af, p, True, equal_tests)
    Fsr, kr = lateral_force(ar, p, False, equal_tests)
    return Fsf, kf, Fsr, kr


#: the switching surfaces of eq. (7), in this order: v_xf = 0 (the sgn(v_xf) factor) and vx = 0
#: (sgn(v_xr) = sgn(vx) and the low-speed floor's sgn(vx)); f jumps across each where delta != 0
S_FRONT, S_SPEED = 0, 1


@ti.func
def front_speed(vy, w, vx, p: ti.template()):
    """v_xf [m/s], the front wheel's speed along its own axis (eq. 6)."""
    return vx * p[I["cos_d"], :] + (vy + p[I["lf"], :] * w) * p[I["sin_d"], :]


@ti.func
def on_positive_side(g, p: ti.template(), k: ti.template()):
    """Lane mask [-]: whether f takes the g >= 0 side of switch k. The step loop may append one row
    per switch to the parameter matrix (+1 or -1: the side it froze for the step; 0: none); without
    the row, or where it is 0, the side is the sign of g (sgn(0) = +1), as in eq. (7)."""
    pos = g >= 0.0
    if ti.static(p.n > N_PARAMS + k):
        m = p[N_PARAMS + k, :]
        pos = ti.select(m == 0.0, pos, m > 0.0)
    return pos


def jumps_where_steered(params: Any) -> Any:
    """The cases (rows of a NumPy parameter array) whose f jumps across eq. (7)'s switches: delta != 0."""
    return params[:, I["sin_d"]] != 0.0


@ti.func
def switches_planar(vy, w, vx, p: ti.template()):
    """g = [v_xf, vx] [m/s] of eq. (7)'s switches at the states (vy, w, vx) and the lanes where f
    jumps across them (delta != 0; at delta = 0 v_xf = vx and the two jumps cancel)."""
    return ti.Matrix.rows([front_speed(vy, w, vx, p), vx]), ti.select(p[I["sin_d"], :] != 0.0, 1, 0)


__all__ = [
    "S_FRONT",
    "S_SPEED",
    "front_speed",
    "jumps_where_steered",
    "on_positive_side",
    "switches_planar",
    "N_PARAMS",
    "I",
    "lateral_force",
    "longitudinal_force",
    "combined_axle_forces",
    "gadd",
    "gdense",
    "gscale",
    "lateral_forces",
    "lateral_forces_apart",
    "magic_formulas",
    "slip_ratio",
    "rows_div",
]
