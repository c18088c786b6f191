"""Plain-NumPy twin of the whole algorithm, vectorised across points: f with its exact Jacobian,
RK4 of state and tangent frame, modified Gram-Schmidt every step (the paper's eqs. 1-9).

Written from the paper's equations, independently of the Taichi code (the Jacobian here is
derived by hand and checked against finite differences of ``vehicle_numpy``'s f in
``tests/test_reference_numpy.py``). It is the speed baseline of ``benchmarks/run.py``: NumPy pays
glibc's scalar transcendentals too, on one core, plus one pass over memory per operation.
"""

import numpy as np

from .vehicle_numpy import sgn, tyre_dict


def mf_d(x, B, C, D, E):
    """Magic formula (eq. 4) and its derivative dY/dx."""
    bx = B * x
    phi = bx - E * (bx - np.arctan(bx))
    th = C * np.arctan(phi)
    dphi = B * (1.0 - E + E / (1.0 + bx * bx))
    return D * np.sin(th), D * C * np.cos(th) * dphi / (1.0 + phi * phi)


def cos_atan_d(y):
    """g(y) = cos(atan y) = (1 + y^2)^(-1/2) and g'(y) = -y (1 + y^2)^(-3/2)."""
    s = 1.0 + y * y
    g = 1.0 / np.sqrt(s)
    return g, -y * g / s


def _speed(vx, eps):
    """sgn(vx) max(|vx|, eps) and its derivative."""
    small = np.abs(vx) < eps
    return np.where(small, sgn(vx) * eps, vx), np.where(small, 0.0, 1.0)


def _kappa(wheel, Re, v, eps):
    """Slip ratio (eq. 5) and its partials w.r.t. wheel speed and wheel-centre speed v."""
    u = wheel * Re
    den = np.maximum(np.maximum(np.abs(u), np.abs(v)), eps)
    k = (u - v) / den
    use_u = (np.abs(u) >= np.abs(v)) & (np.abs(u) >= eps)
    use_v = ~use_u & (np.abs(v) >= eps)
    dden_dw = np.where(use_u, Re * sgn(u), 0.0)
    dden_dv = np.where(use_v, sgn(v), 0.0)
    return k, (Re - k * dden_dw) / den, (-1.0 - k * dden_dv) / den


def rhs_jac(dof, X, mp):
    """f (N, n) and the exact J (N, n, n) of the 2-, 3- or 5-DOF model at the states X (N, n)."""
    v = mp.vehicle.values
    T = tyre_dict(mp)
    N = X.shape[0]
    m, Iz, lf, lr = v["m"], v["Iz"], v["lf"], v["lr"]
    d, eps = mp.delta, mp.v_eps
    cd, sd = np.cos(d), np.sin(d)
    vy, w = X[:, 0], X[:, 1]
    vx = X[:, 2] if dof >= 3 else np.full(N, mp.vx)
    # gradients are taken w.r.t. the 5-state [vy, w, vx, wf, wr] and cut to n at the end
    G = lambda *cols: np.stack(cols, axis=1)  # noqa: E731
    z = np.zeros(N)
    vt, dvt = _speed(vx, eps)
    vxf = vx * cd + (vy + lf * w) * sd
    sf, sr = sgn(vxf), sgn(vx)
    uf, ur = (vy + lf * w) / vt, (vy - lr * w) / vt
    af = (d - np.arctan(uf)) * sf
    ar = -np.arctan(ur) * sr
    cf, cr = sf / ((1.0 + uf * uf) * vt), sr / ((1.0 + ur * ur) * vt)
    daf = G(-cf, -cf * lf, cf * uf * dvt, z, z)
    dar = G(-cr, cr * lr, cr * ur * dvt, z, z)
    if dof == 5:
        Re = v["Re"]
        kf, kf_w, kf_v = _kappa(X[:, 3], Re, vxf, eps)
        kr, kr_w, kr_v = _kappa(X[:, 4], Re, vx, eps)
        dkf = G(kf_v * sd, kf_v * lf * sd, kf_v * cd, kf_w, z)
        dkr = G(z, z, kr_v, z, kr_w)

        def axle(a, da, k, dk, lat, lon):
            Fs0, dFs0 = mf_d(a, *lat)
            Fl0, dFl0 = mf_d(k, *lon)
            bgx, dbgx = cos_atan_d(v["rx2"] * k)
            bgx, dbgx = v["rx1"] * bgx, v["rx1"] * v["rx2"] * dbgx  # B_gx(k), dB_gx/dk
            gx, dgx = cos_atan_d(bgx * a)
            bgy, dbgy = cos_atan_d(v["ry2"] * a)
            bgy, dbgy = v["ry1"] * bgy, v["ry1"] * v["ry2"] * dbgy  # B_gy(a), dB_gy/da
            gy, dgy = cos_atan_d(bgy * k)
            Fl = Fl0 * gx
            dFl = (dFl0 * gx + Fl0 * dgx * a * dbgx)[:, None] * dk + (Fl0 * dgx * bgx)[:, None] * da
            Fs = Fs0 * gy
            dFs = (dFs0 * gy + Fs0 * dgy * k * dbgy)[:, None] * da + (Fs0 * dgy * bgy)[:, None] * dk
            return Fl, dFl, Fs, dFs

        Flf, dFlf, Fsf, dFsf = axle(af, daf, kf, dkf, T["lat_f"], T["lon_f"])
        Flr, dFlr, Fsr, dFsr = axle(ar, dar, kr, dkr, T["lat_r"], T["lon_r"])
    else:
        Flf = Flr = z
        dFlf = dFlr = np.zeros((N, 5))
        Fsf, kfs = mf_d(af, *T["lat_f"])
        Fsr, krs = mf_d(ar, *T["lat_r"])
        dFsf, dFsr = kfs[:, None] * daf, krs[:, None] * dar
    cy = v["Cy"] * v["Ay"] * v["rho"] / 2 if dof == 5 else 0.0
    cx = v["Cx"] * v["Ax"] * v["rho"] / 2 if dof == 5 else 0.0
    Fy = Flf * sd + Fsf * cd
    dFy = dFlf * sd + dFsf * cd
    f = [
        -vx * w + (Fy + Fsr - cy * vy * np.abs(vy)) / m,
        (Fy * lf - Fsr * lr) / Iz,
        vy * w + (Flf * cd - Fsf * sd + Flr - cx * vx * np.abs(vx)) / m,
    ]
    J = [(dFy + dFsr) / m, (dFy * lf - dFsr * lr) / Iz, (dFlf * cd - dFsf * sd + dFlr) / m]
    J[0][:, 0] -= 2 * cy * np.abs(vy) / m
    J[0][:, 1] -= vx
    J[0][:, 2] -= w
    J[2][:, 0] += w
    J[2][:, 1] += vy
    J[2][:, 2] -= 2 * cx * np.abs(vx) / m
    if dof == 5:
        Jw, Re = v["J"], v["Re"]
        f += [(v["Tdf"] - Re * Flf) / Jw, (v["Tdr"] - Re * Flr) / Jw]
        J += [-Re * dFlf / Jw, -Re * dFlr / Jw]
    n = dof
    return np.stack(f[:n], axis=1), np.stack(J[:n], axis=1)[:, :, :n]


def gram_schmidt(Q):
    """Modified Gram-Schmidt on the columns of each Q (N, n, n); returns Q and ln of the norms (N, n)."""
    Q = Q.copy()
    n = Q.shape[1]
    logs = np.empty((Q.shape[0], n))
    for j in range(n):
        nrm = np.sqrt(np.einsum("ij,ij->i", Q[:, :, j], Q[:, :, j]))
        logs[:, j] = np.log(nrm)
        Q[:, :, j] /= nrm[:, None]
        for k in range(j + 1, n):
            dot = np.einsum("ij,ij->i", Q[:, :, j], Q[:, :, k])
            Q[:, :, k] -= dot[:, None] * Q[:, :, j]
    return Q, logs


def lyapunov(dof, X0, mp, t_end, dt):
    """Benettin/Wolf spectrum (1/s, unsorted) and mean trace of J of every point: fixed-step RK4 of
    x' = f(x), Q' = J(x) Q with Q0 = I, Gram-Schmidt every step (the kernel's default method)."""
    X = np.array(X0, dtype=np.float64)
    N, n = X.shape
    Q = np.broadcast_to(np.eye(n), (N, n, n)).copy()
    acc = np.zeros((N, n))
    tr = np.zeros(N)
    steps = int(round(t_end / dt))
    for _ in range(steps):
        dX = np.zeros_like(X)
        dQ = np.zeros_like(Q)
        Xs, Qs = X, Q
        for stage, (wgt, c) in enumerate(((1 / 6, 0.5), (1 / 3, 0.5), (1 / 3, 1.0), (1 / 6, 1.0))):
            f, J = rhs_jac(dof, Xs, mp)
            K = J @ Qs
            dX += wgt * f
            dQ += wgt * K
            tr += dt * wgt * np.trace(J, axis1=1, axis2=2)
            if stage < 3:
                Xs, Qs = X + c * dt * f, Q + c * dt * K
        X = X + dt * dX
        Q, logs = gram_schmidt(Q + dt * dQ)
        acc += logs
    T = steps * dt
    return acc / T, tr / T, X
