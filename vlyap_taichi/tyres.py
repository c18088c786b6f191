"""Tyre kinematics and forces as Taichi functions, each returning a value and its derivatives.

References: the paper's eqs. (4)-(8); Pacejka, *Tyre and Vehicle Dynamics* (2012), ch. 4
(combined-slip weighting functions). Every function here is model-agnostic: it knows nothing of
which vehicle model calls it.

Lanes: every argument and result is a ``ti.Vector`` of W lanes (W points advanced together by
one thread, see ``vlyap_taichi.lanes``; W = 1 for the scalar path), and every function is
branch-free (``ti.select``), so the W lanes compile to SIMD instructions. Gradients are
``ti.Matrix`` (k, W): one row per state component. Identities used to save transcendental
calls: ``cos(atan(x)) = 1/sqrt(1 + x^2)``; ``sin`` and ``cos`` of one angle share one reduction.
"""

import taichi as ti

from .elementary import atan, sincos, sincos_equal_tests


@ti.func
def sgn_pos(x):
    """sgn(x) with sgn(0) = +1 (dimensionless; used by eqs. 7 and the v_eps floor)."""
    return ti.select(x >= 0.0, 1.0, -1.0)


@ti.func
def magic_formula(x, B, C, D, E, equal_tests: ti.template() = False):
    """Y [N] and dY/dx of Y = D sin(C atan(Bx - E(Bx - atan Bx))) (eq. 4); x in rad or unit slip
    (``equal_tests``: the form of sincos's quadrant decisions, same values)."""
    bx = B * x
    phi = bx - E * (bx - atan(bx))
    sin_t, cos_t = ti.static(sincos_equal_tests if equal_tests else sincos)(C * atan(phi))
    dphi = B * (1.0 - E + E / (1.0 + bx * bx))
    return D * sin_t, D * C * cos_t * dphi / (1.0 + phi * phi)


@ti.func
def with_sign_of(a, x):
    """a sgn(x) with sgn(0) = +1, as a select (exact: only the sign bit changes)."""
    return ti.select(x >= 0.0, a, -a)


@ti.func
def with_sign(a, pos):
    """a where the lane mask ``pos`` is set, else -a (exact: only the sign bit changes)."""
    return ti.select(pos, a, -a)


@ti.func
def regularised_speed(vx, v_eps, pos):
    """(v~x, dv~x/dvx) [m/s, -] with v~x = s max(|vx|, v_eps) (low-speed floor), s = +1 where
    ``pos`` is set, else -1: s = sgn(vx) (sgn(0) = +1) gives v~x = vx exactly outside the floor; a
    side frozen across vx = 0 gives the smooth continuation of one side's field."""
    small = ti.abs(vx) < v_eps
    same = pos == (vx >= 0.0)
    return ti.select(small, with_sign(v_eps, pos), with_sign(vx, same)), ti.select(small, 0.0, with_sign(1.0, same))


@ti.func
def slip_angles(vy, w, vx, lf, lr, delta, cos_d, sin_d, v_eps, front_pos, speed_pos):
    """alpha_f, alpha_r [rad] of eq. (7) and their gradients w.r.t. (vy [m/s], w [rad/s], vx [m/s])
    as (3, W) blocks. The sgn(v_xf), sgn(v_xr) = sgn(vx) factors (and the floor's sgn(vx)) are +1
    where the lane masks ``front_pos``, ``speed_pos`` are set, else -1: the signs of v_xf and vx
    (today's f), or a side frozen by the step loop across a switch of eq. (7)."""
    vt, dvt = regularised_speed(vx, v_eps, speed_pos)
    uf = (vy + lf * w) / vt
    ur = (vy - lr * w) / vt
    gf = with_sign(1.0 / ((1.0 + uf * uf) * vt), front_pos)
    gr = with_sign(1.0 / ((1.0 + ur * ur) * vt), speed_pos)
    af = with_sign(delta - atan(uf), front_pos)
    ar = with_sign(-atan(ur), speed_pos)
    daf = ti.Matrix.rows([-gf, -gf * lf, gf * uf * dvt])
    dar = ti.Matrix.rows([-gr, gr * lr, gr * ur * dvt])
    return af, ar, daf, dar


@ti.func
def slip_ratio(wheel, Re, v, v_eps):
    """kappa [-] of eq. (5), (wheel*Re - v) / max(|wheel*Re|, |v|, v_eps), and its partials
    d kappa / d wheel [s/rad] and d kappa / d v [s/m] (v = wheel-centre speed of eq. 6)."""
    u = wheel * Re
    au = ti.abs(u)
    av = ti.abs(v)
    use_u = (au >= av) & (au >= v_eps)
    use_v = ~use_u & (av >= v_eps)
    den = ti.select(use_u, au, ti.select(use_v, av, v_eps))
    dden_dw = ti.select(use_u, with_sign_of(Re, u), 0.0)
    dden_dv = ti.select(use_v, with_sign_of(1.0, v), 0.0)
    inv = 1.0 / den
    k = (u - v) * inv
    return k, (Re - k * dden_dw) * inv, (-1.0 - k * dden_dv) * inv


@ti.func
def slip_ratio_branch(wheel, Re, v, v_eps):
    """Which term of eq. (5)'s denominator max(|wheel*Re|, |v|, v_eps) is active, as in
    :func:`slip_ratio`: 0, 1 or 2 [-]; kappa's derivatives jump where it changes."""
    au = ti.abs(wheel * Re)
    av = ti.abs(v)
    return ti.select((au >= av) & (au >= v_eps), 0, ti.select(av >= v_eps, 1, 2))


@ti.func
def combined_weight(a, b, r1, r2):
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
