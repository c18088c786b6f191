"""The Lyapunov chunk kernels with W points per thread in SIMD lanes (issues 8 and 6).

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

The adaptive method (``rk4-rho``) has a lane kernel too, in which every lane chooses its own
sub-steps and moves through its own output steps (:func:`build_advance_lanes_adaptive`). It
takes products of norms as well: with an inline ln of every norm in its sub-step loop, LLVM left
about a third of the loop's arithmetic scalar (counted in the optimised IR: 361 scalar fmul
against 1), and the 3-DOF kernel ran 1.4x slower than fixed-step RK4 instead of 1.2x.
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


@ti.func
def gather_rows(a: ti.template(), pt: ti.template(), rows: ti.template()):
    """The lane matrix (rows, W) of a[pt[lane], r], r < rows, for a per-point array a (N, >= rows)."""
    return ti.Matrix([[a[pt[lane], r] for lane in ti.static(range(pt.n))] for r in ti.static(range(rows))])


@ti.func
def gather_col(a: ti.template(), pt: ti.template(), col: ti.template()):
    """The lane vector (W,) of a[pt[lane], col] for a per-point array a (N, > col)."""
    return ti.Vector([a[pt[lane], col] for lane in ti.static(range(pt.n))])


@ti.func
def gather(a: ti.template(), pt: ti.template()):
    """The lane vector (W,) of a[pt[lane]] for a per-point array a (N,)."""
    return ti.Vector([a[pt[lane]] for lane in ti.static(range(pt.n))])


@ti.func
def gather_frame(Q: ti.template(), pt: ti.template(), n: ti.template()):
    """The lane matrix (n*n, W) of the tangent frames Q[pt[lane]] (N, n, n), row r*n + c = Q[., r, c]."""
    return ti.Matrix([[Q[pt[lane], r // n, r % n] for lane in ti.static(range(pt.n))] for r in ti.static(range(n * n))])


@ti.func
def gather_params(params: ti.template(), case: ti.template(), pt: ti.template(), P: ti.template()):
    """The lane matrix (P, W) of each lane's parameter row params[case[pt[lane]]]."""
    return ti.Matrix([[params[case[pt[lane]], k] for lane in ti.static(range(pt.n))] for k in ti.static(range(P))])


@ti.func
def select_rows(mask: ti.template(), A: ti.template(), B: ti.template()):
    """Row by row, A's lanes where mask is set, else B's (A, B (rows, W), mask (W,))."""
    return ti.Matrix.rows([ti.select(mask, A[r, :], B[r, :]) for r in ti.static(range(A.n))])


def make_rk4_step_lanes(rhs_lanes: Callable[..., Any], n: int, W: int, speed_index: int = -1) -> Callable[..., Any]:
    """A ``ti.func`` ``(X, Q, P, h, adaptive, zmax, Sc, v_slow, rho_slow, t_cross, rho_min) -> (X1, Q1,
    trace_integral, h_used, rq)``: one classical RK4 step of W points. ``h`` is a scalar [s]
    (fixed step) or, with ``adaptive`` (static), each lane's remaining time in its output step
    (W,): each lane then takes h / ceil(h * rho / zmax) where h * rho > zmax, rho being the
    energy-scaled spectral-radius bound of :func:`spectral_bound_lanes` at its start state
    (scalings Sc), at least rho_slow while |vx| < min(v_slow, t_cross |dvx/dt|) (the low-speed
    floor of :class:`~vlyap_taichi.integrators.Integrator`) and at least the model's rho_min;
    ``rq`` (n, W) are the start frame's
    Rayleigh quotients q_j^T J q_j, as the one-point adaptive step computes."""
    nn = n * n
    vi = speed_index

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
    def spectral_bound_lanes(JJ: ti.template(), Sc: ti.template()):
        """min(||S J S^-1||_inf, ||S J S^-1||_1) [1/s] per lane; Sc[r*n + c] = s_r / s_c."""
        A = [ti.abs(JJ[k, :]) * Sc[k, :] for k in ti.static(range(nn))]
        rmax = lane_sum([A[c] for c in ti.static(range(n))])
        cmax = lane_sum([A[r * n] for r in ti.static(range(n))])
        for k in ti.static(range(1, n)):
            row = lane_sum([A[k * n + c] for c in ti.static(range(n))])
            col = lane_sum([A[r * n + k] for r in ti.static(range(n))])
            rmax = ti.select(row > rmax, row, rmax)  # select, not ti.max: measured faster here
            cmax = ti.select(col > cmax, col, cmax)
        return ti.select(cmax < rmax, cmax, rmax)

    @ti.func
    def axpy_rows(Y: ti.template(), c: ti.template(), F: ti.template()):
        """Y + c F row by row, c a scalar or one value per lane."""
        return ti.Matrix.rows([Y[r, :] + c * F[r, :] for r in ti.static(range(Y.n))])

    @ti.func
    def rk4_step_lanes(
        X: ti.template(),
        Q: ti.template(),
        P: ti.template(),
        h: ti.template(),
        adaptive: ti.template(),
        zmax: ti.f64,
        Sc: ti.template(),
        v_slow: ti.f64,
        rho_slow: ti.f64,
        t_cross: ti.f64,
        rho_min: ti.f64,
    ):
        """One RK4 step [s] of x' = f(x), Q' = J(x) Q for W lanes; four (f, J) evaluations."""
        Xs = X
        Qs = Q
        dX = ti.Matrix.zero(ti.f64, n, W)
        dQ = ti.Matrix.zero(ti.f64, nn, W)
        tr = ti.Vector.zero(ti.f64, W)
        hh = h
        rq = ti.Matrix.zero(ti.f64, n, W)
        for stage in range(4):
            F, JJ = rhs_lanes(Xs, P)
            K = tangent_product(JJ, Qs)
            if ti.static(adaptive):
                if stage == 0:
                    rho = spectral_bound_lanes(JJ, Sc)
                    # the floor of the bound per lane, applied by one select (two selects in a row
                    # left part of the loop scalar: 408 <2 x double> ops in the optimised IR against 52)
                    lowest = ti.Vector([rho_min for _ in ti.static(range(W))], ti.f64)
                    if ti.static(vi >= 0):
                        av = ti.abs(X[vi, :])
                        slow = (av < v_slow) & (av < t_cross * ti.abs(F[vi, :]))
                        lowest = ti.select(slow, ti.max(rho_slow, rho_min), rho_min)
                    rho = ti.select(rho < lowest, lowest, rho)
                    over = rho * h > zmax  # equal sub-steps that land on the end of the output step
                    hh = ti.select(over, h / ti.ceil(rho * h / zmax), h)
                    for j in ti.static(range(n)):
                        for r in ti.static(range(n)):
                            rq[j, :] += Q[r * n + j, :] * K[r * n + j, :]
            wgt = 1.0 / 6.0
            if stage == 1 or stage == 2:
                wgt = 1.0 / 3.0
            dX += wgt * F
            dQ += wgt * K
            tr += wgt * lane_sum([JJ[r * n + r, :] for r in ti.static(range(n))])
            c = 0.5 * hh
            if stage >= 2:
                c = hh
            Xs = axpy_rows(X, c, F)
            Qs = axpy_rows(Q, c, K)
        return axpy_rows(X, hh, dX), axpy_rows(Q, hh, dQ), hh * tr, hh, rq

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
    """The fixed-step RK4 chunk kernel (``rk4``), W points per thread; the Gram-Schmidt logs go to
    ``acc`` (every ``renorm`` steps, one ln per LOG_EVERY products, the rest pending in ``pend``)."""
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
        acc_gs: ti.types.ndarray(dtype=ti.f64, ndim=2),
        zcol: ti.types.ndarray(dtype=ti.f64, ndim=2),
        trace: ti.types.ndarray(dtype=ti.f64, ndim=1),
        status: ti.types.ndarray(dtype=ti.i32, ndim=1),
        fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1),
        steps_done: ti.types.ndarray(dtype=ti.i32, ndim=1),
        diag_f: ti.types.ndarray(dtype=ti.f64, ndim=2),
        diag_i: ti.types.ndarray(dtype=ti.i64, ndim=2),
        params: ti.types.ndarray(dtype=ti.f64, ndim=2),
        case: ti.types.ndarray(dtype=ti.i32, ndim=1),
        idx: ti.types.ndarray(dtype=ti.i32, ndim=1),
        step0: ti.i32,
        nsteps: ti.i32,
        dt: ti.f64,
        renorm: ti.i32,
        zmax: ti.f64,
        max_sub: ti.i32,
        v_slow: ti.f64,
        rho_slow: ti.f64,
        t_cross: ti.f64,
        rho_min: ti.f64,
        nbis: ti.i32,
        pend: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ):
        M = idx.shape[0]
        ti.loop_config(block_dim=1)
        for t in range((M + W - 1) // W):
            pt = ti.Vector([idx[ti.min(t * W + lane, M - 1)] for lane in ti.static(range(W))], ti.i32)
            alive = ti.Vector([status[pt[lane]] == 0 and t * W + lane < M for lane in ti.static(range(W))], ti.i32)
            if alive.sum() > 0:
                Pm = gather_params(params, case, pt, P)
                X = gather_rows(x, pt, n)
                Qm = gather_frame(Q, pt, n)
                lg = gather_rows(acc, pt, n)
                prod = gather_rows(pend, pt, n)
                tr = gather(trace, pt)
                vmin = gather_col(diag_f, pt, 0)
                hmin = gather_col(diag_f, pt, 1)
                flips = gather_col(diag_i, pt, 0)
                nrk = gather_col(diag_i, pt, 1)
                failed_at = ti.Vector([-1 for _ in ti.static(range(W))], ti.i32)
                done = ti.Vector.zero(ti.i32, W)
                for s in range(nsteps):
                    X1, Q1, dtr, _h, _rq = step(X, Qm, Pm, dt, False, zmax, Qm, 0.0, 0.0, 0.0, 0.0)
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
                    if t * W + lane < M and status[pt[lane]] == 0:
                        i = pt[lane]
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


def build_advance_lanes_adaptive(model: Any, W: int) -> Any:
    """The ``rk4-rho`` chunk kernel, W points per thread, each lane stepping on its own: per
    iteration every running lane takes one RK4 sub-step of its own size (h * rho <= zmax inside
    its current output step, chosen as the one-point kernel chooses it), re-orthonormalises,
    multiplies its norms into a product whose ln goes to ``acc_gs`` once per LOG_EVERY
    iterations (and at the end of the launch), and adds the continuous-QR trapezoid to ``acc``; a
    lane that completes an output step goes straight on to its next one. So each point takes the
    sub-steps of the one-point adaptive kernel whatever its lane-mates do (its exponents equal
    that kernel's up to the rounding of ln of products against sums of ln); a thread costs the
    largest number of sub-steps among its lanes, so the driver groups points of similar cost.
    Status, fail step and diagnostics as in the one-point kernel."""
    n = model.n
    nn = n * n
    P = model.n_params
    vi = model.speed_index
    step = make_rk4_step_lanes(model.rhs_jac_lanes, n, W, vi)
    gram_schmidt = make_gram_schmidt_lanes(n, W)
    inertia = model.inertia
    has_inertia = inertia is not None
    big = 1e300

    @ti.kernel
    def advance_lanes_adaptive(
        x: ti.types.ndarray(dtype=ti.f64, ndim=2),
        Q: ti.types.ndarray(dtype=ti.f64, ndim=3),
        acc: ti.types.ndarray(dtype=ti.f64, ndim=2),
        acc_gs: ti.types.ndarray(dtype=ti.f64, ndim=2),
        zcol: ti.types.ndarray(dtype=ti.f64, ndim=2),
        trace: ti.types.ndarray(dtype=ti.f64, ndim=1),
        status: ti.types.ndarray(dtype=ti.i32, ndim=1),
        fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1),
        steps_done: ti.types.ndarray(dtype=ti.i32, ndim=1),
        diag_f: ti.types.ndarray(dtype=ti.f64, ndim=2),
        diag_i: ti.types.ndarray(dtype=ti.i64, ndim=2),
        params: ti.types.ndarray(dtype=ti.f64, ndim=2),
        case: ti.types.ndarray(dtype=ti.i32, ndim=1),
        idx: ti.types.ndarray(dtype=ti.i32, ndim=1),
        step0: ti.i32,
        nsteps: ti.i32,
        dt: ti.f64,
        renorm: ti.i32,
        zmax: ti.f64,
        max_sub: ti.i32,
        v_slow: ti.f64,
        rho_slow: ti.f64,
        t_cross: ti.f64,
        rho_min: ti.f64,
        nbis: ti.i32,
        pend: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ):
        M = idx.shape[0]
        target = step0 + nsteps
        ti.loop_config(block_dim=1)
        for t in range((M + W - 1) // W):
            pt = ti.Vector([idx[ti.min(t * W + lane, M - 1)] for lane in ti.static(range(W))], ti.i32)
            alive = ti.Vector([status[pt[lane]] == 0 and t * W + lane < M for lane in ti.static(range(W))], ti.i32)
            if alive.sum() > 0:
                Pm = gather_params(params, case, pt, P)
                Sc = ti.Matrix.one(ti.f64, nn, W)  # energy scaling s_r / s_c of the spectral bound
                if ti.static(has_inertia):
                    for lane in ti.static(range(W)):
                        sq = ti.sqrt(inertia(ti.Vector([Pm[k, lane] for k in ti.static(range(P))], ti.f64)))
                        for k in ti.static(range(nn)):
                            Sc[k, lane] = sq[k // n] / sq[k % n]
                X = gather_rows(x, pt, n)
                Qm = gather_frame(Q, pt, n)
                quad = gather_rows(acc, pt, n)
                lg = gather_rows(acc_gs, pt, n)
                zc = gather_rows(zcol, pt, n)
                tr = gather(trace, pt)
                vmin = gather_col(diag_f, pt, 0)
                hmin = gather_col(diag_f, pt, 1)
                hprev = gather_col(diag_f, pt, 2)
                flips = gather_col(diag_i, pt, 0)
                nrk = gather_col(diag_i, pt, 1)
                pos = gather(steps_done, pt)
                st = ti.Vector.zero(ti.i32, W)
                failed_at = ti.Vector([-1 for _ in ti.static(range(W))], ti.i32)
                done = ti.Vector.zero(ti.i32, W)
                nsub = ti.Vector.zero(ti.i32, W)
                t_rem = ti.Vector([dt for _ in ti.static(range(W))], ti.f64)
                active = alive & (pos < target)
                prod = ti.Matrix.one(ti.f64, n, W)  # products of norms, ln every LOG_EVERY iterations
                it = 0
                while active.sum() > 0:
                    it += 1
                    X1, Q1, dtr, h, rq = step(X, Qm, Pm, t_rem, True, zmax, Sc, v_slow, rho_slow, t_cross, rho_min)
                    Qn, nrm = gram_schmidt(Q1)
                    ok = active
                    for a in ti.static(range(n)):
                        ok &= (ti.abs(X1[a, :]) <= big) & (nrm[a, :] > 0.0) & (nrm[a, :] <= _DBL_MAX)
                    nsub += active
                    over = ok & (nsub > max_sub)
                    adv = ok & (over == 0)
                    st = ti.select(active & (ok == 0), 1, ti.select(over, 2, st))
                    failed_at = ti.select(active & (adv == 0), pos, failed_at)
                    if ti.static(vi >= 0):
                        flips += ti.cast(adv & ((X1[vi, :] >= 0.0) != (X[vi, :] >= 0.0)), ti.i64)
                    # continuous-QR exponents: trapezoid of q_j^T J q_j over the sub-step boundaries
                    wq = 0.5 * (hprev + h)
                    zq = ti.abs(rq) * ti.Matrix.rows([h for _ in ti.static(range(n))])  # |rq_j| h
                    quad = select_rows(adv, quad + ti.Matrix.rows([wq for _ in ti.static(range(n))]) * rq, quad)
                    zc = select_rows(adv, ti.max(zc, zq), zc)
                    # one ln per LOG_EVERY products of norms (by the thread's iteration count), first
                    # whenever a factor or a product of an advancing lane leaves [_SAFE_LO, _SAFE_HI]
                    early = False
                    for a in ti.static(range(n)):
                        f, q = nrm[a, :], prod[a, :]
                        early |= (adv & ((f < _SAFE_LO) | (f > _SAFE_HI) | (q < _SAFE_LO) | (q > _SAFE_HI))).sum() > 0
                    if early:
                        lg += log(prod)
                        prod = ti.Matrix.one(ti.f64, n, W)
                    prod = select_rows(adv, prod * nrm, prod)
                    if it % LOG_EVERY == 0:
                        lg += log(prod)
                        prod = ti.Matrix.one(ti.f64, n, W)
                    hprev = ti.select(adv, h, hprev)
                    X = select_rows(adv, X1, X)
                    Qm = select_rows(adv, Qn, Qm)
                    tr = ti.select(adv, tr + dtr, tr)
                    hmin = ti.select(adv, ti.min(hmin, h), hmin)
                    nrk += ti.cast(adv, ti.i64)
                    if ti.static(vi >= 0):
                        vmin = ti.select(adv, ti.min(vmin, ti.abs(X[vi, :])), vmin)
                    t_rem = ti.select(adv, t_rem - h, t_rem)
                    fin = adv & (t_rem <= 1e-12 * dt)  # this lane's output step is complete
                    pos += fin
                    done += fin
                    nsub = ti.select(fin, 0, nsub)
                    t_rem = ti.select(fin, dt, t_rem)
                    active = adv & (pos < target)
                lg += log(prod)
                for lane in ti.static(range(W)):
                    if t * W + lane < M and status[pt[lane]] == 0:
                        i = pt[lane]
                        for a in ti.static(range(n)):
                            x[i, a] = X[a, lane]
                            acc[i, a] = quad[a, lane]
                            acc_gs[i, a] = lg[a, lane]
                            zcol[i, a] = zc[a, lane]
                        for r in ti.static(range(nn)):
                            Q[i, r // n, r % n] = Qm[r, lane]
                        trace[i] = tr[lane]
                        steps_done[i] += done[lane]
                        diag_f[i, 0] = vmin[lane]
                        diag_f[i, 1] = hmin[lane]
                        diag_f[i, 2] = hprev[lane]
                        diag_i[i, 0] = flips[lane]
                        diag_i[i, 1] = nrk[lane]
                        if st[lane] != 0:
                            status[i] = st[lane]
                            fail_step[i] = failed_at[lane]

    return advance_lanes_adaptive
