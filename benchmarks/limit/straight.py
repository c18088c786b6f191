"""The straightforward Taichi kernel of vlyap's fixed-step algorithm (benchmark comparison row).

One point per thread, ``ti.Matrix`` state and frame, Taichi's own ``ti.atan2``, ``ti.sin``,
``ti.cos``, ``ti.log`` and ``ti.sqrt``, written from the paper's equations: the 2-DOF (eq. 1) and
3-DOF (eq. 2) single-track models, slip angles of eq. (7) with sgn factors and the low-speed
floor v_eps, magic formula (eq. 4), exact Jacobian, classical RK4 of x' = f(x), Q' = J(x) Q at
dt [s], modified Gram-Schmidt and ln of its norms every step (eq. 9), exponents [1/s].

    python straight.py DOF NVY NW T_END DT THREADS OUT.npy   (prints JSON timings)

Parameters: vlyap's ``sedan`` on the high road with its defaults (``model_params``), by name.
"""

import json
import sys
import time

import numpy as np
import taichi as ti


def main() -> None:
    dof, nvy, nw = (int(v) for v in sys.argv[1:4])
    t_end, dt = float(sys.argv[4]), float(sys.argv[5])
    threads, out = sys.argv[6], sys.argv[7]
    kw = {} if threads == "all" else {"cpu_max_num_threads": int(threads)}
    ti.init(arch=ti.cpu, default_fp=ti.f64, offline_cache=True, log_level=ti.WARN, **kw)

    from vlyap_taichi.api import model_params
    from vlyap_taichi.grid import Grid, full_states
    from vlyap_taichi.params import PARAM_INDEX

    mp = model_params("sedan", "high")
    pv = mp.vector()
    P = {k: float(pv[i]) for k, i in PARAM_INDEX.items()}
    n = dof
    m, Iz, lf, lr, vxc = P["m"], P["Iz"], P["lf"], P["lr"], P["vx_fixed"]
    delta, cd, sd, eps = P["delta"], P["cos_d"], P["sin_d"], P["v_eps"]
    tyre = {ax: tuple(P[c + ax + "y"] for c in "BCDE") for ax in "fr"}

    @ti.func
    def sgn(x):
        return 1.0 if x >= 0.0 else -1.0

    @ti.func
    def magic(x, B: ti.template(), C: ti.template(), D: ti.template(), E: ti.template()):
        bx = B * x
        phi = bx - E * (bx - ti.atan2(bx, 1.0))
        th = C * ti.atan2(phi, 1.0)
        return D * ti.sin(th), D * C * ti.cos(th) * B * (1.0 - E + E / (1.0 + bx * bx)) / (1.0 + phi * phi)

    @ti.func
    def rhs(x):
        vy, w = x[0], x[1]
        vx = vxc
        if ti.static(n == 3):
            vx = x[2]
        vt, dvt = vx, 1.0
        if ti.abs(vx) < eps:
            vt, dvt = sgn(vx) * eps, 0.0
        vxf = vx * cd + (vy + lf * w) * sd
        sf, sr = sgn(vxf), sgn(vx)
        uf, ur = (vy + lf * w) / vt, (vy - lr * w) / vt
        af = sf * (delta - ti.atan2(uf, 1.0))
        ar = -sr * ti.atan2(ur, 1.0)
        gf, gr = sf / ((1.0 + uf * uf) * vt), sr / ((1.0 + ur * ur) * vt)
        Ff, kf = magic(af, *tyre["f"])
        Fr, kr = magic(ar, *tyre["r"])
        daf = ti.Vector([-gf, -gf * lf, gf * uf * dvt])
        dar = ti.Vector([-gr, gr * lr, gr * ur * dvt])
        f = ti.Vector.zero(ti.f64, n)
        J = ti.Matrix.zero(ti.f64, n, n)
        f[0] = -vx * w + (Ff * cd + Fr) / m
        f[1] = (Ff * cd * lf - Fr * lr) / Iz
        for j in ti.static(range(n)):
            J[0, j] = (kf * daf[j] * cd + kr * dar[j]) / m
            J[1, j] = (kf * daf[j] * cd * lf - kr * dar[j] * lr) / Iz
        J[0, 1] -= vx
        if ti.static(n == 3):
            f[2] = vy * w - Ff * sd / m
            for j in ti.static(range(3)):
                J[2, j] = -kf * daf[j] * sd / m
            J[0, 2] -= w
            J[2, 0] += w
            J[2, 1] += vy
        return f, J

    @ti.kernel
    def run(x0: ti.types.ndarray(dtype=ti.f64, ndim=2), lam: ti.types.ndarray(dtype=ti.f64, ndim=2), steps: ti.i32):
        for i in range(x0.shape[0]):
            x = ti.Vector([x0[i, a] for a in ti.static(range(n))])
            Q = ti.Matrix.identity(ti.f64, n)
            lg = ti.Vector.zero(ti.f64, n)
            for _ in range(steps):
                f1, J1 = rhs(x)
                K1 = J1 @ Q
                f2, J2 = rhs(x + 0.5 * dt * f1)
                K2 = J2 @ (Q + 0.5 * dt * K1)
                f3, J3 = rhs(x + 0.5 * dt * f2)
                K3 = J3 @ (Q + 0.5 * dt * K2)
                f4, J4 = rhs(x + dt * f3)
                K4 = J4 @ (Q + dt * K3)
                x += dt * (f1 / 6.0 + f2 / 3.0 + f3 / 3.0 + f4 / 6.0)
                Q += dt * (K1 / 6.0 + K2 / 3.0 + K3 / 3.0 + K4 / 6.0)
                for j in ti.static(range(n)):
                    s2 = 0.0
                    for r in ti.static(range(n)):
                        s2 += Q[r, j] * Q[r, j]
                    nrm = ti.sqrt(s2)
                    lg[j] += ti.log(nrm)
                    for r in ti.static(range(n)):
                        Q[r, j] /= nrm
                    for k in ti.static(range(j + 1, n)):
                        dot = 0.0
                        for r in ti.static(range(n)):
                            dot += Q[r, j] * Q[r, k]
                        for r in ti.static(range(n)):
                            Q[r, k] -= dot * Q[r, j]
            for a in ti.static(range(n)):
                lam[i, a] = lg[a] / (steps * dt)

    x0 = full_states(Grid(nvy=nvy, nw=nw).points(), dof, 30.0, mp)
    lam = np.zeros_like(x0)
    t0 = time.perf_counter()
    run(x0[:1], lam[:1], 1)
    compile_s = time.perf_counter() - t0
    steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    run(x0, lam, steps)
    ti.sync()
    kernel_s = time.perf_counter() - t0
    np.save(out, lam)
    print(json.dumps({"compile_s": compile_s, "kernel_s": kernel_s}))


if __name__ == "__main__":
    main()
