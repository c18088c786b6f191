"""The step loop, written once in lane form: W points per thread, W = 1 the one-point kernel.

For each thread (W points, maybe of several parameter cases) the kernel loads the state, tangent
frame and accumulators of its lanes, advances them by the launch's output steps with the
stepper's ``ti.func``, re-orthonormalises by modified Gram-Schmidt (Benettin et al., Meccanica 15,
1980; Wolf et al., Physica D 16, 1985: the paper's eq. 9), accumulates the log norms, marks lanes
whose state or frame left the finite numbers, keeps per-point diagnostics, and stores everything
back so the next launch continues from there. Lanes that fail stop updating while their
lane-mates go on.

Two drivers advance the lanes, chosen by the stepper's ``substeps``: :mod:`.fixed_steps` (one step
of dt per output step) and :mod:`.sub_steps` (each lane on sub-steps of its own size, with the
kink landing). Both share the accumulator layout and its pieces (:mod:`.accumulators`). Where the
model names switching surfaces across which f jumps (``Model.switch_lanes``) and the run has
saltation on, both freeze each lane's side of every surface for a step, land on each crossing and
map the frame by the saltation matrix (:mod:`.switches`); the crossing's ln |det S| joins the
trace integral and, for sub-steps, the quadrature. Lanes whose switches do not jump (the 3- and
5-DOF models at delta = 0) or runs without saltation take the arithmetic without the landing.
Taichi inlines every ``ti.func`` into the one kernel, so the split into modules leaves the compiled
code as it was in one closure.

With the frame off (``frame`` False) only the state and the integral of tr J are advanced: the
exponent sum as the time average of tr J, without Gram-Schmidt.
"""

from typing import Any

import taichi as ti

from .accumulators import (  # noqa: F401  (the layout, used through this module by the driver)
    C_BIG,
    C_DT,
    C_MAXSUB,
    C_NBIS,
    C_NSTEPS,
    C_RENORM,
    C_SALT,
    C_STEP0,
    F_ACC,
    F_GS,
    F_HCROSS,
    F_HMIN,
    F_HPREV,
    F_PEND,
    F_TRACE,
    F_VMIN,
    F_ZCOL,
    I_DONE,
    I_FAIL,
    I_FLIPS,
    I_NLAND,
    I_NREST,
    I_NRK,
    I_NSWITCH,
    I_STILL,
    LOG_EVERY,
    N_CFG_F,
    N_CFG_I,
    N_INT,
    block,
    float_columns,
    int_columns,
    put_cols,
    single,
)
from .fixed_steps import build_fixed_steps
from .lanes import OWN_BLOCK, const_matrix, const_vector, gather_col, gather_cols, gather_frame, gather_params
from .sub_steps import build_sub_steps
from .switches import make_switching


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
    if substeps:
        rest_rhs = model.rhs_jac_lanes if stepper.exact_at_rest else None
        drive = build_sub_steps(step, n, W, frame, vi, kinks, sw, bool(stepper.previous_step), rest_rhs)
    else:
        drive = build_fixed_steps(step, n, W, frame, vi, sw)
    B_ACC = block(n, F_ACC)
    TRc, VMc, HMc = (single(n, k) for k in (F_TRACE, F_VMIN, F_HMIN))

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
                Qm = const_matrix(0.0, nn, W)
                if ti.static(frame):
                    Qm = gather_frame(Q, pt, n)
                live = alive  # the lanes whose point this thread stores back
                lg = gather_cols(facc, pt, B_ACC, n)  # fixed: GS logs; sub-steps: the quadrature
                tr = gather_col(facc, pt, TRc)
                vmin = gather_col(facc, pt, VMc)
                hmin = gather_col(facc, pt, HMc)
                flips = gather_col(iacc, pt, I_FLIPS)
                nrk = gather_col(iacc, pt, I_NRK)
                st = const_vector(0, W, ti.i32)
                failed_at = const_vector(-1, W, ti.i32)
                done = const_vector(0, W, ti.i32)
                if ti.static(not substeps):
                    drive(facc, pt, live, X, Qm, Pe, C, aux, lg, tr, vmin, hmin, flips, nrk, nsw, done, alive,
                          failed_at, st, step0, nsteps, renorm, dt, big)  # fmt: skip
                else:
                    drive(facc, pt, live, X, Qm, Pe, C, aux, lg, tr, vmin, hmin, flips, nrk, nsw, done, alive,
                          failed_at, st, iacc, target, max_sub, nbis, dt, big)  # fmt: skip
                if OWN_BLOCK:  # the stores in a block of their own, beside the step loop's (compile time)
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
