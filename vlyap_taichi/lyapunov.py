"""The Lyapunov-spectrum kernel and its reusable low-level driver.

Method: Benettin, Galgani, Giorgilli & Strelcyn, Meccanica 15 (1980) 9-30 and Wolf, Swift,
Swinney & Vastano, Physica D 16 (1985) 285 (the paper's "Wolf method", its eq. 9): carry an
orthonormal tangent frame Q with the state, integrate Q' = J(x) Q, re-orthonormalise by modified
Gram-Schmidt every ``renorm`` steps and accumulate the logs of the norms; exponent i =
accumulated log_i / elapsed time. One Taichi thread per initial point (x, Q, accumulators live in
device arrays between chunked launches, so callers get progress and intermediate spectra).

Two levels, as in ChaosTools.jl: :class:`LyapunovRun` is the reusable object (advance, snapshot,
status); :func:`lyapunov_spectrum` is the one call for the common case.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import taichi as ti

from . import backend
from .integrators import RK4, Integrator, make_rk4_step
from .lanes import build_advance_lanes, build_advance_lanes_adaptive, lanes_for
from .models.base import Model

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_LIMIT = 2
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "failed: state or tangent frame not finite (or a frame vector collapsed)",
    STATUS_STEP_LIMIT: "failed: adaptive sub-step limit reached within one output step",
}

#: the adaptive method reports a direction's exponent from the Gram-Schmidt logs where RK4
#: resolved it (max |q_j^T J q_j| * h <= Z_RESOLVED along the run), else from the quadrature
Z_RESOLVED = 0.25

#: adaptive lane kernel: launches of at most this many output steps, the points regrouped by the
#: sub-steps each took in the previous one (lane-mates of similar cost; measured: 98 % of the lane
#: slots busy on the 3-DOF low-road grid, against 92 % when regrouped every 500 steps)
REGROUP_STEPS = 100

#: float diagnostics per point: min |vx| [m/s], smallest step [s]
DIAG_F = ("min_abs_vx", "min_step")
#: integer diagnostics per point: sign changes of vx, RK4 steps taken, sub-steps shortened to land
#: on a kink of the model (adaptive method; each costs ``Integrator.kink_bisections`` trial steps)
DIAG_I = ("vx_sign_changes", "rk4_steps", "kink_landings")


def make_gram_schmidt(n: int) -> Callable[..., Any]:
    """A ``ti.func`` ``gram_schmidt(Q) -> (Q_orthonormal, log_norms)`` for n x n frames."""

    @ti.func
    def gram_schmidt(Q: ti.template()):
        """Modified Gram-Schmidt on the columns of Q; returns the frame and ln of the n norms."""
        logs = ti.Vector.zero(ti.f64, n)
        R = Q
        for j in ti.static(range(n)):
            nrm2 = 0.0
            for r in ti.static(range(n)):
                nrm2 += R[r, j] * R[r, j]
            nrm = ti.sqrt(nrm2)
            logs[j] = ti.log(nrm)
            inv = 1.0 / nrm
            for r in ti.static(range(n)):
                R[r, j] *= inv
            for k in ti.static(range(j + 1, n)):
                dot = 0.0
                for r in ti.static(range(n)):
                    dot += R[r, j] * R[r, k]
                for r in ti.static(range(n)):
                    R[r, k] -= dot * R[r, j]
        return R, logs

    return gram_schmidt


_KERNELS: dict[tuple[Any, ...], Any] = {}


def _build_advance(model: Model, adaptive: bool) -> Any:
    n = model.n
    P = model.n_params
    vi = model.speed_index
    rhs_jac = model.rhs_jac
    has_kinks = adaptive and model.kink_branch is not None
    rk4_step = make_rk4_step(rhs_jac, n, model.inertia, vi, model.kink_branch if has_kinks else None)
    gram_schmidt = make_gram_schmidt(n)
    big = 1e300

    @ti.kernel
    def advance(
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
        ti.loop_config(block_dim=8)
        slow = ti.Vector([v_slow, rho_slow, t_cross, rho_min], ti.f64)
        for t in range(idx.shape[0]):
            i = idx[t]
            if status[i] == 0:
                c = case[i]
                p = ti.Vector([params[c, k] for k in ti.static(range(P))], ti.f64)
                xv = ti.Vector([x[i, a] for a in ti.static(range(n))], ti.f64)
                Qm = ti.Matrix([[Q[i, a, b] for b in ti.static(range(n))] for a in ti.static(range(n))], ti.f64)
                lg = ti.Vector([acc[i, a] for a in ti.static(range(n))], ti.f64)
                lgs = ti.Vector([acc_gs[i, a] for a in ti.static(range(n))], ti.f64)
                h_prev = diag_f[i, 2]
                zc = ti.Vector([zcol[i, a] for a in ti.static(range(n))], ti.f64)
                tr = trace[i]
                vmin = diag_f[i, 0]
                hmin = diag_f[i, 1]
                flips = diag_i[i, 0]
                nrk = diag_i[i, 1]
                nland = diag_i[i, 2]
                h_cross = 0.0
                st = 0
                done = 0
                for s in range(nsteps):
                    if ti.static(adaptive):
                        t_rem = dt
                        nsub = 0
                        while t_rem > 1e-12 * dt and st == 0:
                            # one RK4 call site (keeps the compile time): trial 0 is the whole
                            # sub-step; where it crosses a kink of the model (kink_branch changes),
                            # trials 1..nbis bisect for the kink: the sub-step is cut to the longest
                            # trial lo that stays on the start's branch and the next one crosses
                            # with 2 (hi - lo). RK4 across a kink has an O(h |jump of J|) error,
                            # this leaves O(h 2^-nbis |jump|); lo = 0 (kink within h / 2^nbis of
                            # the start) keeps the whole sub-step.
                            h_try = t_rem
                            if h_cross > 0.0:  # the short step across the kink just landed on
                                h_try = ti.min(t_rem, h_cross)
                            lo = 0.0
                            hi = 0.0
                            trial = 0
                            x1 = xv
                            Q1 = Qm
                            dtr = 0.0
                            h = 0.0
                            rq = ti.Vector.zero(ti.f64, n)
                            xk = xv
                            Qk = Qm
                            trk = 0.0
                            while True:
                                xt, Qt, trt, ht, _rho, rqt, kinked = rk4_step(xv, Qm, p, h_try, True, zmax, slow)
                                if trial == 0:
                                    x1 = xt
                                    Q1 = Qt
                                    dtr = trt
                                    h = ht
                                    rq = rqt
                                    hi = ht
                                    if ti.static(not has_kinks):
                                        break
                                    if h_cross > 0.0 or nbis == 0 or kinked == 0:
                                        break
                                else:
                                    if kinked == 0:
                                        lo = ht
                                        xk = xt
                                        Qk = Qt
                                        trk = trt
                                    else:
                                        hi = h_try
                                    if trial == nbis:
                                        break
                                trial += 1
                                h_try = 0.5 * (lo + hi)
                            h_cross = 0.0
                            if lo > 0.0:
                                x1 = xk
                                Q1 = Qk
                                dtr = trk
                                h = lo
                                h_cross = 2.0 * (hi - lo)
                                nland += 1
                            t_rem -= h
                            Qn, logs = gram_schmidt(Q1)
                            ok = True
                            for a in ti.static(range(n)):
                                if not (ti.abs(x1[a]) <= big and ti.abs(logs[a]) <= big):
                                    ok = False
                            nsub += 1
                            if not ok:
                                st = 1
                            elif nsub > max_sub:
                                st = 2
                            else:
                                if ti.static(vi >= 0):
                                    if (x1[vi] >= 0.0) != (xv[vi] >= 0.0):
                                        flips += 1
                                # continuous-QR exponents: trapezoid of q_j^T J q_j over the
                                # sub-step boundaries (rq is taken at this sub-step's start)
                                lg += (0.5 * (h_prev + h)) * rq
                                zc = ti.max(zc, ti.abs(rq) * h)
                                h_prev = h
                                lgs += logs
                                xv = x1
                                Qm = Qn
                                tr += dtr
                                hmin = ti.min(hmin, h)
                                nrk += 1
                                if ti.static(vi >= 0):
                                    vmin = ti.min(vmin, ti.abs(xv[vi]))
                    else:
                        x1, Q1, dtr, h, rho, rq, _k = rk4_step(xv, Qm, p, dt, False, 0.0, slow)
                        ok = True
                        for a in ti.static(range(n)):
                            if not ti.abs(x1[a]) <= big:
                                ok = False
                        if (step0 + s + 1) % renorm == 0:
                            Qn, logs = gram_schmidt(Q1)
                            for a in ti.static(range(n)):
                                if not ti.abs(logs[a]) <= big:
                                    ok = False
                            Q1 = Qn
                            if ok:
                                lg += logs
                        if not ok:
                            st = 1
                        else:
                            if ti.static(vi >= 0):
                                if (x1[vi] >= 0.0) != (xv[vi] >= 0.0):
                                    flips += 1
                                vmin = ti.min(vmin, ti.abs(x1[vi]))
                            xv = x1
                            Qm = Q1
                            tr += dtr
                            hmin = ti.min(hmin, dt)
                            nrk += 1
                    if st != 0:
                        status[i] = st
                        fail_step[i] = step0 + s
                        break
                    done += 1
                for a in ti.static(range(n)):
                    x[i, a] = xv[a]
                    acc[i, a] = lg[a]
                    acc_gs[i, a] = lgs[a]
                    zcol[i, a] = zc[a]
                    for b in ti.static(range(n)):
                        Q[i, a, b] = Qm[a, b]
                trace[i] = tr
                steps_done[i] += done
                diag_f[i, 0] = vmin
                diag_f[i, 1] = hmin
                diag_f[i, 2] = h_prev
                diag_i[i, 0] = flips
                diag_i[i, 1] = nrk
                diag_i[i, 2] = nland

    return advance


def _build_rayleigh(model: Model) -> Any:
    n, P, rhs_jac = model.n, model.n_params, model.rhs_jac

    @ti.kernel
    def rayleigh(
        x: ti.types.ndarray(dtype=ti.f64, ndim=2),
        Q: ti.types.ndarray(dtype=ti.f64, ndim=3),
        params: ti.types.ndarray(dtype=ti.f64, ndim=2),
        case: ti.types.ndarray(dtype=ti.i32, ndim=1),
        out: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ):
        for i in range(x.shape[0]):
            c = case[i]
            p = ti.Vector([params[c, k] for k in ti.static(range(P))], ti.f64)
            xv = ti.Vector([x[i, a] for a in ti.static(range(n))], ti.f64)
            _, J = rhs_jac(xv, p)
            for j in ti.static(range(n)):
                acc = 0.0
                for r in ti.static(range(n)):
                    Jq = 0.0
                    for k in ti.static(range(n)):
                        Jq += J[r, k] * Q[i, k, j]
                    acc += Q[i, r, j] * Jq
                out[i, j] = acc

    return rayleigh


def uses_lanes(model: Model, integrator: Integrator) -> bool:
    """Whether a lane kernel of :mod:`vlyap_taichi.lanes` advances the points (several per
    thread): for models with a lane form, except the adaptive method of models with kinks it
    lands on (its bisections live in the one-point kernel only)."""
    if model.rhs_jac_lanes is None:
        return False
    return not (integrator.adaptive and integrator.kink_bisections > 0 and model.kink_branch is not None)


def advance_kernel(model: Model, integrator: Integrator, lanes: bool = False) -> Any:
    """The compiled (cached) chunk kernel for a model and a method: the one-point kernel, or with
    ``lanes`` the lane kernel of that method (several points per thread)."""
    key = (id(model), model.name, integrator.adaptive, lanes)
    if key not in _KERNELS:
        if lanes:
            build = build_advance_lanes_adaptive if integrator.adaptive else build_advance_lanes
            _KERNELS[key] = build(model, lanes_for(model.n))
        else:
            _KERNELS[key] = _build_advance(model, integrator.adaptive)
    return _KERNELS[key]


def initial_frame(n: int, count: int, kind: str = "identity", seed: int | None = None) -> np.ndarray:
    """Initial tangent frames, shape (count, n, n): the identity, or random orthonormal (QR of a
    seeded Gaussian matrix, sign-fixed so it is Haar-distributed), the same for every point."""
    if kind == "identity":
        return np.broadcast_to(np.eye(n), (count, n, n)).copy()
    if kind == "random":
        rng = np.random.default_rng(seed)
        q, r = np.linalg.qr(rng.standard_normal((n, n)))
        q = q * np.sign(np.diag(r))
        return np.broadcast_to(q, (count, n, n)).copy()
    raise ValueError(f"unknown initial frame '{kind}'; choose identity or random[:SEED]")


def _pending_logs(Q: np.ndarray) -> np.ndarray:
    """ln of the Gram-Schmidt norms of not-yet-renormalised frames (zero for orthonormal ones)."""
    _, r = np.linalg.qr(Q)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(np.abs(np.diagonal(r, axis1=-2, axis2=-1)))


@dataclass
class Snapshot:
    """Spectra of every point at one time (natural-log exponents divided by ln(log_base))."""

    t: float
    spectrum: np.ndarray  # (N, n), descending, NaN where failed
    trace_mean: np.ndarray  # (N,)
    status: np.ndarray  # (N,)


@dataclass
class LyapunovRun:
    """Reusable low-level object: device arrays for N points advanced in chunks.

    ``params`` is (cases, n_params); ``case`` (N,) maps each point to its parameter row, so a
    parameter sweep is one launch over cases x points threads.
    """

    model: Model
    x0: np.ndarray
    params: np.ndarray
    case: np.ndarray | None = None
    dt: float = 0.01
    renorm: int = 1
    integrator: Integrator = RK4
    frame: np.ndarray | None = None
    log_base: float = math.e
    #: use the lane kernel (None: wherever the model has a lane form); False forces one point per
    #: thread throughout (the reference the lane kernels are tested against)
    lanes: bool | None = None
    steps: int = field(default=0, init=False)
    kernel_seconds: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        backend.ensure()
        n = self.model.n
        x0 = np.ascontiguousarray(self.x0, dtype=np.float64)
        if x0.ndim != 2 or x0.shape[1] != n:
            raise ValueError(f"x0 must have shape (N, {n}), got {x0.shape}")
        params = np.ascontiguousarray(np.atleast_2d(self.params), dtype=np.float64)
        if params.shape[1] != self.model.n_params:
            raise ValueError(f"params must have {self.model.n_params} columns, got {params.shape[1]}")
        N = x0.shape[0]
        case = np.zeros(N, np.int32) if self.case is None else np.ascontiguousarray(self.case, np.int32)
        if case.shape != (N,) or (N and (case.min() < 0 or case.max() >= params.shape[0])):
            raise ValueError("case must map every point to a row of params")
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if self.renorm < 1:
            raise ValueError(f"renorm must be >= 1, got {self.renorm}")
        frame = initial_frame(n, N) if self.frame is None else np.ascontiguousarray(self.frame, np.float64)
        self.N = N
        can = uses_lanes(self.model, self.integrator)
        self._lanes = can if self.lanes is None else bool(self.lanes and can)
        self._kernel = advance_kernel(self.model, self.integrator, self._lanes)
        self._order: np.ndarray | None = None  # adaptive lanes: points sorted by their last chunk's cost

        def nd(dtype: Any, shape: tuple[int, ...], init: np.ndarray | float) -> Any:
            np_dtype = {ti.f64: np.float64, ti.i32: np.int32, ti.i64: np.int64}[dtype]
            a = ti.ndarray(dtype, shape)
            a.from_numpy(np.ascontiguousarray(np.broadcast_to(np.asarray(init, np_dtype), shape)))
            return a

        vi = self.model.speed_index
        vmin0 = np.abs(x0[:, vi]) if vi >= 0 else np.full(N, np.nan)
        self._x = nd(ti.f64, (N, n), x0)
        self._Q = nd(ti.f64, (N, n, n), frame)
        self._acc = nd(ti.f64, (N, n), 0.0)
        self._acc_gs = nd(ti.f64, (N, n), 0.0)
        self._zcol = nd(ti.f64, (N, n), 0.0)
        self._trace = nd(ti.f64, (N,), 0.0)
        self._status = nd(ti.i32, (N,), 0)
        self._fail = nd(ti.i32, (N,), -1)
        self._done = nd(ti.i32, (N,), 0)
        self._diag_f = nd(ti.f64, (N, 3), np.stack([vmin0, np.full(N, np.inf), np.zeros(N)], axis=1))
        self._diag_i = nd(ti.i64, (N, len(DIAG_I)), 0)
        self._params = nd(ti.f64, params.shape, params)
        self._case = nd(ti.i32, (N,), case)
        self._pend = nd(ti.f64, (N, n), 1.0)  # fixed-step lanes: products of GS norms whose ln is not yet summed

    @property
    def t(self) -> float:
        """Simulated time reached [s]."""
        return self.steps * self.dt

    def _launch(self, idx: np.ndarray, nsteps: int) -> None:
        ids = ti.ndarray(ti.i32, (max(len(idx), 1),))
        ids.from_numpy(np.ascontiguousarray(idx if len(idx) else [0], np.int32))
        self._kernel(
            self._x, self._Q, self._acc, self._acc_gs, self._zcol, self._trace, self._status, self._fail,
            self._done, self._diag_f, self._diag_i, self._params, self._case, ids,
            self.steps, nsteps, self.dt, self.renorm, self.integrator.zmax * self.model.zmax_factor,
            self.integrator.max_substeps,
            self.integrator.v_slow, self.integrator.rho_slow, self.integrator.t_cross,
            self.model.rho_min if self.integrator.adaptive else 0.0, self.integrator.kink_bisections,
            self._pend,
        )  # fmt: skip

    def _live(self) -> np.ndarray:
        """Indices of the points still running, in the order the kernel should group them: for the
        adaptive lane kernel sorted by the sub-steps each took in the previous chunk, costliest
        first, so that lane-mates cost alike (a thread runs as long as its slowest lane) and the
        threads' last groups are short (results do not depend on the grouping)."""
        live = np.flatnonzero(self._status.to_numpy() == STATUS_OK).astype(np.int32)
        if self._lanes and self.integrator.adaptive:
            nrk = self._diag_i.to_numpy()[:, 1]
            if self._order is not None:
                live = live[np.argsort(-(nrk - self._order)[live], kind="stable")]
            self._order = nrk
        return live

    def advance(self, nsteps: int) -> None:
        """Integrate every live point by ``nsteps`` output steps of ``dt``."""
        if nsteps <= 0 or self.N == 0:
            self.steps += max(nsteps, 0)
            return
        t0 = time.perf_counter()
        # the adaptive lane kernel regroups the points by cost every REGROUP_STEPS output steps
        span = REGROUP_STEPS if self._lanes and self.integrator.adaptive else nsteps
        for k0 in range(0, nsteps, span):
            idx = self._live()
            if len(idx):
                self._launch(idx, min(span, nsteps - k0))
            self.steps += min(span, nsteps - k0)
        ti.sync()
        self.kernel_seconds += time.perf_counter() - t0

    def compile(self) -> None:
        """Compile (or load from the offline cache) this run's kernel; advances nothing."""
        self._launch(np.arange(self.N, dtype=np.int32), 0)
        ti.sync()

    def snapshot(self) -> Snapshot:
        """Exponents of every point at the current time (NaN where the point failed)."""
        status = self._status.to_numpy()
        T = self.steps * self.dt
        acc = self._acc.to_numpy()
        if self._lanes and not self.integrator.adaptive:
            acc = acc + np.log(self._pend.to_numpy())
        if self.integrator.adaptive:
            # per column: the discrete Gram-Schmidt logs where RK4 resolved that direction
            # throughout (max |q_j^T J q_j| h <= Z_RESOLVED), else the continuous-QR quadrature
            # the trapezoid's last half-interval: rq at the current state, weight h_last / 2
            key = ("rayleigh", id(self.model))
            if key not in _KERNELS:
                _KERNELS[key] = _build_rayleigh(self.model)
            rq = np.zeros((self.N, self.model.n))
            _KERNELS[key](self._x, self._Q, self._params, self._case, rq)
            acc = acc + 0.5 * self._diag_f.to_numpy()[:, 2:3] * rq
            resolved = self._zcol.to_numpy() <= Z_RESOLVED
            logs = np.where(resolved, self._acc_gs.to_numpy(), acc)
        elif self.renorm == 1:
            logs = acc
        else:
            logs = acc + _pending_logs(self._Q.to_numpy())
        with np.errstate(invalid="ignore", divide="ignore"):
            spec = logs / T / math.log(self.log_base) if T > 0 else np.full_like(logs, np.nan)
            spec = -np.sort(-spec, axis=1)
            trm = self._trace.to_numpy() / T / math.log(self.log_base) if T > 0 else np.full(self.N, np.nan)
        bad = status != STATUS_OK
        spec[bad] = np.nan
        trm = np.where(bad, np.nan, trm)
        return Snapshot(T, spec, trm, status)

    def gs_spectrum(self) -> np.ndarray:
        """Adaptive method only: the exponents from the Gram-Schmidt log norms (the discrete-QR
        estimate), for comparison with the continuous-QR quadrature that the method reports."""
        T = self.steps * self.dt
        spec = -np.sort(-self._acc_gs.to_numpy() / T / math.log(self.log_base), axis=1)
        spec[self._status.to_numpy() != STATUS_OK] = np.nan
        return spec

    def state(self) -> np.ndarray:
        """Current (or, for failed points, last finite) states, (N, n)."""
        return self._x.to_numpy()

    def frame_now(self) -> np.ndarray:
        return self._Q.to_numpy()

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-point diagnostics: min |vx|, smallest step, vx sign changes, RK4 steps, fail step."""
        f = self._diag_f.to_numpy()
        i = self._diag_i.to_numpy()
        out = {DIAG_F[k]: f[:, k] for k in range(len(DIAG_F))}
        out.update({DIAG_I[k]: i[:, k] for k in range(len(DIAG_I))})
        out["fail_step"] = self._fail.to_numpy()
        out["steps_done"] = self._done.to_numpy()
        return out


def chunk_plan(total_steps: int, snapshot_steps: Sequence[int], chunk_steps: int) -> list[int]:
    """Sizes of successive launches: chunks of at most ``chunk_steps``, breaking at every snapshot."""
    marks = sorted({s for s in snapshot_steps if 0 < s < total_steps} | {total_steps})
    plan: list[int] = []
    pos = 0
    for mark in marks:
        while pos < mark:
            k = min(chunk_steps, mark - pos)
            plan.append(k)
            pos += k
    return plan


def steps_for(t_end: float, dt: float) -> int:
    """Number of output steps for a horizon; refuses horizons that are not a whole number of steps."""
    k = round(t_end / dt)
    if k < 1 or abs(k * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end = {t_end:g} s is not a whole number of steps dt = {dt:g} s")
    return int(k)


def lyapunov_spectrum(
    model: Model,
    x0: np.ndarray,
    params: np.ndarray,
    *,
    t_end: float = 100.0,
    dt: float = 0.01,
    renorm: int = 1,
    integrator: Integrator = RK4,
    case: np.ndarray | None = None,
    frame: np.ndarray | None = None,
    log_base: float = math.e,
    snapshot_times: Sequence[float] = (),
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[LyapunovRun, Snapshot, dict[float, Snapshot]]:
    """Run the kernel to ``t_end``; returns the run object, the final snapshot and any intermediate
    ones (keyed by time). ``progress(t, t_end)`` is called after every chunk."""
    run = LyapunovRun(model, x0, params, case, dt, renorm, integrator, frame, log_base)
    total = steps_for(t_end, dt)
    snaps = {steps_for(t, dt): t for t in snapshot_times if t < t_end}
    taken: dict[float, Snapshot] = {}
    for k in chunk_plan(total, list(snaps), chunk_steps):
        run.advance(k)
        if run.steps in snaps:
            taken[snaps[run.steps]] = run.snapshot()
        if progress is not None:
            progress(run.t, t_end)
    return run, run.snapshot(), taken
