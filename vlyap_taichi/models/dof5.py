"""5-DOF single-track model, paper eq. (3): state [vy, w, vx, wf, wr] with wheel spin."""

import taichi as ti

from ..tyres import slip_angles, slip_ratio
from ._vehicle import N_PARAMS, I, combined_axle_forces
from .base import Model

vec5 = ti.types.vector(5, ti.f64)


@ti.func
def rhs_5dof(x: ti.template(), p: ti.template()):
    """f = [dvy/dt, dw/dt, dvx/dt, dwf/dt, dwr/dt] (m/s^2, rad/s^2) of eq. (3), with slip ratios
    of eqs. (5)-(6), slip angles of eq. (7), combined slip of eq. (8), and its exact Jacobian."""
    vy, w, vx, wf, wr = x[0], x[1], x[2], x[3], x[4]
    m, Iz, lf, lr, Jw, Re = p[I["m"]], p[I["Iz"]], p[I["lf"]], p[I["lr"]], p[I["J"]], p[I["Re"]]
    cd, sd, v_eps = p[I["cos_d"]], p[I["sin_d"]], p[I["v_eps"]]
    kx, ky = p[I["kx"]], p[I["ky"]]
    af, ar, daf3, dar3 = slip_angles(vy, w, vx, lf, lr, p[I["delta"]], cd, sd, v_eps)
    daf = vec5(daf3[0], daf3[1], daf3[2], 0.0, 0.0)
    dar = vec5(dar3[0], dar3[1], dar3[2], 0.0, 0.0)
    vxf = vx * cd + (vy + lf * w) * sd  # eq. (6)
    kf, dkf_dw, dkf_dv = slip_ratio(wf, Re, vxf, v_eps)
    kr, dkr_dw, dkr_dv = slip_ratio(wr, Re, vx, v_eps)
    dkf = vec5(dkf_dv * sd, dkf_dv * lf * sd, dkf_dv * cd, dkf_dw, 0.0)
    dkr = vec5(0.0, 0.0, dkr_dv, 0.0, dkr_dw)
    Flf, dFlf, Fsf, dFsf = combined_axle_forces(af, daf, kf, dkf, p, True)
    Flr, dFlr, Fsr, dFsr = combined_axle_forces(ar, dar, kr, dkr, p, False)
    Fy_f = Flf * sd + Fsf * cd  # front axle force along the body's y axis
    dFy_f = dFlf * sd + dFsf * cd
    f = vec5(
        -vx * w + (Fy_f + Fsr - ky * vy * ti.abs(vy)) / m,
        (Fy_f * lf - Fsr * lr) / Iz,
        vy * w + (Flf * cd - Fsf * sd + Flr - kx * vx * ti.abs(vx)) / m,
        (p[I["Tdf"]] - Re * Flf) / Jw,
        (p[I["Tdr"]] - Re * Flr) / Jw,
    )
    r0 = (dFy_f + dFsr) / m
    r1 = (dFy_f * lf - dFsr * lr) / Iz
    r2 = (dFlf * cd - dFsf * sd + dFlr) / m
    r3 = -Re * dFlf / Jw
    r4 = -Re * dFlr / Jw
    J = ti.Matrix.rows([r0, r1, r2, r3, r4])
    J[0, 0] -= 2.0 * ky * ti.abs(vy) / m
    J[0, 1] -= vx
    J[0, 2] -= w
    J[2, 0] += w
    J[2, 1] += vy
    J[2, 2] -= 2.0 * kx * ti.abs(vx) / m
    return f, J


@ti.func
def inertia_5dof(p: ti.template()):
    """Generalised inertia of each state [kg or kg m^2] (energy scaling for step control)."""
    return ti.Vector([p[I["m"]], p[I["Iz"]], p[I["m"]], p[I["J"]], p[I["J"]]], ti.f64)


MODEL = Model(
    name="5dof",
    n=5,
    n_params=N_PARAMS,
    state_names=("vy", "w", "vx", "wf", "wr"),
    state_units=("m/s", "rad/s", "m/s", "rad/s", "rad/s"),
    inertia=inertia_5dof,
    rhs_jac=rhs_5dof,
    speed_index=2,
    description="5-DOF single-track (lateral, yaw, longitudinal, front and rear wheel spin)",
    reference="paper eqs. (3)-(8)",
)
