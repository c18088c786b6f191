"""The fixed-step driver of the step loop: every lane one step of dt per output step.

Gram-Schmidt every ``renorm`` steps; the norms are multiplied and one ln taken per LOG_EVERY
renormalisations, by the global step count (the product still pending at the end of a launch is
kept per point), so chunked launches give bitwise the same exponents as one launch. Lanes that
fail stop updating while their lane-mates go on.

Where the model names switching surfaces and the run has saltation on, a step that would leave a
frozen side is not taken: that lane runs the regula-falsi trials to the crossing (:mod:`.switches`),
then the rest of its step, as later iterations of the same loop (one step call per iteration, so
the model is inlined once), while its lane-mates step on; such lanes count their own steps for the
Gram-Schmidt and log schedule.
"""

from typing import Any

import taichi as ti

from .accumulators import (
    F_PEND,
    LOG_EVERY,
    block,
    clear_nonfinite_norms,
    clear_nonfinite_states,
    multiply_norms,
    multiply_norms_lanes,
    put_cols,
)
from .lanes import gather_cols, gram_schmidt, select_rows
from .switches import MAX_PIECES, SWITCH_ITERS


def build_fixed_steps(step: Any, n: int, W: int, frame: bool, vi: int, sw: dict[str, Any]) -> Any:
    """The lane ``ti.func`` that advances a thread's lanes by ``nsteps`` fixed steps in place:
    ``step`` the stepper's lane step, ``vi`` the model's speed row (-1 none), ``sw`` the switch
    landing's pieces (:func:`.switches.make_switching`; empty: no landing compiled in)."""
    switched = bool(sw)
    first_crossing, jump = sw.get("first_crossing"), sw.get("jump")
    bracket, take_trial, trial_length = sw.get("bracket"), sw.get("take_trial"), sw.get("trial_length")
    B_PEND = block(n, F_PEND)

    @ti.func
    def take(ok: ti.template(), X1: ti.template(), Q1: ti.template(), dtr: ti.template(), dt: ti.template(),
             X: ti.template(), Qm: ti.template(), tr: ti.template(), hmin: ti.template(), nrk: ti.template(),
             done: ti.template()):  # fmt: skip
        """The lanes ``ok`` take the step's end (X1, Q1) and its trace integral dtr [1], in place;
        their step counts advance."""
        X = select_rows(ok, X1, X)
        if ti.static(frame):
            Qm = select_rows(ok, Q1, Qm)
        tr = ti.select(ok, tr + dtr, tr)
        hmin = ti.select(ok, ti.min(hmin, dt), hmin)
        nrk += ti.cast(ok, ti.i64)
        done += ok

    @ti.func
    def fixed_steps(facc: ti.template(), pt: ti.template(), live: ti.template(), X: ti.template(),
                    Qm: ti.template(), Pe: ti.template(), C: ti.template(), aux: ti.template(), lg: ti.template(),
                    tr: ti.template(), vmin: ti.template(), hmin: ti.template(), flips: ti.template(),
                    nrk: ti.template(), nsw: ti.template(), done: ti.template(), alive: ti.template(),
                    failed_at: ti.template(), st: ti.template(), step0: ti.template(), nsteps: ti.template(),
                    renorm: ti.template(), dt: ti.template(), big: ti.template()):  # fmt: skip
        """Advance X, Qm and the accumulators of the lanes ``alive`` from step ``step0`` by
        ``nsteps`` steps of ``dt`` (in place); failed lanes get ``failed_at`` and status 1."""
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
                        take_trial(X1, Q1, dtr, h, Pe, sm, ksw, loc, Xc, Qc, trc, sgb, sa, sb, sfa, sfb, slast)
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
                take(ok, X1, Q1, dtr, dt, X, Qm, tr, hmin, nrk, done)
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
                take(ok, X1, Q1, dtr, dt, X, Qm, tr, hmin, nrk, done)
                alive = ok
                if alive.sum() == 0:
                    break
        put_cols(facc, pt, live, B_PEND, prod)
        st = ti.select(failed_at >= 0, 1, st)  # non-finite state or frame

    return fixed_steps
