"""The per-point accumulator layout of the step loop and the pieces both of its drivers share.

Each point's float and integer accumulators are rows of two arrays (columns below) that the chunk
kernel loads into its lanes and stores back, so launches continue each other; the Gram-Schmidt
norms are multiplied and one ln taken per LOG_EVERY renormalisations (fewer ln calls; the same
exponents whatever the chunking), and lanes whose state or norms leave the finite numbers are
cleared from the ones that advance.
"""

from typing import Any

import taichi as ti

from ..elementary import log

#: Gram-Schmidt norms are multiplied and their ln taken once per LOG_EVERY renormalisations
LOG_EVERY = 8
_SAFE_LO, _SAFE_HI = 1e-100, 1e100
_DBL_MAX = 1.7976931348623157e308

#: per-point float columns: n-wide blocks, then single columns (n = the model's dimension)
F_ACC, F_GS, F_ZCOL, F_PEND = 0, 1, 2, 3  # blocks: logs (or quadrature), GS logs, max |rq| h, pending norms
F_TRACE, F_VMIN, F_HMIN, F_HPREV, F_HCROSS = 0, 1, 2, 3, 4  # after the blocks
N_SINGLE_F = 5
#: per-point integer columns (the status has an array of its own: the driver reads it every launch),
#: then one column per switch of the model: the side frozen at the last step's end (+1/-1, 0 none);
#: I_NREST counts the sub-steps taken at rest on the exact propagator, I_STILL is 1 while the
#: point is at rest (its last sub-step left the state bitwise unchanged)
I_FAIL, I_DONE, I_FLIPS, I_NRK, I_NLAND, I_NSWITCH, I_NREST, I_STILL = range(8)
N_INT = 8
#: run-time integer settings (C_SALT: land on the model's switches and apply saltation, 0 or 1)
C_STEP0, C_NSTEPS, C_RENORM, C_MAXSUB, C_NBIS, C_SALT = range(6)
N_CFG_I = 6
#: run-time float settings before the stepper's constants
C_DT, C_BIG = 0, 1
N_CFG_F = 2


def float_columns(n: int) -> int:
    """Width of the per-point float array of an n-state model."""
    return 4 * n + N_SINGLE_F


def int_columns(model: Any) -> int:
    """Width of the per-point integer array of a model."""
    return N_INT + model.n_switches


def block(n: int, k: int) -> int:
    """First column of the n-wide block ``k`` (F_ACC, F_GS, F_ZCOL, F_PEND)."""
    return k * n


def single(n: int, k: int) -> int:
    """Column of the single value ``k`` (F_TRACE, F_VMIN, F_HMIN, F_HPREV, F_HCROSS)."""
    return 4 * n + k


@ti.func
def multiply_in(lg: ti.template(), prod: ti.template(), nrm: ti.template(), ok: ti.template()):
    """The norms of the lanes ``ok`` multiplied into ``prod`` (in place), ln(prod) added to ``lg``
    first, in every lane, where a factor or the product of an advancing lane leaves [1e-100, 1e100]
    (a product of two such never overflows)."""
    n = ti.static(nrm.n)
    early = False
    for a in ti.static(range(n)):
        f, q = nrm[a, :], prod[a, :]
        out = (f < _SAFE_LO) | (f > _SAFE_HI) | (q < _SAFE_LO) | (q > _SAFE_HI)
        early |= (ok & out).sum() > 0
    if early:
        lg += log(prod)
        prod.fill(1.0)
    for a in ti.static(range(n)):
        for lane in ti.static(range(nrm.m)):
            prod[a, lane] = ti.select(ok[lane], prod[a, lane] * nrm[a, lane], prod[a, lane])


@ti.func
def multiply_norms(lg: ti.template(), prod: ti.template(), nrm: ti.template(), ok: ti.template(), flush):
    """Accumulate ln of Gram-Schmidt norms as products, in place: the norms of the lanes ``ok`` are
    multiplied into ``prod``; ln(prod) goes to ``lg`` when ``flush``, or first whenever a factor or
    the product of an advancing lane leaves [1e-100, 1e100] (a product of two such never
    overflows). In place, not returned: the copies a returned pair costs left part of the loop
    scalar (measured: 5-DOF fixed RK4 1.2x slower)."""
    multiply_in(lg, prod, nrm, ok)
    if flush:
        lg += log(prod)
        prod.fill(1.0)


@ti.func
def multiply_norms_lanes(lg: ti.template(), prod: ti.template(), nrm: ti.template(), ok: ti.template(),
                         flush: ti.template()):  # fmt: skip
    """:func:`multiply_norms` with a flush per lane: ln(prod) goes to ``lg`` in the lanes ``flush``
    (for lanes that count their steps apart); the early flush of every lane as there."""
    multiply_in(lg, prod, nrm, ok)
    if flush.sum() > 0:
        L = log(prod)
        for a in ti.static(range(nrm.n)):
            for lane in ti.static(range(nrm.m)):
                lg[a, lane] = ti.select(flush[lane], lg[a, lane] + L[a, lane], lg[a, lane])
                prod[a, lane] = ti.select(flush[lane], 1.0, prod[a, lane])


@ti.func
def put_cols(a: ti.template(), pt: ti.template(), live: ti.template(), c0: ti.template(), A: ti.template()):
    """Store the lane matrix A (k, W) into a[pt[lane], c0 + r] for the lanes that are ``live``."""
    for lane in ti.static(range(pt.n)):
        if live[lane]:
            for r in ti.static(range(A.n)):
                a[pt[lane], c0 + r] = A[r, lane]


@ti.func
def clear_nonfinite_states(ok: ti.template(), X: ti.template(), big: ti.f64):
    """Clear ``ok`` (in place) in the lanes where a state component is not finite or exceeds
    ``big`` in magnitude."""
    for a in ti.static(range(X.n)):
        ok &= ti.abs(X[a, :]) <= big


@ti.func
def clear_nonfinite_norms(ok: ti.template(), nrm: ti.template()):
    """Clear ``ok`` (in place) in the lanes where a Gram-Schmidt norm has no finite ln."""
    for a in ti.static(range(nrm.n)):
        ok &= (nrm[a, :] > 0.0) & (nrm[a, :] <= _DBL_MAX)
