"""5-DOF single-track model, paper eq. (3): state [vy, w, vx, wf, wr] with wheel spin."""

import taichi as ti

from ..tyres import slip_angles, slip_ratio, slip_ratio_branch
from ._outcomes import complete_with_wheels, outcome_recovered
from ._vehicle import (
    N_PARAMS,
    S_FRONT,
    S_SPEED,
    I,
    combined_axle_forces,
    front_speed,
    gadd,
    gdense,
    gscale,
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
    # gradients over the state as sparse lists (models._vehicle.gscale: None where zero at every
    # state), bound with ti.static so that each None stays None
    daf = ti.static([daf3[0, :], daf3[1, :], daf3[2, :], None, None])
    dar = ti.static([dar3[0, :], dar3[1, :], dar3[2, :], None, None])
    kf, dkf_dw, dkf_dv = slip_ratio(wf, Re, vxf, v_eps)
    kr, dkr_dw, dkr_dv = slip_ratio(wr, Re, vx, v_eps)
    dkf0, dkf1, dkf2 = dkf_dv * sd, dkf_dv * lf * sd, dkf_dv * cd
    dkf = ti.static([dkf0, dkf1, dkf2, dkf_dw, None])
    dkr = ti.static([None, None, dkr_dv, None, dkr_dw])
    Flf, dFlf, Fsf, dFsf = ti.static(combined_axle_forces(af, daf, kf, dkf, p, True, equal_tests))
    Flr, dFlr, Fsr, dFsr = ti.static(combined_axle_forces(ar, dar, kr, dkr, p, False, equal_tests))
    Fy_f = Flf * sd + Fsf * cd  # front axle force along the body's y axis
    dFy_f = ti.static(gadd(gscale(sd, dFlf), gscale(cd, dFsf)))
    F = ti.Matrix.rows(
        [
            -vx * w + (Fy_f + Fsr - ky * vy * ti.abs(vy)) * inv_m,
            (Fy_f * lf - Fsr * lr) * inv_Iz,
            vy * w + (Flf * cd - Fsf * sd + Flr - kx * vx * ti.abs(vx)) * inv_m,
            (p[I["Tdf"], :] - Re * Flf) * inv_Jw,
            (p[I["Tdr"], :] - Re * Flr) * inv_Jw,
        ]
    )
    mrj = -Re * inv_Jw
    r0 = ti.static(gscale(inv_m, gadd(dFy_f, dFsr)))
    r1 = ti.static(gscale(inv_Iz, gadd(gscale(lf, dFy_f), gscale(lr, dFsr), -1.0)))
    r2 = ti.static(gscale(inv_m, gadd(gadd(gscale(cd, dFlf), gscale(sd, dFsf), -1.0), dFlr)))
    r3 = ti.static(gscale(mrj, dFlf))
    r4 = ti.static(gscale(mrj, dFlr))
    J = ti.static(gdense(r0 + r1 + r2 + r3 + r4, zero))
    JJ = ti.Matrix.rows(
        [
            J[0] - 2.0 * ky * ti.abs(vy) * inv_m, J[1] - vx, J[2] - w, J[3], J[4],
            J[5], J[6], J[7], J[8], J[9],
            J[10] + w, J[11] + vy, J[12] - 2.0 * kx * ti.abs(vx) * inv_m, J[13], J[14],
            J[15], J[16], J[17], J[18], J[19],
            J[20], J[21], J[22], J[23], J[24],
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
    jacobian_zeros=((3, 4), (4, 3)),  # dwf'/dwr = dwr'/dwf = 0
    description="5-DOF single-track (lateral, yaw, longitudinal, front and rear wheel spin)",
    dof=5,
    complete=complete_with_wheels,
    outcome=outcome_recovered,
    reference="paper eqs. (3)-(8)",
)
