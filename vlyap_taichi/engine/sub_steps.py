"""The sub-step driver of the step loop: every lane on sub-steps of its own size.

Every running lane takes one sub-step per iteration and goes straight on to its next output step
when one completes (a thread costs as many iterations as its slowest lane; the caller groups points
of similar cost). Gram-Schmidt after every sub-step; the continuous-QR trapezoid of the Rayleigh
quotients q_j^T J q_j is accumulated beside the discrete logs for the directions RK4 does not
resolve. Where the model names its kinks (``kink_branch_lanes``) a sub-step that crosses one is
cut by bisection to end on it and the next crosses it in a short step (RK4 across a kink is only
first-order accurate). Where it names switching surfaces and the run has saltation on, a sub-step
that leaves a frozen side goes into regula falsi on its length (:mod:`.switches`), one trial per
iteration, and the frame is mapped across by the saltation matrix.

With the rest path (``rest_rhs``, the stepper's ``exact_at_rest``): a lane whose committed sub-step
left its state bitwise unchanged is at rest (the step would repeat itself forever; the flag is
kept per point across launches). Such a lane keeps its state and takes the rest of its output
step at once with the exact tangent propagator e^{hJ} of its constant Jacobian (formed once per
step length and kept for the launch), whose ln R_jj are the exact integrals the quadrature
approximates; a thread whose running lanes are all at rest skips the stepper. Each lane's numbers
depend on its own history only, not on its lane-mates.
"""

from typing import Any

import taichi as ti

from ..elementary import log
from .accumulators import (
    F_GS,
    F_HCROSS,
    F_HPREV,
    F_ZCOL,
    I_DONE,
    I_NLAND,
    I_NREST,
    I_STILL,
    LOG_EVERY,
    block,
    clear_nonfinite_norms,
    clear_nonfinite_states,
    multiply_norms,
    put_cols,
    single,
)
from .expm import make_expm_compact
from .lanes import (
    OWN_BLOCK,
    const_matrix,
    const_vector,
    gather_col,
    gather_cols,
    gram_schmidt,
    lane_sum,
    rayleigh_quotients,
    rhs_in_own_block,
    select_rows,
    tangent_product,
)
from .switches import SWITCH_ITERS


def build_sub_steps(
    step: Any, n: int, W: int, frame: bool, vi: int, kinks: bool, sw: dict[str, Any], previous: bool = False,
    rest_rhs: Any = None,
) -> Any:  # fmt: skip
    """The lane ``ti.func`` that advances a thread's lanes to output step ``target`` on sub-steps
    in place: ``step`` the stepper's lane step, ``vi`` the model's speed row (-1 none), ``kinks``
    the kink landing compiled in, ``sw`` the switch landing's pieces (empty: none), ``previous``
    the step takes each lane's previous sub-step as its seventh argument, ``rest_rhs`` the
    model's lane (f, J) for the exact propagator at rest (None: no rest path)."""
    switched = bool(sw)
    rest = rest_rhs is not None
    n_rest = n * n if rest else 1  # the rows of the kept e^{hJ}
    expm = make_expm_compact(n, W) if rest else None
    if rest:
        rest_rhs = rhs_in_own_block(rest_rhs, n, W)
    take_step = step
    if not previous:

        @ti.func
        def take_step(X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(), C: ti.template(),
                      aux: ti.template(), h_prev: ti.template()):  # fmt: skip
            """The stepper's step, which does not take the previous sub-step."""
            return step(X, Q, P, h, C, aux)

    first_crossing, jump = sw.get("first_crossing"), sw.get("jump")
    bracket, take_trial, trial_length = sw.get("bracket"), sw.get("take_trial"), sw.get("trial_length")
    B_GS, B_ZC = block(n, F_GS), block(n, F_ZCOL)
    HPc, HXc = single(n, F_HPREV), single(n, F_HCROSS)

    @ti.func
    def rest_step(X: ti.template(), Qm: ti.template(), Pe: ti.template(), t_rem: ti.template(),
                  active: ti.template(), hprev: ti.template(), E: ti.template(), hE: ti.template(),
                  trJ: ti.template()):  # fmt: skip
        """The exact step at rest of the lanes ``active`` over their remaining time t_rem [s]: the
        state stays, the frame takes e^{hJ} (E, formed where the lane's last one was for another
        length hE, in place, with tr J), and the start frame's Rayleigh quotients where the
        quadrature's trapezoid is open. Returns (frame, trace integral, h, Rayleigh quotients)."""
        h = ti.select(active, t_rem, 0.0)
        fresh = active & (hE != h)
        rq = const_matrix(0.0, n, W)
        if (fresh | (active & (hprev != 0.0))).sum() > 0:
            _F, JR = rest_rhs(X, Pe)
            if fresh.sum() > 0:
                EN = const_matrix(0.0, n * n, W)
                if OWN_BLOCK:
                    EN = expm(ti.Matrix.rows([h * JR[r, :] for r in ti.static(range(n * n))]))
                E = select_rows(fresh, EN, E)
                hE = ti.select(fresh, h, hE)
                trJ = ti.select(fresh, lane_sum([JR[r * n + r, :] for r in ti.static(range(n))]), trJ)
            if ti.static(frame):
                rq = rayleigh_quotients(Qm, tangent_product(JR, Qm))
        Q1 = Qm
        if ti.static(frame):
            Q1 = tangent_product(E, Qm)
        return Q1, h * trJ, h, rq

    @ti.func
    def sub_steps(facc: ti.template(), pt: ti.template(), live: ti.template(), X: ti.template(), Qm: ti.template(),
                  Pe: ti.template(), C: ti.template(), aux: ti.template(), lg: ti.template(), tr: ti.template(),
                  vmin: ti.template(), hmin: ti.template(), flips: ti.template(), nrk: ti.template(),
                  nsw: ti.template(), done: ti.template(), alive: ti.template(), failed_at: ti.template(),
                  st: ti.template(), iacc: ti.template(), target: ti.template(), max_sub: ti.template(),
                  nbis: ti.template(), dt: ti.template(), big: ti.template()):  # fmt: skip
        """Advance X, Qm and the accumulators of the lanes ``alive`` (in place) until each has
        completed output step ``target`` or failed (status 1: non-finite, 2: over ``max_sub``
        sub-steps in one output step)."""
        lgs = gather_cols(facc, pt, B_GS, n)
        zc = gather_cols(facc, pt, B_ZC, n)
        hprev = gather_col(facc, pt, HPc)
        hcross = gather_col(facc, pt, HXc)
        nland = gather_col(iacc, pt, I_NLAND)
        still = ti.cast(gather_col(iacc, pt, I_STILL), ti.i32)
        nrest = gather_col(iacc, pt, I_NREST)
        E = const_matrix(0.0, n_rest, W)  # at rest: e^{hE J}, tr J
        hE = const_vector(-1.0, W)
        trJ = const_vector(0.0, W)
        pos = ti.cast(gather_col(iacc, pt, I_DONE), ti.i32)
        nsub = const_vector(0, W, ti.i32)
        t_rem = ti.Vector([dt for _ in ti.static(range(W))], ti.f64)
        active = alive & (pos < target)
        prod = const_matrix(1.0, n, W)
        # kink landing, per lane: trial 0 is the whole sub-step; where it crosses a kink
        # (the branch changes at a stage state or its end), trials 1..nbis bisect for it:
        # the sub-step is cut to the longest trial lo that stays on the start's branch and
        # the next one crosses with 2 (hi - lo). RK4 across a kink has an O(h |jump of J|)
        # error, this leaves O(h 2^-nbis |jump|); lo = 0 (kink within h / 2^nbis of the
        # start) keeps the whole sub-step.
        trial = const_vector(0, W, ti.i32)
        lo = const_vector(0.0, W)
        hi = const_vector(0.0, W)
        X0 = X
        Q0 = Qm
        tr0 = tr
        h0 = hmin
        rq0 = lg
        XK = X
        QK = Qm
        trK = tr
        landed = const_vector(0, W, ti.i32)  # the last sub-step ended on a switch
        # switch landing, per lane: a sub-step that leaves a frozen side is not taken;
        # the lane goes into regula falsi (rf) on its length, one trial per iteration
        # of this loop (the one step call, so the model is inlined once), with the
        # bracket below, and takes the end past the crossing when it has converged
        rf = const_vector(0, W, ti.i32)
        ksw = const_vector(0, W, ti.i32)  # the switch being located
        rfit = const_vector(0, W, ti.i32)  # trials taken
        sm = const_vector(0.0, W)  # frozen side's sign
        sfa = const_vector(0.0, W)  # g m at the bracket's ends (Illinois-halved)
        sfb = const_vector(0.0, W)
        sgb = const_vector(0.0, W)  # g m at the end past the crossing
        stol = const_vector(0.0, W)
        sa = const_vector(0.0, W)  # the bracket on the sub-step length
        sb = const_vector(0.0, W)
        sh = const_vector(0.0, W)  # the whole sub-step's length
        slast = const_vector(0, W, ti.i32)
        Xc = X  # the end past the crossing: state, frame, trace integral, rq of the whole sub-step
        Qc = Qm
        trc = tr
        rqc = lg
        it = 0
        while active.sum() > 0:
            it += 1
            # what the iteration's sub-step gives every lane (assigned by one of the two paths)
            X1, Q1, rq = X, Qm, const_matrix(0.0, n, W)
            dtr, h = const_vector(0.0, W), const_vector(0.0, W)
            commit = active
            ex = const_vector(0, W, ti.i32)  # lanes on the exact propagator at rest
            jumped = const_vector(0, W, ti.i32)  # sub-steps cut at a switch
            ldet = const_vector(0.0, W)
            nrm_pre = const_matrix(1.0, n, W)
            moving = active  # the lanes that take the stepper's sub-step
            go = 1  # (without the rest path: always, a constant the compiler folds)
            if ti.static(rest):
                moving = active & (still == 0)
                go = ti.cast(moving.sum() > 0, ti.i32)
            if go:
                h_arg = t_rem
                if ti.static(kinks):
                    h_arg = ti.select(hcross > 0.0, ti.min(t_rem, hcross), t_rem)
                    h_arg = ti.select(trial > 0, 0.5 * (lo + hi), h_arg)
                if ti.static(switched):
                    if rf.sum() > 0:
                        h_arg = ti.select(rf, trial_length(sa, sb, sfa, sfb), h_arg)
                X1, Q1, dtr, h, rq, kinked = take_step(X, Qm, Pe, h_arg, C, aux, hprev)
                commit = moving
                kact = moving
                if ti.static(switched):
                    kact = moving & (rf == 0)
                    commit = kact
                if OWN_BLOCK:  # the kink landing in a block of its own (compile time: OWN_BLOCK)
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
                        bis = (first == 0) & moving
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
            if ti.static(rest):  # lanes at rest: the exact propagator instead
                at_rest = active & (still != 0)
                if at_rest.sum() > 0:
                    Qr, dtr_r, h_r, rq_r = rest_step(X, Qm, Pe, t_rem, at_rest, hprev, E, hE, trJ)
                    X1 = select_rows(at_rest, X, X1)
                    if ti.static(frame):
                        Q1 = select_rows(at_rest, Qr, Q1)
                    dtr = ti.select(at_rest, dtr_r, dtr)
                    h = ti.select(at_rest, h_r, h)
                    rq = select_rows(at_rest, rq_r, rq)
                    commit = ti.select(at_rest, 1, commit)
                    jumped = ti.select(at_rest, 0, jumped)
                    ex = at_rest
            if OWN_BLOCK:  # what follows the sub-step in a block of its own (compile time: OWN_BLOCK)
                ok = commit
                clear_nonfinite_states(ok, X1, big)
                nrm = const_matrix(1.0, n, W)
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
                    hz = h
                    if ti.static(rest):  # an exact step closes the open trapezoid at its start ...
                        wq = ti.select(ex != 0, 0.5 * hprev, wq)
                        hz = ti.select(ex != 0, 0.0, h)
                    zq = ti.abs(rq) * ti.Matrix.rows([hz for _ in ti.static(range(n))])  # |rq_j| h
                    lg = select_rows(adv, lg + ti.Matrix.rows([wq for _ in ti.static(range(n))]) * rq, lg)
                    if ti.static(rest):  # ... and adds the exact integral of q_j^T J q_j, ln R_jj
                        if ex.sum() > 0:
                            lg = select_rows(adv & (ex != 0), lg + log(nrm), lg)
                    if ti.static(switched):  # the saltation's own QR factor, ln diag R(S Q)
                        if jumped.sum() > 0:
                            lg = select_rows(adv & jumped, lg + log(nrm) - log(nrm_pre), lg)
                    zc = select_rows(adv, ti.max(zc, zq), zc)
                    multiply_norms(lgs, prod, nrm, adv, it % LOG_EVERY == 0)
                if ti.static(rest):  # no trapezoid open after an exact step
                    hprev = ti.select(adv, ti.select(ex != 0, 0.0, h), hprev)
                else:
                    hprev = ti.select(adv, h, hprev)
                if ti.static(rest):  # at rest: the committed sub-step left X as it was
                    same = adv
                    for r in ti.static(range(n)):
                        same &= X1[r, :] == X[r, :]
                    still = ti.select(adv, ti.cast(same, ti.i32), still)
                    nrest += ti.cast(adv & (ex != 0), ti.i64)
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
        if OWN_BLOCK:  # the stores, likewise
            if ti.static(frame):
                lgs += log(prod)
            put_cols(facc, pt, live, B_GS, lgs)
            put_cols(facc, pt, live, B_ZC, zc)
            for lane in ti.static(range(W)):
                if live[lane]:
                    facc[pt[lane], HPc] = hprev[lane]
                    facc[pt[lane], HXc] = hcross[lane]
                    iacc[pt[lane], I_NLAND] = nland[lane]
                    if ti.static(rest):
                        iacc[pt[lane], I_STILL] = still[lane]
                        iacc[pt[lane], I_NREST] = nrest[lane]

    return sub_steps
