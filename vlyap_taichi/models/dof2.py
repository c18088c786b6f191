"""2-DOF single-track model, paper eq. (1): state [vy, w], vx a fixed parameter."""

import taichi as ti

from ..tyres import slip_angles
from ._outcomes import check_vx_fixed, complete_planar, outcome_converged
from ._vehicle import N_PARAMS, S_FRONT, I, front_speed, jumps_where_steered, lateral_force, on_positive_side
from .base import Model


@ti.func
def rhs_2dof_lanes(X: ti.template(), p: ti.template()):
    """f = [dvy/dt m/s^2, dw/dt rad/s^2] of eq. (1) and its exact Jacobian, for W lanes: X (2, W) -> (2, W), (4, W)."""
    vy, w = X[0, :], X[1, :]
    vx = p[I["vx_fixed"], :]
    m, Iz, lf, lr, cd = p[I["m"], :], p[I["Iz"], :], p[I["lf"], :], p[I["lr"], :], p[I["cos_d"], :]
    inv_m, inv_Iz = 1.0 / m, 1.0 / Iz  # loop-invariant: hoisted, no division per stage
    pf = on_positive_side(front_speed(vy, w, vx, p), p, S_FRONT)
    sd, v_eps = p[I["sin_d"], :], p[I["v_eps"], :]
    af, ar, daf, dar = slip_angles(vy, w, vx, lf, lr, p[I["delta"], :], cd, sd, v_eps, pf, vx >= 0.0)
    Fsf, kf = lateral_force(af, p, True)
    Fsr, kr = lateral_force(ar, p, False)
    F = ti.Matrix.rows([-vx * w + (Fsf * cd + Fsr) * inv_m, (Fsf * cd * lf - Fsr * lr) * inv_Iz])
    dFf0, dFf1 = kf * daf[0, :], kf * daf[1, :]
    dFr0, dFr1 = kr * dar[0, :], kr * dar[1, :]
    JJ = ti.Matrix.rows(
        [
            (dFf0 * cd + dFr0) * inv_m,
            (dFf1 * cd + dFr1) * inv_m - vx,
            (dFf0 * cd * lf - dFr0 * lr) * inv_Iz,
            (dFf1 * cd * lf - dFr1 * lr) * inv_Iz,
        ]
    )
    return F, JJ


@ti.func
def switches_2dof_lanes(X: ti.template(), p: ti.template()):
    """g = v_xf [m/s] (eq. 7's front switch; vx is a parameter), its gradient (2, W) and the lanes
    where f jumps (delta != 0)."""
    sd = p[I["sin_d"], :]
    G = ti.Matrix.rows([front_speed(X[0, :], X[1, :], p[I["vx_fixed"], :], p)])
    return G, ti.Matrix.rows([sd, p[I["lf"], :] * sd]), ti.select(sd != 0.0, 1, 0)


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
    rhs_jac_lanes=rhs_2dof_lanes,
    n_switches=1,
    switches_jump=jumps_where_steered,
    switch_lanes=switches_2dof_lanes,
    speed_index=-1,
    description="2-DOF single-track (lateral, yaw), constant vx",
    dof=2,
    complete=complete_planar,
    outcome=outcome_converged,
    outcome_needs_f=True,
    check=check_vx_fixed,
    reference="paper eq. (1)",
)
