"""5-DOF single-track model, paper eq. (3): state [vy, w, vx, wf, wr] with wheel spin."""

import taichi as ti

from ..tyres import rows_scaled, slip_angles, slip_ratio, slip_ratio_branch
from ._outcomes import complete_with_wheels, outcome_recovered
from ._vehicle import (
    N_PARAMS,
    S_FRONT,
    S_SPEED,
    I,
    combined_axle_forces,
    front_speed,
    jumps_where_steered,
    on_positive_side,
    switches_planar,
)
from .base import Model


@ti.func
def rhs_5dof_lanes(X: ti.template(), p: ti.template(), equal_tests: ti.template() = False):
    """f = [dvy/dt, dw/dt, dvx/dt, dwf/dt, dwr/dt] (m/s^2, rad/s^2) of eq. (3), with slip ratios
    of eqs. (5)-(6), slip angles of eq. (7), combined slip of eq. (8), and its exact Jacobian, for
    W lanes: X (5, W) -> (5, W), (25, W) (``equal_tests``: sincos's quadrant form, same values)."""
    vy, w, vx, wf, wr = X[0, :], X[1, :], X[2, :], X[3, :], X[4, :]
    m, Iz, lf, lr = p[I["m"], :], p[I["Iz"], :], p[I["lf"], :], p[I["lr"], :]
    Jw, Re = p[I["J"], :], p[I["Re"], :]
    cd, sd, v_eps = p[I["cos_d"], :], p[I["sin_d"], :], p[I["v_eps"], :]
    kx, ky = p[I["kx"], :], p[I["ky"], :]
    inv_m, inv_Iz, inv_Jw = 1.0 / m, 1.0 / Iz, 1.0 / Jw  # loop-invariant: hoisted, no division per stage
    zero = ti.Vector.zero(ti.f64, X.m)
    vxf = front_speed(vy, w, vx, p)  # eq. (6)
    pf = on_positive_side(vxf, p, S_FRONT)
    px = on_positive_side(vx, p, S_SPEED)
    af, ar, daf3, dar3 = slip_angles(vy, w, vx, lf, lr, p[I["delta"], :], cd, sd, v_eps, pf, px)
    daf = ti.Matrix.rows([daf3[0, :], daf3[1, :], daf3[2, :], zero, zero])
    dar = ti.Matrix.rows([dar3[0, :], dar3[1, :], dar3[2, :], zero, zero])
    kf, dkf_dw, dkf_dv = slip_ratio(wf, Re, vxf, v_eps)
    kr, dkr_dw, dkr_dv = slip_ratio(wr, Re, vx, v_eps)
    dkf = ti.Matrix.rows([dkf_dv * sd, dkf_dv * lf * sd, dkf_dv * cd, dkf_dw, zero])
    dkr = ti.Matrix.rows([zero, zero, dkr_dv, zero, dkr_dw])
    Flf, dFlf, Fsf, dFsf = combined_axle_forces(af, daf, kf, dkf, p, True, equal_tests)
    Flr, dFlr, Fsr, dFsr = combined_axle_forces(ar, dar, kr, dkr, p, False, equal_tests)
    Fy_f = Flf * sd + Fsf * cd  # front axle force along the body's y axis
    dFy_f = rows_scaled(sd, dFlf) + rows_scaled(cd, dFsf)
    F = ti.Matrix.rows(
        [
            -vx * w + (Fy_f + Fsr - ky * vy * ti.abs(vy)) * inv_m,
            (Fy_f * lf - Fsr * lr) * inv_Iz,
            vy * w + (Flf * cd - Fsf * sd + Flr - kx * vx * ti.abs(vx)) * inv_m,
            (p[I["Tdf"], :] - Re * Flf) * inv_Jw,
            (p[I["Tdr"], :] - Re * Flr) * inv_Jw,
        ]
    )
    r0 = rows_scaled(inv_m, dFy_f + dFsr)
    r1 = rows_scaled(inv_Iz, rows_scaled(lf, dFy_f) - rows_scaled(lr, dFsr))
    r2 = rows_scaled(inv_m, rows_scaled(cd, dFlf) - rows_scaled(sd, dFsf) + dFlr)
    r3 = rows_scaled(-Re * inv_Jw, dFlf)
    r4 = rows_scaled(-Re * inv_Jw, dFlr)
    JJ = ti.Matrix.rows(
        [
            r0[0, :] - 2.0 * ky * ti.abs(vy) * inv_m, r0[1, :] - vx, r0[2, :] - w, r0[3, :], r0[4, :],
            r1[0, :], r1[1, :], r1[2, :], r1[3, :], r1[4, :],
            r2[0, :] + w, r2[1, :] + vy, r2[2, :] - 2.0 * kx * ti.abs(vx) * inv_m, r2[3, :], r2[4, :],
            r3[0, :], r3[1, :], r3[2, :], r3[3, :], r3[4, :],
            r4[0, :], r4[1, :], r4[2, :], r4[3, :], r4[4, :],
        ]
    )  # fmt: skip
    return F, JJ


@ti.func
def rhs_5dof_lanes_substeps(X: ti.template(), p: ti.template()):
    """:func:`rhs_5dof_lanes` for the sub-step RK4 step (same bits): sincos's quadrant decisions as
    equality tests, which LLVM compiles faster there (5-8 %, measured in benchmarks/README.md)."""
    return rhs_5dof_lanes(X, p, True)


@ti.func
def inertia_5dof(p: ti.template()):
    """Generalised inertia of each state [kg or kg m^2] (energy scaling for step control)."""
    return ti.Vector([p[I["m"]], p[I["Iz"]], p[I["m"]], p[I["J"]], p[I["J"]]], ti.f64)


@ti.func
def switches_5dof_lanes(X: ti.template(), p: ti.template()):
    """g = [v_xf, vx] [m/s] (eq. 7's switches), their gradients (10, W) and the lanes where f jumps."""
    G, active = switches_planar(X[0, :], X[1, :], X[2, :], p)
    sd, zero = p[I["sin_d"], :], ti.Vector.zero(ti.f64, X.m)
    DG = ti.Matrix.rows([sd, p[I["lf"], :] * sd, p[I["cos_d"], :], zero, zero, zero, zero, zero + 1.0, zero, zero])
    return G, DG, active


@ti.func
def kink_branch_5dof_lanes(X: ti.template(), p: ti.template()):
    """Branch code [-] per lane of the piecewise terms of eqs. (5)-(7) at the states X (5, W): the
    active term of each slip-ratio denominator, |vx| < v_eps, sgn(vx), sgn(v_xf); f or J has a
    kink (or, with delta != 0, a jump) where it changes."""
    v_eps = p[I["v_eps"], :]
    vxf = X[2, :] * p[I["cos_d"], :] + (X[0, :] + p[I["lf"], :] * X[1, :]) * p[I["sin_d"], :]  # eq. (6)
    bf = slip_ratio_branch(X[3, :], p[I["Re"], :], vxf, v_eps)
    br = slip_ratio_branch(X[4, :], p[I["Re"], :], X[2, :], v_eps)
    low = ti.select(ti.abs(X[2, :]) < v_eps, 1, 0)
    return bf + 3 * br + 9 * low + 18 * ti.select(X[2, :] >= 0.0, 1, 0) + 36 * ti.select(vxf >= 0.0, 1, 0)


MODEL = Model(
    name="5dof",
    n=5,
    n_params=N_PARAMS,
    state_names=("vy", "w", "vx", "wf", "wr"),
    state_units=("m/s", "rad/s", "m/s", "rad/s", "rad/s"),
    inertia=inertia_5dof,
    rhs_jac_lanes=rhs_5dof_lanes,
    rhs_jac_lanes_substeps=rhs_5dof_lanes_substeps,
    kink_branch_lanes=kink_branch_5dof_lanes,
    n_switches=2,
    switches_jump=jumps_where_steered,
    switch_lanes=switches_5dof_lanes,
    speed_index=2,
    zmax_factor=0.5,
    rho_min=400.0,
    # the wheel speeds out of exp-midpoint's error norm: their stiff modes are taken exactly by the
    # exponential, and what their errors do to the slip ratios the body states' estimate sees
    error_weights=(1.0, 1.0, 1.0, 0.0, 0.0),
    description="5-DOF single-track (lateral, yaw, longitudinal, front and rear wheel spin)",
    dof=5,
    complete=complete_with_wheels,
    outcome=outcome_recovered,
    reference="paper eqs. (3)-(8)",
)
