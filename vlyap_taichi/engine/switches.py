"""Switches of the right-hand side, in lane form: land on each crossing and map the frame across it.

Where a model names switching surfaces g_k(x) = 0 across which f jumps (``Model.switch_lanes``),
the step loop freezes each lane's side of every surface for a step (one extra row per switch in
the lane parameter matrix, +1 or -1, read by the model's ``rhs_jac_lanes``), so each step
integrates one smooth field. A step that ends on the other side of a surface is cut: the crossing
time is located on the frozen-side step as a smooth function of its length (Illinois regula falsi,
to |g| <= SWITCH_TOL times g's change over the step), the partial step is taken to it, the frame
is mapped by the saltation matrix

    S = I + (f+ - f-) n^T / (n^T f-),   n = grad g_k, f-/f+ the fields of the old/new side there

(Mueller, Chaos Solitons Fractals 5, 1995; Leine & Nijmeijer, Dynamics and Bifurcations of
Non-Smooth Mechanical Systems, 2004, ch. 3), whose determinant n^T f+ / n^T f- enters the
exponent sum, and the lane's side flips. Lanes whose switches are not genuine jumps (the model's
``active`` mask) or runs without saltation keep the rows 0: f takes the side the state is on and
nothing here changes a bit of their arithmetic.
"""

from typing import Any

import taichi as ti

from ..elementary import log
from .lanes import gather_cols

#: a crossing is located to |g| <= SWITCH_TOL * |change of g over the step| past it (or the
#: bracket to 1e-15 of the step): the crossing time to ~1e-12 of the step, far below RK4's error
SWITCH_TOL = 1e-12
#: a step that starts within ON_SURFACE * (g's change over the step) of the surface it just landed
#: on (a landed state lies within SWITCH_TOL) and leaves the new side again is a sliding contact
ON_SURFACE = 1e-9
#: pieces a fixed step is cut into at most (crossings per step + 1; a lane still crossing after
#: them, e.g. sliding along a surface, takes the rest of its step without landing)
MAX_PIECES = 4
#: regula falsi iterations at most per crossing (Illinois converges superlinearly: ~6-10 used)
SWITCH_ITERS = 60


def make_switching(model: Any, W: int, frame: bool) -> dict[str, Any]:
    """The lane ``ti.func``s of the switch machinery for ``model``: ``extend``, ``first_crossing``,
    ``jump``, and the regula falsi's ``bracket``, ``trial_length``, ``take_trial``, which both
    drivers of the step loop run as iterations of that loop (see each)."""
    n = model.n
    ns = model.n_switches
    P = model.n_params
    rhs = model.rhs_jac_lanes
    switches = model.switch_lanes

    @ti.func
    def put_rows(mask: ti.template(), A: ti.template(), B: ti.template()):
        """In place: B's lanes where mask is set become A's (A, B (rows, W))."""
        for r in ti.static(range(A.n)):
            for lane in ti.static(range(W)):
                B[r, lane] = ti.select(mask[lane], A[r, lane], B[r, lane])

    @ti.func
    def row_of(A: ti.template(), k: ti.template()):
        """Lane vector A[k[lane], lane] for a per-lane row index k (W,) (0 where k is out of range)."""
        v = ti.Vector.zero(ti.f64, W)
        for j in ti.static(range(A.n)):
            v = ti.select(k == j, A[j, :], v)
        return v

    @ti.func
    def extend(Pm: ti.template(), X: ti.template(), iacc: ti.template(), pt: ti.template(), on: ti.template()):
        """Pm with one row per switch appended: the side stored in iacc's columns after the
        counters (+1/-1) where set, else the state's side (sgn(g), sgn(0) = +1), in the lanes
        ``on`` whose switches jump; 0 elsewhere."""
        stored = ti.cast(gather_cols(iacc, pt, iacc.shape[1] - ns, ns), ti.f64)
        G, _DG, active = switches(X, Pm)
        live = on & (active != 0)
        return ti.Matrix.rows(
            [Pm[k, :] for k in ti.static(range(P))]
            + [
                ti.select(live, ti.select(stored[j, :] != 0.0, stored[j, :], ti.select(G[j, :] >= 0.0, 1.0, -1.0)), 0.0)
                for j in ti.static(range(ns))
            ]
        )

    @ti.func
    def first_crossing(Xa: ti.template(), Xb: ti.template(), Pe: ti.template(), landed: ti.template()):
        """Per lane, the switch whose frozen side the step Xa -> Xb left first (by the linear
        estimate of the crossing time), -1 where it left none. A lane that ``landed`` on a
        crossing at Xa, started on the surface (within ON_SURFACE) or beyond it and left the new
        side again (its field turns it back: a sliding contact, with no transversal crossing to
        land on) takes the side it ended on, in place, without a crossing: so a lane never
        chatters at zero progress."""
        Ga, _DGa, _a = switches(Xa, Pe)
        Gb, _DGb, _b = switches(Xb, Pe)
        k = ti.Vector([-1 for _ in ti.static(range(W))], ti.i32)
        best = ti.Vector([2.0 for _ in ti.static(range(W))], ti.f64)
        for j in ti.static(range(ns)):
            m = Pe[P + j, :]
            ga, gb = m * Ga[j, :], m * Gb[j, :]  # > 0 on the frozen side
            left = (m != 0.0) & (gb < 0.0)
            est = ti.max(ga, 0.0) / (ti.max(ga, 0.0) - gb)
            back = landed & left & (ga <= ON_SURFACE * (ga - gb))
            take = left & (back == 0) & (est < best)
            k = ti.select(take, j, k)
            best = ti.select(take, est, best)
            for lane in ti.static(range(W)):
                Pe[P + j, lane] = ti.select(back[lane], -Pe[P + j, lane], Pe[P + j, lane])
        return k

    @ti.func
    def bracket(X0: ti.template(), X1: ti.template(), Pe: ti.template(), k: ti.template(), h: ti.template()):
        """Regula falsi on a step X0 -> X1 of length h across switch k: the frozen side's sign m
        and g m at both ends (> 0 on the frozen side), and the tolerance on g m past the crossing."""
        G0, _D0, _a0 = switches(X0, Pe)
        G1, _D1, _a1 = switches(X1, Pe)
        m = row_of(ti.Matrix.rows([Pe[P + j, :] for j in ti.static(range(ns))]), k)
        fa = ti.max(m * row_of(G0, k), 0.0)
        fb = m * row_of(G1, k)
        return m, fa, fb, SWITCH_TOL * (fa - fb)

    @ti.func
    def trial_length(a: ti.template(), b: ti.template(), fa: ti.template(), fb: ti.template()):
        """The next Illinois trial step length [s] in the bracket (a, b) (bisection outside it)."""
        t = (a * fb - b * fa) / (fb - fa)
        return ti.select((t > a) & (t < b), t, 0.5 * (a + b))

    @ti.func
    def take_trial(Xt: ti.template(), Qt: ti.template(), trt: ti.template(), ht: ti.template(), Pe: ti.template(),
                   m: ti.template(), k: ti.template(), todo: ti.template(), Xc: ti.template(), Qc: ti.template(),
                   trc: ti.template(), gb: ti.template(), a: ti.template(), b: ti.template(), fa: ti.template(),
                   fb: ti.template(), last: ti.template()):  # fmt: skip
        """In place, for the lanes ``todo``: a regula-falsi trial of length ht ending at Xt (frame
        Qt, trace integral trt) becomes the end past the crossing (Xc, Qc, trc, g m = gb) if it
        lies past it, and the Illinois bracket (a, b; g m = fa, fb; last end moved) narrows."""
        Gt, _Dt, _at = switches(Xt, Pe)
        ft = m * row_of(Gt, k)
        right = todo & (ft < 0.0)  # past the crossing: the new end b
        left = todo & (ft >= 0.0)
        put_rows(right, Xt, Xc)
        if ti.static(frame):
            put_rows(right, Qt, Qc)
        for lane in ti.static(range(W)):
            trc[lane] = ti.select(right[lane], trt[lane], trc[lane])
            gb[lane] = ti.select(right[lane], ft[lane], gb[lane])
            fa[lane] = ti.select(left[lane] & (last[lane] == -1), 0.5 * fa[lane], fa[lane])
            fb[lane] = ti.select(right[lane] & (last[lane] == 1), 0.5 * fb[lane], fb[lane])
            b[lane] = ti.select(right[lane], ht[lane], b[lane])
            fb[lane] = ti.select(right[lane], ft[lane], fb[lane])
            a[lane] = ti.select(left[lane], ht[lane], a[lane])
            fa[lane] = ti.select(left[lane], ft[lane], fa[lane])
            last[lane] = ti.select(right[lane], -1, ti.select(left[lane], 1, last[lane]))

    @ti.func
    def jump(Xc: ti.template(), Q: ti.template(), Pe: ti.template(), k: ti.template(), cr: ti.template()):
        """At the crossing Xc of switch k in the lanes ``cr``: flip the frozen side (Pe, in place),
        map the frame Q by the saltation matrix (in place) and return ln |det S| = ln |n^T f+ /
        n^T f-| (0 elsewhere, or where n^T f- or n^T f+ is 0: a grazing contact, left unmapped)."""
        Fm = ti.Matrix.zero(ti.f64, n, W)
        Fp = ti.Matrix.zero(ti.f64, n, W)
        for side in range(2):  # f- then f+, one inlined copy of the model
            F, _JJ = rhs(Xc, Pe)
            if side == 0:
                Fm = F
                for j in ti.static(range(ns)):
                    for lane in ti.static(range(W)):
                        Pe[P + j, lane] = ti.select(cr[lane] & (k[lane] == j), -Pe[P + j, lane], Pe[P + j, lane])
            else:
                Fp = F
        _G, DG, _act = switches(Xc, Pe)
        nv = [row_of(ti.Matrix.rows([DG[j * n + a, :] for j in ti.static(range(ns))]), k) for a in ti.static(range(n))]
        nfm = ti.Vector.zero(ti.f64, W)
        nfp = ti.Vector.zero(ti.f64, W)
        for a in ti.static(range(n)):
            nfm += nv[a] * Fm[a, :]
            nfp += nv[a] * Fp[a, :]
        map_ = cr & (nfm != 0.0) & (nfp != 0.0)
        inv = ti.select(map_, 1.0 / ti.select(map_, nfm, 1.0), 0.0)
        if ti.static(frame):
            for b in ti.static(range(n)):
                nq = ti.Vector.zero(ti.f64, W)
                for a in ti.static(range(n)):
                    nq += nv[a] * Q[a * n + b, :]
                c = nq * inv
                for a in ti.static(range(n)):
                    d = (Fp[a, :] - Fm[a, :]) * c
                    for lane in ti.static(range(W)):
                        Q[a * n + b, lane] += d[lane]
        return ti.select(map_, log(ti.abs(ti.select(map_, nfp * inv, 1.0))), 0.0)

    return dict(
        extend=extend,
        first_crossing=first_crossing,
        bracket=bracket,
        trial_length=trial_length,
        take_trial=take_trial,
        jump=jump,
    )
