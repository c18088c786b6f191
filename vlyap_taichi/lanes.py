"""The fixed-step Lyapunov kernel with W points per thread in SIMD lanes (issue 8).

Layout: the W points of one thread are the columns of every local matrix: states (n, W),
tangent frames (n*n, W) (row r*n + c holds Q[r, c] of every lane), parameters (n_params, W),
Jacobians (n*n, W). The model's ``rhs_jac_lanes`` and the tyre functions are branch-free, so
each operation is one instruction over the W lanes (LLVM's SLP vectoriser packs them into AVX
registers) and the W independent dependency chains hide the latency of divisions and
polynomials. Per point the state and frame arithmetic is the same as in the one-point kernel of
:mod:`vlyap_taichi.lyapunov` (the same model code), whose semantics (status, fail step,
diagnostics) this kernel reproduces lane by lane; points that fail stop updating while their
lane-mates go on. The logs of the Gram-Schmidt norms are summed differently: the norms are
multiplied and one inline ln taken per LOG_EVERY renormalisations (no libm call in the loop),
the product still pending at the end of a launch kept in ``pend`` (``LyapunovRun`` adds its ln
in ``snapshot``), so chunked launches give bitwise the same exponents as one launch.

Only the fixed-step RK4 uses lanes; the adaptive method (each point its own sub-steps) keeps the
one-point kernel.
"""

from collections.abc import Callable
from typing import Any

import taichi as ti

from .elementary import log

#: points per thread, per state dimension (measured in benchmarks/README.md)
LANES = {2: 8, 3: 8, 5: 4}
DEFAULT_LANES = 4
#: Gram-Schmidt norms are multiplied and their ln taken once per LOG_EVERY renormalisations; the
#: product still pending at the end of a launch is kept in LyapunovRun's ``pend`` array
LOG_EVERY = 8
_SAFE_LO, _SAFE_HI = 1e-100, 1e100
_DBL_MAX = 1.7976931348623157e308


def lanes_for(n: int) -> int:
    """Points per thread for a model of dimension n."""
    return LANES.get(n, DEFAULT_LANES)


@ti.func
def lane_sum(terms: ti.template()):
    """The sum of a static list of lane vectors, left to right."""
    acc = terms[0]
    for k in ti.static(range(1, len(terms))):
        acc = acc + terms[k]
    return acc


def make_rk4_step_lanes(rhs_lanes: Callable[..., Any], n: int, W: int) -> Callable[..., Any]:
    """A ``ti.func`` ``(X, Q, P, h) -> (X1, Q1, trace_integral)``: one classical RK4 step of W points."""
    nn = n * n

    @ti.func
    def tangent_product(JJ: ti.template(), Qs: ti.template()):
        """K = J Q lane by lane: (n*n, W) x (n*n, W) -> (n*n, W) (variational equation of eq. 9)."""
        return ti.Matrix.rows(
            [
                lane_sum([JJ[a * n + c, :] * Qs[c * n + b, :] for c in ti.static(range(n))])
                for a in ti.static(range(n))
                for b in ti.static(range(n))
            ]
        )

    @ti.func
    def rk4_step_lanes(X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.f64):
        """One RK4 step [s] of x' = f(x), Q' = J(x) Q for W lanes; four (f, J) evaluations."""
        Xs = X
        Qs = Q
        dX = ti.Matrix.zero(ti.f64, n, W)
        dQ = ti.Matrix.zero(ti.f64, nn, W)
        tr = ti.Vector.zero(ti.f64, W)
        for stage in range(4):
            F, JJ = rhs_lanes(Xs, P)
            K = tangent_product(JJ, Qs)
            wgt = 1.0 / 6.0
            if stage == 1 or stage == 2:
                wgt = 1.0 / 3.0
            dX += wgt * F
            dQ += wgt * K
            tr += wgt * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
            c = 0.5 * h
            if stage >= 2:
                c = h
            Xs = X + c * F
            Qs = Q + c * K
        return X + h * dX, Q + h * dQ, h * tr

    return rk4_step_lanes


def make_gram_schmidt_lanes(n: int, W: int) -> Callable[..., Any]:
    """A ``ti.func`` ``Q (n*n, W) -> (Q orthonormal, norms (n, W))``: modified Gram-Schmidt per lane."""

    nn = n * n

    @ti.func
    def gram_schmidt_lanes(Q: ti.template()):
        """Modified Gram-Schmidt on the columns of each lane's frame; the n norms per lane."""
        R = [Q[i, :] for i in ti.static(range(nn))]  # row r*n + c = Q[r, c] of every lane
        norms = [Q[0, :] for _ in ti.static(range(n))]
        for j in ti.static(range(n)):
            nrm = ti.sqrt(lane_sum([R[r * n + j] * R[r * n + j] for r in ti.static(range(n))]))
            norms[j] = nrm
            inv = 1.0 / nrm
            for r in ti.static(range(n)):
                R[r * n + j] = R[r * n + j] * inv
            for k in ti.static(range(j + 1, n)):
                dot = lane_sum([R[r * n + j] * R[r * n + k] for r in ti.static(range(n))])
                for r in ti.static(range(n)):
                    R[r * n + k] = R[r * n + k] - dot * R[r * n + j]
        return ti.Matrix.rows(R), ti.Matrix.rows(norms)

    return gram_schmidt_lanes


def build_advance_lanes(model: Any, W: int) -> Any:
    """The chunk kernel of :func:`vlyap_taichi.lyapunov.advance_kernel` for the fixed-step RK4, W
    points per thread: the one-point kernel's arguments plus ``pend`` (N, n), the products of
    Gram-Schmidt norms not yet in ``acc`` (1 initially; ln(pend) belongs to the exponents)."""
    n = model.n
    nn = n * n
    P = model.n_params
    vi = model.speed_index
    step = make_rk4_step_lanes(model.rhs_jac_lanes, n, W)
    gram_schmidt = make_gram_schmidt_lanes(n, W)
    big = 1e300

    @ti.kernel
    def advance_lanes(
        x: ti.types.ndarray(dtype=ti.f64, ndim=2),
        Q: ti.types.ndarray(dtype=ti.f64, ndim=3),
        acc: ti.types.ndarray(dtype=ti.f64, ndim=2),
        trace: ti.types.ndarray(dtype=ti.f64, ndim=1),
        status: ti.types.ndarray(dtype=ti.i32, ndim=1),
        fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1),
        steps_done: ti.types.ndarray(dtype=ti.i32, ndim=1),
        diag_f: ti.types.ndarray(dtype=ti.f64, ndim=2),
        diag_i: ti.types.ndarray(dtype=ti.i64, ndim=2),
        params: ti.types.ndarray(dtype=ti.f64, ndim=2),
        case: ti.types.ndarray(dtype=ti.i32, ndim=1),
        step0: ti.i32,
        nsteps: ti.i32,
        dt: ti.f64,
        renorm: ti.i32,
        zmax: ti.f64,
        max_sub: ti.i32,
        pend: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ):
        N = x.shape[0]
        ti.loop_config(block_dim=1)
        for t in range((N + W - 1) // W):
            idx = ti.Vector([ti.min(t * W + lane, N - 1) for lane in ti.static(range(W))], ti.i32)
            alive = ti.Vector([status[idx[lane]] == 0 and t * W + lane < N for lane in ti.static(range(W))], ti.i32)
            if alive.sum() > 0:
                Pm = ti.Matrix(
                    [[params[case[idx[lane]], k] for lane in ti.static(range(W))] for k in ti.static(range(P))]
                )
                X = ti.Matrix([[x[idx[lane], a] for lane in ti.static(range(W))] for a in ti.static(range(n))])
                Qm = ti.Matrix(
                    [[Q[idx[lane], r // n, r % n] for lane in ti.static(range(W))] for r in ti.static(range(nn))]
                )
                lg = ti.Matrix([[acc[idx[lane], a] for lane in ti.static(range(W))] for a in ti.static(range(n))])
                prod = ti.Matrix([[pend[idx[lane], a] for lane in ti.static(range(W))] for a in ti.static(range(n))])
                tr = ti.Vector([trace[idx[lane]] for lane in ti.static(range(W))])
                vmin = ti.Vector([diag_f[idx[lane], 0] for lane in ti.static(range(W))])
                hmin = ti.Vector([diag_f[idx[lane], 1] for lane in ti.static(range(W))])
                flips = ti.Vector([diag_i[idx[lane], 0] for lane in ti.static(range(W))], ti.i64)
                nrk = ti.Vector([diag_i[idx[lane], 1] for lane in ti.static(range(W))], ti.i64)
                failed_at = ti.Vector([-1 for _ in ti.static(range(W))], ti.i32)
                done = ti.Vector.zero(ti.i32, W)
                for s in range(nsteps):
                    X1, Q1, dtr = step(X, Qm, Pm, dt)
                    ok = alive
                    for a in ti.static(range(n)):
                        ok &= ti.abs(X1[a, :]) <= big
                    if (step0 + s + 1) % renorm == 0:
                        Qn, nrm = gram_schmidt(Q1)
                        for a in ti.static(range(n)):
                            ok &= (nrm[a, :] > 0.0) & (nrm[a, :] <= _DBL_MAX)  # i.e. ln(norm) finite
                        Q1 = Qn
                        # products of the norms, ln taken once per LOG_EVERY renormalisations (by the global
                        # count, so chunking is invisible) or first whenever a factor or the product of an
                        # advancing lane leaves [_SAFE_LO, _SAFE_HI] (a product of two such never overflows)
                        early = False
                        for a in ti.static(range(n)):
                            f, q = nrm[a, :], prod[a, :]
                            out = (f < _SAFE_LO) | (f > _SAFE_HI) | (q < _SAFE_LO) | (q > _SAFE_HI)
                            early |= (ok & out).sum() > 0
                        if early:
                            lg += log(prod)
                            prod = ti.Matrix.one(ti.f64, n, W)
                        prod = ti.Matrix.rows(
                            [ti.select(ok, prod[a, :] * nrm[a, :], prod[a, :]) for a in ti.static(range(n))]
                        )
                        if ((step0 + s + 1) // renorm) % LOG_EVERY == 0:
                            lg += log(prod)
                            prod = ti.Matrix.one(ti.f64, n, W)
                    failed_at = ti.select(alive & (ok == 0), step0 + s, failed_at)
                    if ti.static(vi >= 0):
                        flips += ti.cast(ok & ((X1[vi, :] >= 0.0) != (X[vi, :] >= 0.0)), ti.i64)
                        vmin = ti.select(ok, ti.min(vmin, ti.abs(X1[vi, :])), vmin)
                    X = ti.Matrix.rows([ti.select(ok, X1[a, :], X[a, :]) for a in ti.static(range(n))])
                    Qm = ti.Matrix.rows([ti.select(ok, Q1[r, :], Qm[r, :]) for r in ti.static(range(nn))])
                    tr = ti.select(ok, tr + dtr, tr)
                    hmin = ti.select(ok, ti.min(hmin, dt), hmin)
                    nrk += ti.cast(ok, ti.i64)
                    done += ok
                    alive = ok
                    if alive.sum() == 0:
                        break
                for lane in ti.static(range(W)):
                    if t * W + lane < N and status[idx[lane]] == 0:
                        i = idx[lane]
                        for a in ti.static(range(n)):
                            x[i, a] = X[a, lane]
                            acc[i, a] = lg[a, lane]
                            pend[i, a] = prod[a, lane]
                        for r in ti.static(range(nn)):
                            Q[i, r // n, r % n] = Qm[r, lane]
                        trace[i] = tr[lane]
                        steps_done[i] += done[lane]
                        diag_f[i, 0] = vmin[lane]
                        diag_f[i, 1] = hmin[lane]
                        diag_i[i, 0] = flips[lane]
                        diag_i[i, 1] = nrk[lane]
                        if failed_at[lane] >= 0:
                            status[i] = 1
                            fail_step[i] = failed_at[lane]

    return advance_lanes
