"""The Lyapunov spectrum's reusable low-level object and its one call for the common case.

Method: Benettin, Galgani, Giorgilli & Strelcyn, Meccanica 15 (1980) 9-30 and Wolf, Swift,
Swinney & Vastano, Physica D 16 (1985) 285 (the paper's "Wolf method", its eq. 9): carry an
orthonormal tangent frame Q with the state, integrate Q' = J(x) Q, re-orthonormalise by modified
Gram-Schmidt and accumulate the logs of the norms; exponent i = accumulated log_i / elapsed time.
The step loop is :mod:`vlyap_taichi.engine.kernel` (W points per Taichi thread); state, frame and
accumulators live between chunked launches in the kernel's arrays (NumPy memory on the CPU,
Taichi ndarrays on GPUs), so callers get progress and intermediate spectra.

Two levels, as in ChaosTools.jl: :class:`LyapunovRun` is the reusable object (advance, snapshot,
status); :func:`lyapunov_spectrum` is the one call for the common case.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import taichi as ti

from . import backend
from .engine import kernel as K
from .engine.lanes import lanes_for
from .models.base import Model
from .models.evaluate import evaluate
from .steppers import STEPPERS, Stepper

#: on the CPU the kernel works on NumPy arrays directly (Taichi passes their memory: no copy kernel
#: to compile and launch per array); False keeps ``ti.ndarray`` device arrays there too, as on GPUs
HOST_ARRAYS = True

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_LIMIT = 2
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "failed: state or tangent frame not finite (or a frame vector collapsed)",
    STATUS_STEP_LIMIT: "failed: adaptive sub-step limit reached within one output step",
}

#: sub-stepping methods report a direction's exponent from the Gram-Schmidt logs where the step
#: resolved it (max |q_j^T J q_j| * h <= the stepper's z_resolved along the run; RK4: Z_RESOLVED),
#: else from the quadrature
Z_RESOLVED = Stepper.z_resolved

#: sub-stepping lanes: launches of at most this many output steps, the points regrouped by the
#: sub-steps each took in the previous one (lane-mates of similar cost; measured: 98 % of the lane
#: slots busy on the 3-DOF low-road grid, against 92 % when regrouped every 500 steps)
REGROUP_STEPS = 100

#: float diagnostics per point: min |vx| [m/s], smallest step [s]
DIAG_F = ("min_abs_vx", "min_step")
#: integer diagnostics per point: sign changes of vx, steps taken (sub-steps included), sub-steps
#: shortened to land on a kink of the model (each costs the stepper's kink bisections in trial
#: steps), crossings of the model's switches landed on (saltation runs only), steps taken at rest
#: on the exact propagator (``exact_at_rest`` steppers; part of the steps taken)
DIAG_I = ("vx_sign_changes", "rk4_steps", "kink_landings", "switch_crossings", "rest_steps")

_KERNELS: dict[tuple[Any, ...], Any] = {}


def advance_kernel(model: Model, stepper: Stepper, W: int, frame: bool = True, switches: bool = True) -> Any:
    """The compiled (cached) chunk kernel for a model, a stepper, W lanes, the frame on or off and
    the switch landing compiled in or not."""
    key = (id(model), model.name, stepper.cache_key(), stepper.limits()[1] > 0, W, frame, switches)
    if key not in _KERNELS:
        _KERNELS[key] = K.build_advance(model, stepper, W, frame, switches)
    return _KERNELS[key]


def _cols(n: int, k: int) -> slice:
    """The columns of the n-wide block ``k`` of the per-point float array."""
    return slice(K.block(n, k), K.block(n, k) + n)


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
    spectrum: np.ndarray  # (N, n), descending, NaN where failed (and everywhere without a frame)
    trace_mean: np.ndarray  # (N,)
    status: np.ndarray  # (N,)


def get_stepper(method: str | Stepper) -> Stepper:
    """A registered stepper by name, or the stepper object itself."""
    if isinstance(method, Stepper):
        return method
    if method not in STEPPERS:
        raise KeyError(method)
    return STEPPERS[method]


@dataclass
class LyapunovRun:
    """Reusable low-level object: device arrays for N points advanced in chunks.

    ``params`` is (cases, n_params); ``case`` (N,) maps each point to its parameter row, so a
    parameter sweep is one launch over cases x points threads. ``tangent`` False advances the
    states alone (and the integral of tr J, whose time average is the exponent sum); ``escape``
    fails a point whose state leaves [-escape, escape].
    """

    model: Model
    x0: np.ndarray
    params: np.ndarray
    case: np.ndarray | None = None
    dt: float = 0.01
    renorm: int = 1
    integrator: Stepper | str = "rk4"
    frame: np.ndarray | None = None
    log_base: float = math.e
    #: W points per thread (None: the model's lane width; False: one point per thread)
    lanes: bool | None = None
    tangent: bool = True
    escape: float = 1e300
    #: land on the model's switches (jumps of f) and map the frame by the saltation matrix
    saltation: bool = True
    steps: int = field(default=0, init=False)
    #: whether the kernel has the switch landing compiled in (saltation on and a case whose f jumps)
    switch_landing: bool = field(default=False, init=False)
    kernel_seconds: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        arch = backend.ensure()
        self._on_host = HOST_ARRAYS and arch == "cpu"
        self.integrator = get_stepper(self.integrator)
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
        self.N = N
        self.W = 1 if self.lanes is False else lanes_for(n)
        self._lanes = self.W > 1
        self._substeps = self.integrator.substeps
        # the switch landing is compiled in only where it can act: saltation on and a case whose
        # f jumps (the vehicle models at delta = 0 have none; their kernel is then the plain loop)
        jumps = self.model.switches_jump
        self.switch_landing = bool(
            self.saltation and self.model.n_switches > 0 and (jumps is None or np.any(jumps(params)))
        )
        self._kernel = advance_kernel(self.model, self.integrator, self.W, self.tangent, self.switch_landing)
        self._order: np.ndarray | None = None  # sub-stepping lanes: points sorted by their last chunk's cost

        def nd(dtype: Any, shape: tuple[int, ...], init: np.ndarray | float) -> Any:
            np_dtype = {ti.f64: np.float64, ti.i32: np.int32, ti.i64: np.int64}[dtype]
            return self._to_kernel(np.broadcast_to(np.asarray(init, np_dtype), shape), dtype)

        vi = self.model.speed_index
        facc = np.zeros((N, K.float_columns(n)))
        facc[:, _cols(n, K.F_PEND)] = 1.0
        facc[:, K.single(n, K.F_VMIN)] = np.abs(x0[:, vi]) if vi >= 0 else np.nan
        facc[:, K.single(n, K.F_HMIN)] = np.inf
        iacc = np.zeros((N, K.int_columns(self.model)), np.int64)
        iacc[:, K.I_FAIL] = -1
        if self.tangent:
            frame = initial_frame(n, N) if self.frame is None else np.ascontiguousarray(self.frame, np.float64)
            self._Q = nd(ti.f64, (N, n, n), frame)
        else:
            self._Q = nd(ti.f64, (1, n, n), 0.0)
        self._x = nd(ti.f64, (N, n), x0)
        self._facc = nd(ti.f64, facc.shape, facc)
        self._iacc = nd(ti.i64, iacc.shape, iacc)
        self._status_nd = nd(ti.i32, (N,), 0)
        self._params = nd(ti.f64, params.shape, params)
        self._case = nd(ti.i32, (N,), case)
        max_sub, nbis = self.integrator.limits()
        cfg_f = np.array([self.dt, self.escape, *self.integrator.constants(self.model)], np.float64)
        self._cfg_f = nd(ti.f64, cfg_f.shape, cfg_f)
        self._cfg_i = np.array([0, 0, self.renorm, max_sub, nbis, int(self.saltation)], np.int32)
        self._cfg_nd = self._to_kernel(self._cfg_i, ti.i32)

    def _to_kernel(self, a: np.ndarray, dtype: Any) -> Any:
        """An array the kernel reads and writes, holding a copy of ``a``: C-ordered NumPy memory on
        the CPU (Taichi passes its pointer; no copy kernel, nothing to compile), else a device
        ``ti.ndarray``."""
        a = np.array(a, order="C", copy=True)
        if self._on_host:
            return a
        d = ti.ndarray(dtype, a.shape)
        d.from_numpy(a)
        return d

    @staticmethod
    def _from_kernel(a: Any) -> np.ndarray:
        """A NumPy copy of a kernel array (:meth:`_to_kernel`), after every launch has finished."""
        if isinstance(a, np.ndarray):
            ti.sync()
            return a.copy()
        return a.to_numpy()

    @property
    def t(self) -> float:
        """Simulated time reached [s]."""
        return self.steps * self.dt

    def status(self) -> np.ndarray:
        """Per-point status (N,): 0 ok, else the code of :data:`STATUS_TEXT` the point failed with."""
        return self._from_kernel(self._status_nd)

    def _launch(self, idx: np.ndarray, nsteps: int) -> None:
        ids = self._to_kernel(np.asarray(idx if len(idx) else [0], np.int32), ti.i32)
        self._cfg_i[K.C_STEP0] = self.steps
        self._cfg_i[K.C_NSTEPS] = nsteps
        if self._on_host:
            self._cfg_nd[:] = self._cfg_i
        else:
            self._cfg_nd.from_numpy(self._cfg_i)
        self._kernel(
            self._x,
            self._Q,
            self._facc,
            self._iacc,
            self._status_nd,
            self._params,
            self._case,
            ids,
            self._cfg_f,
            self._cfg_nd,
        )

    def _live(self) -> np.ndarray:
        """Indices of the points still running, in the order the kernel should group them: for
        sub-stepping lanes sorted by the sub-steps each took in the previous chunk, costliest
        first, so that lane-mates cost alike (a thread runs as long as its slowest lane) and the
        threads' last groups are short, the points at rest last (together, so that their threads
        take the exact propagator at rest); results do not depend on the grouping."""
        live = np.flatnonzero(self.status() == STATUS_OK).astype(np.int32)
        if self._lanes and self._substeps:
            iacc = self._from_kernel(self._iacc)
            nrk = iacc[:, K.I_NRK]
            if self._order is not None:
                live = live[np.argsort(-(nrk - self._order)[live], kind="stable")]
                live = live[np.argsort(iacc[live, K.I_STILL], kind="stable")]
            self._order = nrk
        return live

    def advance(self, nsteps: int) -> None:
        """Integrate every live point by ``nsteps`` output steps of ``dt``."""
        if nsteps <= 0 or self.N == 0:
            self.steps += max(nsteps, 0)
            return
        t0 = time.perf_counter()
        # sub-stepping lanes regroup the points by cost every REGROUP_STEPS output steps
        span = REGROUP_STEPS if self._lanes and self._substeps else nsteps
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
        status = self.status()
        T = self.steps * self.dt
        n = self.model.n
        facc = self._from_kernel(self._facc)
        acc = facc[:, _cols(n, K.F_ACC)]
        if not self.tangent:
            logs = np.full((self.N, n), np.nan)
        elif self._substeps:
            # per column: the discrete Gram-Schmidt logs where RK4 resolved that direction
            # throughout (max |q_j^T J q_j| h <= z_resolved), else the continuous-QR quadrature
            # with the trapezoid's last half-interval: rq at the current state, weight h_last / 2
            rq = self._rayleigh()
            acc = acc + 0.5 * facc[:, K.single(n, K.F_HPREV), None] * rq
            resolved = facc[:, _cols(n, K.F_ZCOL)] <= self.integrator.z_resolved
            logs = np.where(resolved, facc[:, _cols(n, K.F_GS)], acc)
        else:
            logs = acc + np.log(facc[:, _cols(n, K.F_PEND)])
            if self.renorm > 1:
                logs = logs + _pending_logs(self._from_kernel(self._Q))
        with np.errstate(invalid="ignore", divide="ignore"):
            spec = logs / T / math.log(self.log_base) if T > 0 else np.full_like(logs, np.nan)
            spec = -np.sort(-spec, axis=1)
            trace = facc[:, K.single(n, K.F_TRACE)]
            trm = trace / T / math.log(self.log_base) if T > 0 else np.full(self.N, np.nan)
        bad = status != STATUS_OK
        spec[bad] = np.nan
        trm = np.where(bad, np.nan, trm)
        return Snapshot(T, spec, trm, status)

    def _rayleigh(self) -> np.ndarray:
        """q_j^T J(x) q_j of every point's current frame columns (N, n)."""
        x, Q = self._from_kernel(self._x), self._from_kernel(self._Q)
        params, case = self._from_kernel(self._params), self._from_kernel(self._case)
        rq = np.zeros((self.N, self.model.n))
        for c in np.unique(case):
            sel = case == c
            _, J = evaluate(self.model, x[sel], params[c])
            rq[sel] = np.einsum("prj,prk,pkj->pj", Q[sel], J, Q[sel])
        return rq

    def gs_spectrum(self) -> np.ndarray:
        """Sub-stepping methods only: the exponents from the Gram-Schmidt log norms (the
        discrete-QR estimate), for comparison with the continuous-QR quadrature they report."""
        T = self.steps * self.dt
        gs = self._from_kernel(self._facc)[:, _cols(self.model.n, K.F_GS)]
        spec = -np.sort(-gs / T / math.log(self.log_base), axis=1)
        spec[self.status() != STATUS_OK] = np.nan
        return spec

    def state(self) -> np.ndarray:
        """Current (or, for failed points, last finite) states, (N, n)."""
        return self._from_kernel(self._x)

    def frame_now(self) -> np.ndarray:
        return self._from_kernel(self._Q)

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-point diagnostics: min |vx|, smallest step, vx sign changes, steps taken, kink
        landings, switch crossings, steps at rest, fail step, output steps done."""
        n = self.model.n
        f = self._from_kernel(self._facc)
        i = self._from_kernel(self._iacc)
        return {
            "min_abs_vx": f[:, K.single(n, K.F_VMIN)],
            "min_step": f[:, K.single(n, K.F_HMIN)],
            "vx_sign_changes": i[:, K.I_FLIPS],
            "rk4_steps": i[:, K.I_NRK],
            "kink_landings": i[:, K.I_NLAND],
            "switch_crossings": i[:, K.I_NSWITCH],
            "rest_steps": i[:, K.I_NREST],
            "fail_step": i[:, K.I_FAIL].astype(np.int32),
            "steps_done": i[:, K.I_DONE].astype(np.int32),
        }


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
    integrator: Stepper | str = "rk4",
    case: np.ndarray | None = None,
    frame: np.ndarray | None = None,
    log_base: float = math.e,
    snapshot_times: Sequence[float] = (),
    chunk_steps: int = 500,
    progress: Callable[[float, float], None] | None = None,
    tangent: bool = True,
    saltation: bool = True,
) -> tuple[LyapunovRun, Snapshot, dict[float, Snapshot]]:
    """Run the kernel to ``t_end``; returns the run object, the final snapshot and any intermediate
    ones (keyed by time). ``progress(t, t_end)`` is called after every chunk."""
    run = LyapunovRun(
        model, x0, params, case, dt, renorm, integrator, frame, log_base, tangent=tangent, saltation=saltation
    )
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
