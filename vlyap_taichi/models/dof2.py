"""2-DOF single-track model, paper eq. (1): state [vy, w], vx a fixed parameter."""

import taichi as ti

from ..tyres import slip_angles
from ._vehicle import N_PARAMS, I, lateral_force
from .base import Model

vec2 = ti.types.vector(2, ti.f64)


@ti.func
def rhs_2dof(x: ti.template(), p: ti.template()):
    """f = [dvy/dt m/s^2, dw/dt rad/s^2] of eq. (1) and its exact Jacobian (2x2)."""
    vy, w = x[0], x[1]
    vx = p[I["vx_fixed"]]
    m, Iz, lf, lr, cd = p[I["m"]], p[I["Iz"]], p[I["lf"]], p[I["lr"]], p[I["cos_d"]]
    af, ar, daf, dar = slip_angles(vy, w, vx, lf, lr, p[I["delta"]], cd, p[I["sin_d"]], p[I["v_eps"]])
    Fsf, kf = lateral_force(af, p, True)
    Fsr, kr = lateral_force(ar, p, False)
    f = vec2(-vx * w + (Fsf * cd + Fsr) / m, (Fsf * cd * lf - Fsr * lr) / Iz)
    J = ti.Matrix.zero(ti.f64, 2, 2)
    for j in ti.static(range(2)):
        dFf = kf * daf[j]
        dFr = kr * dar[j]
        J[0, j] = (dFf * cd + dFr) / m
        J[1, j] = (dFf * cd * lf - dFr * lr) / Iz
    J[0, 1] -= vx
    return f, J


@ti.func
def inertia_2dof(p: ti.template()):
    """Generalised inertia of each state [kg or kg m^2] (energy scaling for step control)."""
    return ti.Vector([p[I["m"]], p[I["Iz"]]], ti.f64)


MODEL = Model(
    name="2dof",
    n=2,
    n_params=N_PARAMS,
    state_names=("vy", "w"),
    state_units=("m/s", "rad/s"),
    inertia=inertia_2dof,
    rhs_jac=rhs_2dof,
    speed_index=-1,
    description="2-DOF single-track (lateral, yaw), constant vx",
    reference="paper eq. (1)",
)
