"""Tyre kinematics and forces as Taichi functions, each returning a value and its derivatives.

References: the paper's eqs. (4)-(8); Pacejka, *Tyre and Vehicle Dynamics* (2012), ch. 4
(combined-slip weighting functions). Every function here is model-agnostic: it knows nothing of
which vehicle model calls it. Identities used to save transcendental calls:
``cos(atan(x)) = 1/sqrt(1 + x^2)``.
"""

import taichi as ti

from .elementary import atan, sincos

vec3 = ti.types.vector(3, ti.f64)


@ti.func
def sgn_pos(x: ti.f64) -> ti.f64:
    """sgn(x) with sgn(0) = +1 (dimensionless; used by eqs. 7 and the v_eps floor)."""
    return 1.0 if x >= 0.0 else -1.0


@ti.func
def magic_formula(x: ti.f64, B: ti.f64, C: ti.f64, D: ti.f64, E: ti.f64):
    """Y [N] and dY/dx of Y = D sin(C atan(Bx - E(Bx - atan Bx))) (eq. 4); x in rad or unit slip."""
    bx = B * x
    phi = bx - E * (bx - atan(bx))
    sin_t, cos_t = sincos(C * atan(phi))
    dphi = B * (1.0 - E + E / (1.0 + bx * bx))
    return D * sin_t, D * C * cos_t * dphi / (1.0 + phi * phi)


@ti.func
def regularised_speed(vx: ti.f64, v_eps: ti.f64):
    """(v~x, dv~x/dvx) [m/s, -] with v~x = sgn(vx) max(|vx|, v_eps), sgn(0) = +1 (issue 6 floor)."""
    s = sgn_pos(vx)
    out = vx
    d = 1.0
    if ti.abs(vx) < v_eps:
        out = s * v_eps
        d = 0.0
    return out, d


@ti.func
def slip_angles(
    vy: ti.f64,
    w: ti.f64,
    vx: ti.f64,
    lf: ti.f64,
    lr: ti.f64,
    delta: ti.f64,
    cos_d: ti.f64,
    sin_d: ti.f64,
    v_eps: ti.f64,
):
    """alpha_f, alpha_r [rad] of eq. (7) with the sgn(v_xf), sgn(v_xr) factors and their
    gradients w.r.t. (vy [m/s], w [rad/s], vx [m/s]) as 3-vectors."""
    vt, dvt = regularised_speed(vx, v_eps)
    vxf = vx * cos_d + (vy + lf * w) * sin_d
    sf = sgn_pos(vxf)
    sr = sgn_pos(vx)
    uf = (vy + lf * w) / vt
    ur = (vy - lr * w) / vt
    gf = 1.0 / ((1.0 + uf * uf) * vt)
    gr = 1.0 / ((1.0 + ur * ur) * vt)
    af = (delta - atan(uf)) * sf
    ar = -atan(ur) * sr
    daf = vec3(-sf * gf, -sf * gf * lf, sf * gf * uf * dvt)
    dar = vec3(-sr * gr, sr * gr * lr, sr * gr * ur * dvt)
    return af, ar, daf, dar


@ti.func
def slip_ratio(wheel: ti.f64, Re: ti.f64, v: ti.f64, v_eps: ti.f64):
    """kappa [-] of eq. (5), (wheel*Re - v) / max(|wheel*Re|, |v|, v_eps), and its partials
    d kappa / d wheel [s/rad] and d kappa / d v [s/m] (v = wheel-centre speed of eq. 6)."""
    u = wheel * Re
    num = u - v
    den = v_eps
    dden_dw = 0.0
    dden_dv = 0.0
    if ti.abs(u) >= ti.abs(v) and ti.abs(u) >= v_eps:
        den = ti.abs(u)
        dden_dw = Re * sgn_pos(u)
    elif ti.abs(v) >= v_eps:
        den = ti.abs(v)
        dden_dv = sgn_pos(v)
    inv = 1.0 / den
    k = num * inv
    return k, (Re - k * dden_dw) * inv, (-1.0 - k * dden_dv) * inv


@ti.func
def combined_weight(a: ti.f64, b: ti.f64, r1: ti.f64, r2: ti.f64):
    """G = cos(atan(Bg a)), Bg = r1 cos(atan(r2 b)) (eq. 8, Pacejka's weighting function) and
    dG/da, dG/db. Gx = G(alpha, kappa; rx1, rx2); Gy = G(kappa, alpha; ry1, ry2)."""
    s = 1.0 + (r2 * b) * (r2 * b)
    inv_sqrt_s = 1.0 / ti.sqrt(s)
    Bg = r1 * inv_sqrt_s
    q = Bg * a
    G = 1.0 / ti.sqrt(1.0 + q * q)
    G3q = G * G * G * q
    dBg_db = -r1 * r2 * r2 * b * inv_sqrt_s / s
    return G, -G3q * Bg, -G3q * a * dBg_db
