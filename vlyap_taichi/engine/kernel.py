"""The step loop, written once in lane form: W points per thread, W = 1 the one-point kernel.

For each thread (W points, maybe of several parameter cases) the kernel loads the state, tangent
frame and accumulators of its lanes, advances them by the launch's output steps with the
stepper's ``ti.func``, re-orthonormalises by modified Gram-Schmidt (Benettin et al., Meccanica 15,
1980; Wolf et al., Physica D 16, 1985: the paper's eq. 9), accumulates the log norms, marks lanes
whose state or frame left the finite numbers, keeps per-point diagnostics, and stores everything
back so the next launch continues from there. Lanes that fail stop updating while their
lane-mates go on.

Two drivers share those pieces, chosen by the stepper's ``substeps``:

* fixed steps: every lane takes one step of dt per output step, Gram-Schmidt every ``renorm``
  steps; the norms are multiplied and one ln taken per LOG_EVERY renormalisations (by the global
  step count; the product still pending at the end of a launch is kept per point), so chunked
  launches give bitwise the same exponents as one launch.
* sub-steps: every running lane takes one sub-step of its own size per iteration and goes
  straight on to its next output step when one completes (a thread costs as many iterations as
  its slowest lane; the driver groups points of similar cost). Gram-Schmidt after every
  sub-step; the continuous-QR trapezoid of the Rayleigh quotients q_j^T J q_j is accumulated
  beside the discrete logs for the directions RK4 does not resolve. Where the model names its
  kinks (``kink_branch_lanes``) a sub-step that crosses one is cut by bisection to end on it and
  the next crosses it in a short step (RK4 across a kink is only first-order accurate).

Where the model names switching surfaces across which f jumps (``Model.switch_lanes``) and the
run has saltation on, both drivers freeze each lane's side of every surface for a step, land on
each crossing and map the frame by the saltation matrix (:mod:`.switches`); the crossing's
ln |det S| joins the trace integral and, for sub-steps, the quadrature. Both run the regula-falsi
trials (and, for fixed steps, the rest of the step past the crossing) as iterations of their step
loop, each lane on its own while its lane-mates go on; with the landing compiled in, fixed-step
lanes count their own steps for the Gram-Schmidt and log schedule. Lanes whose switches do not
jump (the 3- and 5-DOF models at delta = 0) or runs without saltation take today's arithmetic
unchanged.

With the frame off (``frame`` False) only the state and the integral of tr J are advanced: the
exponent sum as the time average of tr J, without Gram-Schmidt.
"""

from typing import Any

import taichi as ti

from ..elementary import log
from .lanes import gather_col, gather_cols, gather_frame, gather_params, gram_schmidt, select_rows
from .switches import MAX_PIECES, SWITCH_ITERS, make_switching

#: Gram-Schmidt norms are multiplied and their ln taken once per LOG_EVERY renormalisations
LOG_EVERY = 8
_SAFE_LO, _SAFE_HI = 1e-100, 1e100
_DBL_MAX = 1.7976931348623157e308

#: per-point float columns: n-wide blocks, then single columns (n = the model's dimension)
F_ACC, F_GS, F_ZCOL, F_PEND = 0, 1, 2, 3  # blocks: logs (or quadrature), GS logs, max |rq| h, pending norms
F_TRACE, F_VMIN, F_HMIN, F_HPREV, F_HCROSS = 0, 1, 2, 3, 4  # after the blocks
N_SINGLE_F = 5
#: per-point integer columns (the status has an array of its own: the driver reads it every launch),
#: then one column per switch of the model: the side frozen at the last step's end (+1/-1, 0 none)
I_FAIL, I_DONE, I_FLIPS, I_NRK, I_NLAND, I_NSWITCH = range(6)
N_INT = 6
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
def multiply_norms(lg: ti.template(), prod: ti.template(), nrm: ti.template(), ok: ti.template(), flush):
    """Accumulate ln of Gram-Schmidt norms as products, in place: the norms of the lanes ``ok`` are
    multiplied into ``prod``; ln(prod) goes to ``lg`` when ``flush``, or first whenever a factor or
    the product of an advancing lane leaves [1e-100, 1e100] (a product of two such never
    overflows). In place, not returned: the copies a returned pair costs left part of the loop
    scalar (measured: 5-DOF fixed RK4 1.2x slower)."""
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
    if flush:
        lg += log(prod)
        prod.fill(1.0)


@ti.func
def multiply_norms_lanes(lg: ti.template(), prod: ti.template(), nrm: ti.template(), ok: ti.template(),
                         flush: ti.template()):  # fmt: skip
    """:func:`multiply_norms` with a flush per lane: ln(prod) goes to ``lg`` in the lanes ``flush``
    (for lanes that count their steps apart); the early flush of every lane as there."""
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
    if flush.sum() > 0:
        L = log(prod)
        for a in ti.static(range(n)):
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


@ti.func
def no_switches(Pm: ti.template(), X: ti.template(), iacc: ti.template(), pt: ti.template(), on: ti.template()):
    """The model names no switches: the parameters as they are."""
    return Pm


def build_advance(model: Any, stepper: Any, W: int, frame: bool = True, switches: bool = True) -> Any:
    """The chunk kernel ``advance(x, Q, facc, iacc, status, params, case, idx, cfg_f, cfg_i)`` for a model
    and a stepper, W points per thread; ``frame`` False advances states (and tr J) only; ``switches``
    False leaves the switch landing out of the compiled loop (for launches none of whose cases has
    a jump of f, or without saltation: the same numbers, without the landing code's cost)."""
    n = model.n
    nn = n * n
    P = model.n_params
    vi = model.speed_index
    substeps = stepper.substeps
    kinks = substeps and stepper.limits()[1] > 0 and model.kink_branch_lanes is not None
    step = stepper.build(model, W, frame, kinks)
    prepare = stepper.build_prepare(model, W)
    if prepare is None:

        @ti.func
        def prepare(Pm: ti.template()):
            """No loop-invariant data."""
            return 0.0

    NC = len(stepper.constants(model))
    ns = model.n_switches
    switched = switches and ns > 0 and model.switch_lanes is not None
    sw = make_switching(model, W, frame) if switched else {}
    extend = sw.get("extend", no_switches)
    first_crossing, jump = sw.get("first_crossing"), sw.get("jump")
    bracket, take_trial, trial_length = sw.get("bracket"), sw.get("take_trial"), sw.get("trial_length")
    B_ACC, B_GS, B_ZC, B_PEND = (block(n, k) for k in (F_ACC, F_GS, F_ZCOL, F_PEND))
    TRc, VMc, HMc, HPc, HXc = (single(n, k) for k in (F_TRACE, F_VMIN, F_HMIN, F_HPREV, F_HCROSS))

    @ti.func
    def lanes_of(t: ti.i32, idx: ti.template(), status: ti.template()):
        """The point indices of thread t's lanes (the last repeated to fill) and which are live."""
        M = idx.shape[0]
        pt = ti.Vector([idx[ti.min(t * W + lane, M - 1)] for lane in ti.static(range(W))], ti.i32)
        alive = ti.Vector([status[pt[lane]] == 0 and t * W + lane < M for lane in ti.static(range(W))], ti.i32)
        return pt, alive

    @ti.kernel
    def advance(
        x: ti.types.ndarray(dtype=ti.f64, ndim=2),
        Q: ti.types.ndarray(dtype=ti.f64, ndim=3),
        facc: ti.types.ndarray(dtype=ti.f64, ndim=2),
        iacc: ti.types.ndarray(dtype=ti.i64, ndim=2),
        status: ti.types.ndarray(dtype=ti.i32, ndim=1),
        params: ti.types.ndarray(dtype=ti.f64, ndim=2),
        case: ti.types.ndarray(dtype=ti.i32, ndim=1),
        idx: ti.types.ndarray(dtype=ti.i32, ndim=1),
        cfg_f: ti.types.ndarray(dtype=ti.f64, ndim=1),
        cfg_i: ti.types.ndarray(dtype=ti.i32, ndim=1),
    ):
        M = idx.shape[0]
        ti.loop_config(block_dim=1)
        for t in range((M + W - 1) // W):
            # the settings are read per thread: values computed before the parallel loop would
            # reach it through global temporaries, reloaded at every use (measured: 3-DOF fixed
            # RK4 1.9x slower)
            step0, nsteps, renorm = cfg_i[C_STEP0], cfg_i[C_NSTEPS], cfg_i[C_RENORM]
            max_sub, nbis, salt = cfg_i[C_MAXSUB], cfg_i[C_NBIS], cfg_i[C_SALT]
            dt, big = cfg_f[C_DT], cfg_f[C_BIG]
            C = ti.Vector([cfg_f[N_CFG_F + k] for k in ti.static(range(NC))], ti.f64)
            target = step0 + nsteps
            pt, alive = lanes_of(t, idx, status)
            if alive.sum() > 0:
                Pm = gather_params(params, case, pt, P)
                aux = prepare(Pm)
                X = gather_cols(x, pt, 0, n)
                # the parameters with each switch's frozen side appended (0 where none is frozen)
                Pe = extend(Pm, X, iacc, pt, ti.Vector([salt != 0 for _ in ti.static(range(W))], ti.i32))
                nsw = gather_col(iacc, pt, I_NSWITCH)
                Qm = ti.Matrix.zero(ti.f64, nn, W)
                if ti.static(frame):
                    Qm = gather_frame(Q, pt, n)
                live = alive  # the lanes whose point this thread stores back
                lg = gather_cols(facc, pt, B_ACC, n)  # fixed: GS logs; sub-steps: the quadrature
                tr = gather_col(facc, pt, TRc)
                vmin = gather_col(facc, pt, VMc)
                hmin = gather_col(facc, pt, HMc)
                flips = gather_col(iacc, pt, I_FLIPS)
                nrk = gather_col(iacc, pt, I_NRK)
                st = ti.Vector.zero(ti.i32, W)
                failed_at = ti.Vector([-1 for _ in ti.static(range(W))], ti.i32)
                done = ti.Vector.zero(ti.i32, W)
                if ti.static(not substeps):
                    prod = gather_cols(facc, pt, B_PEND, n)  # norms whose ln is still pending
                    if ti.static(switched):
                        # switch landing, per lane: a step that leaves a frozen side is not taken;
                        # the lane runs the regula-falsi trials (loc) to the crossing and the rest
                        # of its step from there (rem) as later iterations of this loop, one step
                        # call each from (X, Qm) (so the model is inlined once; a landed lane's X,
                        # Qm are the crossing, Xsave its step's start), while its lane-mates step on;
                        # each lane counts its own steps (sl), renormalises and logs by them
                        sl = ti.Vector.zero(ti.i32, W)
                        active = alive & (sl < nsteps)
                        rph = ti.Vector([(step0 + 1) % renorm for _ in ti.static(range(W))], ti.i32)
                        fph = ti.Vector([((step0 + 1) // renorm) % LOG_EVERY for _ in ti.static(range(W))], ti.i32)
                        loc = ti.Vector.zero(ti.i32, W)  # in regula falsi on the crossing of switch ksw
                        rem = ti.Vector.zero(ti.i32, W)  # landed: the rest of the step from X next
                        ksw = ti.Vector.zero(ti.i32, W)
                        pieces = ti.Vector.zero(ti.i32, W)
                        rfit = ti.Vector.zero(ti.i32, W)
                        Xsave = X  # the start of a crossing lane's step
                        hs = ti.Vector.zero(ti.f64, W)  # time left in the step from X [s]
                        acc = ti.Vector.zero(ti.f64, W)  # trace integral (with ln |det S|) up to X
                        sm = ti.Vector.zero(ti.f64, W)  # the bracket: frozen side's sign, g m at its ends
                        sfa = ti.Vector.zero(ti.f64, W)
                        sfb = ti.Vector.zero(ti.f64, W)
                        sgb = ti.Vector.zero(ti.f64, W)  # g m at the end past the crossing
                        stol = ti.Vector.zero(ti.f64, W)
                        sa = ti.Vector.zero(ti.f64, W)  # the bracket on the piece's length [s]
                        sb = ti.Vector.zero(ti.f64, W)
                        slast = ti.Vector.zero(ti.i32, W)
                        Xc = X  # the end past the crossing: state, frame, trace integral
                        Qc = Qm
                        trc = ti.Vector.zero(ti.f64, W)
                        while active.sum() > 0:
                            pend = loc | rem
                            h_arg = ti.Vector([dt for _ in ti.static(range(W))], ti.f64)
                            if pend.sum() > 0:
                                h_arg = ti.select(loc, trial_length(sa, sb, sfa, sfb), ti.select(rem, hs, h_arg))
                            X1, Q1, dtr, h, _rq, _k = step(X, Qm, Pe, h_arg, C, aux)
                            kn = first_crossing(X, X1, Pe, rem)
                            xv = ti.Vector.zero(ti.f64, W)  # the speed at the step's start
                            if ti.static(vi >= 0):
                                xv = X[vi, :]
                            cross = active & (loc == 0) & (kn >= 0) & ((rem == 0) | (pieces < MAX_PIECES))
                            commit = active & (loc == 0) & (cross == 0)
                            if (pend | cross).sum() > 0:
                                dtr = ti.select(rem & commit, acc + dtr, dtr)  # the rest of a step: taken
                                if ti.static(vi >= 0):
                                    xv = ti.select(rem, Xsave[vi, :], xv)
                                landed = ti.Vector.zero(ti.i32, W)
                                if loc.sum() > 0:  # a regula-falsi trial; converged lanes jump
                                    take_trial(
                                        X1, Q1, dtr, h, Pe, sm, ksw, loc, Xc, Qc, trc, sgb, sa, sb, sfa, sfb, slast
                                    )
                                    rfit += loc
                                    landed = loc & ((sgb >= -stol) | (sb - sa <= 1e-15 * hs) | (rfit >= SWITCH_ITERS))
                                    if landed.sum() > 0:
                                        ldet = jump(Xc, Qc, Pe, ksw, landed)
                                        acc = ti.select(landed, acc + trc + ldet, acc)
                                        nsw += ti.cast(landed, ti.i64)
                                        hs = ti.select(landed, hs - sb, hs)
                                        X = select_rows(landed, Xc, X)
                                        if ti.static(frame):
                                            Qm = select_rows(landed, Qc, Qm)
                                if cross.sum() > 0:  # a whole step or a rest that crosses: locate it
                                    fresh = cross & (rem == 0)
                                    Xsave = select_rows(fresh, X, Xsave)
                                    hs = ti.select(fresh, dt, hs)
                                    acc = ti.select(fresh, 0.0, acc)
                                    pieces = ti.select(fresh, 1, ti.select(cross, pieces + 1, pieces))
                                    ksw = ti.select(cross, kn, ksw)
                                    m2, fa2, fb2, tol2 = bracket(X, X1, Pe, ksw, hs)
                                    sm = ti.select(cross, m2, sm)
                                    sfa = ti.select(cross, fa2, sfa)
                                    sfb = ti.select(cross, fb2, sfb)
                                    sgb = ti.select(cross, fb2, sgb)
                                    stol = ti.select(cross, tol2, stol)
                                    sa = ti.select(cross, 0.0, sa)
                                    sb = ti.select(cross, hs, sb)
                                    slast = ti.select(cross, 0, slast)
                                    rfit = ti.select(cross, 0, rfit)
                                    Xc = select_rows(cross, X1, Xc)
                                    if ti.static(frame):
                                        Qc = select_rows(cross, Q1, Qc)
                                    trc = ti.select(cross, dtr, trc)
                                loc = (loc & (landed == 0)) | cross
                                rem = landed
                            ok = commit
                            clear_nonfinite_states(ok, X1, big)
                            if ti.static(frame):
                                rn = commit & (rph == 0)
                                if rn.sum() > 0:
                                    Qn, nrm = gram_schmidt(Q1)
                                    okn = ok
                                    clear_nonfinite_norms(okn, nrm)
                                    ok = ti.select(rn, okn, ok)
                                    Q1 = select_rows(rn, Qn, Q1)
                                    multiply_norms_lanes(lg, prod, nrm, ok & rn, rn & (fph == 0))
                            failed_at = ti.select(commit & (ok == 0), step0 + sl, failed_at)
                            if ti.static(vi >= 0):
                                flips += ti.cast(ok & ((X1[vi, :] >= 0.0) != (xv >= 0.0)), ti.i64)
                                vmin = ti.select(ok, ti.min(vmin, ti.abs(X1[vi, :])), vmin)
                            # a crossing lane failed: its state back to its step's start (its frame stays
                            # the crossing's: a per-lane copy of the frame kept 5-DOF 1.7x slower)
                            back = rem & commit & (ok == 0)
                            if back.sum() > 0:
                                X = select_rows(back, Xsave, X)
                            X = select_rows(ok, X1, X)
                            if ti.static(frame):
                                Qm = select_rows(ok, Q1, Qm)
                            tr = ti.select(ok, tr + dtr, tr)
                            hmin = ti.select(ok, ti.min(hmin, dt), hmin)
                            nrk += ti.cast(ok, ti.i64)
                            done += ok
                            sl += commit
                            rph = ti.select(commit, ti.select(rph + 1 == renorm, 0, rph + 1), rph)
                            fph = ti.select(commit & (rph == 0), ti.select(fph + 1 == LOG_EVERY, 0, fph + 1), fph)
                            alive = ti.select(commit, ok, alive)
                            active = alive & (sl < nsteps)
                    else:
                        for s in range(nsteps):
                            X1, Q1, dtr, _h, _rq, _k = step(X, Qm, Pe, dt, C, aux)
                            ok = alive
                            clear_nonfinite_states(ok, X1, big)
                            if ti.static(frame):
                                if (step0 + s + 1) % renorm == 0:
                                    Qn, nrm = gram_schmidt(Q1)
                                    clear_nonfinite_norms(ok, nrm)
                                    Q1 = Qn
                                    flush = ((step0 + s + 1) // renorm) % LOG_EVERY == 0
                                    multiply_norms(lg, prod, nrm, ok, flush)
                            failed_at = ti.select(alive & (ok == 0), step0 + s, failed_at)
                            if ti.static(vi >= 0):
                                flips += ti.cast(ok & ((X1[vi, :] >= 0.0) != (X[vi, :] >= 0.0)), ti.i64)
                                vmin = ti.select(ok, ti.min(vmin, ti.abs(X1[vi, :])), vmin)
                            X = select_rows(ok, X1, X)
                            if ti.static(frame):
                                Qm = select_rows(ok, Q1, Qm)
                            tr = ti.select(ok, tr + dtr, tr)
                            hmin = ti.select(ok, ti.min(hmin, dt), hmin)
                            nrk += ti.cast(ok, ti.i64)
                            done += ok
                            alive = ok
                            if alive.sum() == 0:
                                break
                    put_cols(facc, pt, live, B_PEND, prod)
                    st = ti.select(failed_at >= 0, 1, st)  # non-finite state or frame
                else:
                    lgs = gather_cols(facc, pt, B_GS, n)
                    zc = gather_cols(facc, pt, B_ZC, n)
                    hprev = gather_col(facc, pt, HPc)
                    hcross = gather_col(facc, pt, HXc)
                    nland = gather_col(iacc, pt, I_NLAND)
                    pos = ti.cast(gather_col(iacc, pt, I_DONE), ti.i32)
                    nsub = ti.Vector.zero(ti.i32, W)
                    t_rem = ti.Vector([dt for _ in ti.static(range(W))], ti.f64)
                    active = alive & (pos < target)
                    prod = ti.Matrix.one(ti.f64, n, W)
                    # kink landing, per lane: trial 0 is the whole sub-step; where it crosses a kink
                    # (the branch changes at a stage state or its end), trials 1..nbis bisect for it:
                    # the sub-step is cut to the longest trial lo that stays on the start's branch and
                    # the next one crosses with 2 (hi - lo). RK4 across a kink has an O(h |jump of J|)
                    # error, this leaves O(h 2^-nbis |jump|); lo = 0 (kink within h / 2^nbis of the
                    # start) keeps the whole sub-step.
                    trial = ti.Vector.zero(ti.i32, W)
                    lo = ti.Vector.zero(ti.f64, W)
                    hi = ti.Vector.zero(ti.f64, W)
                    X0 = X
                    Q0 = Qm
                    tr0 = tr
                    h0 = hmin
                    rq0 = lg
                    XK = X
                    QK = Qm
                    trK = tr
                    landed = ti.Vector.zero(ti.i32, W)  # the last sub-step ended on a switch
                    # switch landing, per lane: a sub-step that leaves a frozen side is not taken;
                    # the lane goes into regula falsi (rf) on its length, one trial per iteration
                    # of this loop (the one step call, so the model is inlined once), with the
                    # bracket below, and takes the end past the crossing when it has converged
                    rf = ti.Vector.zero(ti.i32, W)
                    ksw = ti.Vector.zero(ti.i32, W)  # the switch being located
                    rfit = ti.Vector.zero(ti.i32, W)  # trials taken
                    sm = ti.Vector.zero(ti.f64, W)  # frozen side's sign
                    sfa = ti.Vector.zero(ti.f64, W)  # g m at the bracket's ends (Illinois-halved)
                    sfb = ti.Vector.zero(ti.f64, W)
                    sgb = ti.Vector.zero(ti.f64, W)  # g m at the end past the crossing
                    stol = ti.Vector.zero(ti.f64, W)
                    sa = ti.Vector.zero(ti.f64, W)  # the bracket on the sub-step length
                    sb = ti.Vector.zero(ti.f64, W)
                    sh = ti.Vector.zero(ti.f64, W)  # the whole sub-step's length
                    slast = ti.Vector.zero(ti.i32, W)
                    Xc = X  # the end past the crossing: state, frame, trace integral, rq of the whole sub-step
                    Qc = Qm
                    trc = tr
                    rqc = lg
                    it = 0
                    while active.sum() > 0:
                        it += 1
                        h_arg = t_rem
                        if ti.static(kinks):
                            h_arg = ti.select(hcross > 0.0, ti.min(t_rem, hcross), t_rem)
                            h_arg = ti.select(trial > 0, 0.5 * (lo + hi), h_arg)
                        if ti.static(switched):
                            if rf.sum() > 0:
                                h_arg = ti.select(rf, trial_length(sa, sb, sfa, sfb), h_arg)
                        X1, Q1, dtr, h, rq, kinked = step(X, Qm, Pe, h_arg, C, aux)
                        commit = active
                        kact = active
                        if ti.static(switched):
                            kact = active & (rf == 0)
                            commit = kact
                        if ti.static(kinks):
                            # without the landing compiled in, the forms without rf (the same
                            # values): with them the 5-DOF kink bisection's loop ran 1.47x slower
                            first = trial == 0
                            if ti.static(switched):
                                first = (trial == 0) & (rf == 0)
                            start = first & (kinked != 0) & (hcross <= 0.0) & (nbis > 0)
                            # trial 0 of a lane: keep its result (used where no shorter trial stays)
                            X0 = select_rows(first, X1, X0)
                            if ti.static(frame):
                                Q0 = select_rows(first, Q1, Q0)
                            tr0 = ti.select(first, dtr, tr0)
                            h0 = ti.select(first, h, h0)
                            rq0 = select_rows(first, rq, rq0)
                            hi = ti.select(first, h, hi)
                            lo = ti.select(first, 0.0, lo)
                            # bisection trials: the longest that stays, the shortest that crosses
                            bis = (first == 0) & active
                            if ti.static(switched):
                                bis = (trial > 0) & kact
                            stays = bis & (kinked == 0)
                            lo = ti.select(stays, h, lo)
                            XK = select_rows(stays, X1, XK)
                            if ti.static(frame):
                                QK = select_rows(stays, Q1, QK)
                            trK = ti.select(stays, dtr, trK)
                            hi = ti.select(bis & (kinked != 0), h_arg, hi)
                            last = bis & (trial >= nbis)
                            commit = kact & ((first & (start == 0)) | last)
                            trial = ti.select(kact & start, 1, ti.select(bis & (last == 0), trial + 1, trial))
                            # what the committed lanes take: trial 0, or the landing trial lo > 0
                            land = last & (lo > 0.0)
                            use0 = last & (lo <= 0.0)
                            X1 = select_rows(land, XK, select_rows(use0, X0, X1))
                            if ti.static(frame):
                                Q1 = select_rows(land, QK, select_rows(use0, Q0, Q1))
                            dtr = ti.select(land, trK, ti.select(use0, tr0, dtr))
                            h = ti.select(land, lo, ti.select(use0, h0, h))
                            rq = select_rows(last, rq0, rq)
                            hcross = ti.select(commit, ti.select(land, 2.0 * (hi - lo), 0.0), hcross)
                            nland += ti.cast(commit & land, ti.i64)
                            trial = ti.select(commit, 0, trial)
                        jumped = ti.Vector.zero(ti.i32, W)  # sub-steps cut at a switch
                        ldet = ti.Vector.zero(ti.f64, W)
                        nrm_pre = ti.Matrix.one(ti.f64, n, W)
                        if ti.static(switched):
                            kn = first_crossing(X, X1, Pe, commit & landed)
                            new = commit & (kn >= 0)
                            # a regula-falsi trial in the lanes rf; converged ones take the end past it
                            if rf.sum() > 0:
                                take_trial(X1, Q1, dtr, h, Pe, sm, ksw, rf, Xc, Qc, trc, sgb, sa, sb, sfa, sfb, slast)
                                rfit += rf
                                conv = (sgb >= -stol) | (sb - sa <= 1e-15 * sh) | (rfit >= SWITCH_ITERS)
                                jumped = ti.cast(rf & conv, ti.i32)
                            if new.sum() > 0:  # sub-steps that left a frozen side: regula falsi from here
                                m2, fa2, fb2, tol2 = bracket(X, X1, Pe, kn, h)
                                ksw = ti.select(new, kn, ksw)
                                sm = ti.select(new, m2, sm)
                                sfa = ti.select(new, fa2, sfa)
                                sfb = ti.select(new, fb2, sfb)
                                sgb = ti.select(new, fb2, sgb)
                                stol = ti.select(new, tol2, stol)
                                sa = ti.select(new, 0.0, sa)
                                sb = ti.select(new, h, sb)
                                sh = ti.select(new, h, sh)
                                slast = ti.select(new, 0, slast)
                                rfit = ti.select(new, 0, rfit)
                                Xc = select_rows(new, X1, Xc)
                                if ti.static(frame):
                                    Qc = select_rows(new, Q1, Qc)
                                trc = ti.select(new, dtr, trc)
                                rqc = select_rows(new, rq, rqc)
                            if jumped.sum() > 0:  # landed: map the frame across the switch
                                X1 = select_rows(jumped, Xc, X1)
                                dtr = ti.select(jumped, trc, dtr)
                                h = ti.select(jumped, sb, h)
                                rq = select_rows(jumped, rqc, rq)
                                if ti.static(frame):
                                    Q1 = select_rows(jumped, Qc, Q1)
                                    _Qp, nrm_p = gram_schmidt(Q1)
                                    nrm_pre = nrm_p
                                ldet = jump(X1, Q1, Pe, ksw, jumped)
                                dtr += ldet
                                nsw += ti.cast(jumped, ti.i64)
                            commit = (commit & (new == 0)) | jumped
                            rf = (rf & (jumped == 0)) | new
                        ok = commit
                        clear_nonfinite_states(ok, X1, big)
                        nrm = ti.Matrix.one(ti.f64, n, W)
                        if ti.static(frame):
                            Qn, nrm0 = gram_schmidt(Q1)
                            Q1 = Qn
                            nrm = nrm0
                            clear_nonfinite_norms(ok, nrm)
                        nsub += commit
                        over = ok & (nsub > max_sub)
                        adv = ok & (over == 0)
                        st = ti.select(commit & (ok == 0), 1, ti.select(over, 2, st))
                        failed_at = ti.select(commit & (adv == 0), pos, failed_at)
                        if ti.static(vi >= 0):
                            flips += ti.cast(adv & ((X1[vi, :] >= 0.0) != (X[vi, :] >= 0.0)), ti.i64)
                        if ti.static(frame):
                            # continuous-QR exponents: trapezoid of q_j^T J q_j over the sub-step boundaries
                            wq = 0.5 * (hprev + h)
                            zq = ti.abs(rq) * ti.Matrix.rows([h for _ in ti.static(range(n))])  # |rq_j| h
                            lg = select_rows(adv, lg + ti.Matrix.rows([wq for _ in ti.static(range(n))]) * rq, lg)
                            if ti.static(switched):  # the saltation's own QR factor, ln diag R(S Q)
                                if jumped.sum() > 0:
                                    lg = select_rows(adv & jumped, lg + log(nrm) - log(nrm_pre), lg)
                            zc = select_rows(adv, ti.max(zc, zq), zc)
                            multiply_norms(lgs, prod, nrm, adv, it % LOG_EVERY == 0)
                        hprev = ti.select(adv, h, hprev)
                        if ti.static(switched):
                            landed = ti.select(adv, jumped, landed)
                        X = select_rows(adv, X1, X)
                        if ti.static(frame):
                            Qm = select_rows(adv, Q1, Qm)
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
                        active = (adv & (pos < target)) | (active & (commit == 0))
                    if ti.static(frame):
                        lgs += log(prod)
                    put_cols(facc, pt, live, B_GS, lgs)
                    put_cols(facc, pt, live, B_ZC, zc)
                    for lane in ti.static(range(W)):
                        if live[lane]:
                            facc[pt[lane], HPc] = hprev[lane]
                            facc[pt[lane], HXc] = hcross[lane]
                            iacc[pt[lane], I_NLAND] = nland[lane]
                put_cols(x, pt, live, 0, X)
                if ti.static(switched):
                    for lane in ti.static(range(W)):
                        if live[lane]:
                            iacc[pt[lane], I_NSWITCH] = nsw[lane]
                            for j in ti.static(range(ns)):
                                iacc[pt[lane], N_INT + j] = ti.cast(Pe[P + j, lane], ti.i64)
                put_cols(facc, pt, live, B_ACC, lg)
                for lane in ti.static(range(W)):
                    if live[lane]:
                        i = pt[lane]
                        if ti.static(frame):
                            for r in ti.static(range(nn)):
                                Q[i, r // n, r % n] = Qm[r, lane]
                        facc[i, TRc] = tr[lane]
                        facc[i, VMc] = vmin[lane]
                        facc[i, HMc] = hmin[lane]
                        iacc[i, I_DONE] += done[lane]
                        iacc[i, I_FLIPS] = flips[lane]
                        iacc[i, I_NRK] = nrk[lane]
                        if st[lane] != 0:
                            status[i] = st[lane]
                            iacc[i, I_FAIL] = failed_at[lane]

    return advance
