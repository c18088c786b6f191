"""3-DOF single-track model, paper eq. (2): state [vy, w, vx]."""

import taichi as ti

from ..tyres import slip_angles
from ._vehicle import N_PARAMS, I, lateral_force
from .base import Model

vec3 = ti.types.vector(3, ti.f64)


@ti.func
def rhs_3dof(x: ti.template(), p: ti.template()):
    """f = [dvy/dt m/s^2, dw/dt rad/s^2, dvx/dt m/s^2] of eq. (2) and its exact Jacobian (3x3)."""
    vy, w, vx = x[0], x[1], x[2]
    m, Iz, lf, lr = p[I["m"]], p[I["Iz"]], p[I["lf"]], p[I["lr"]]
    cd, sd = p[I["cos_d"]], p[I["sin_d"]]
    af, ar, daf, dar = slip_angles(vy, w, vx, lf, lr, p[I["delta"]], cd, sd, p[I["v_eps"]])
    Fsf, kf = lateral_force(af, p, True)
    Fsr, kr = lateral_force(ar, p, False)
    f = vec3(
        -vx * w + (Fsf * cd + Fsr) / m,
        (Fsf * cd * lf - Fsr * lr) / Iz,
        vy * w - Fsf * sd / m,
    )
    dFf = kf * daf
    dFr = kr * dar
    J = ti.Matrix.zero(ti.f64, 3, 3)
    for j in ti.static(range(3)):
        J[0, j] = (dFf[j] * cd + dFr[j]) / m
        J[1, j] = (dFf[j] * cd * lf - dFr[j] * lr) / Iz
        J[2, j] = -dFf[j] * sd / m
    J[0, 1] -= vx
    J[0, 2] -= w
    J[2, 0] += w
    J[2, 1] += vy
    return f, J


@ti.func
def inertia_3dof(p: ti.template()):
    """Generalised inertia of each state [kg or kg m^2] (energy scaling for step control)."""
    return ti.Vector([p[I["m"]], p[I["Iz"]], p[I["m"]]], ti.f64)


MODEL = Model(
    name="3dof",
    n=3,
    n_params=N_PARAMS,
    state_names=("vy", "w", "vx"),
    state_units=("m/s", "rad/s", "m/s"),
    inertia=inertia_3dof,
    rhs_jac=rhs_3dof,
    speed_index=2,
    description="3-DOF single-track (lateral, yaw, longitudinal)",
    reference="paper eq. (2), slip angles eq. (7) with sgn factors",
)
