"""3-DOF single-track model, paper eq. (2): state [vy, w, vx]."""

import taichi as ti

from ..engine.lanes import vector_doubles
from ..tyres import slip_angles
from ._outcomes import complete_with_speed, outcome_recovered
from ._vehicle import (
    N_PARAMS,
    S_FRONT,
    S_SPEED,
    I,
    front_speed,
    jumps_where_steered,
    lateral_forces,
    lateral_forces_apart,
    on_positive_side,
    switches_planar,
)
from .base import Model


@ti.func
def rhs_3dof_lanes(X: ti.template(), p: ti.template(), equal_tests: ti.template() = False,
                   stacked: ti.template() = True):  # fmt: skip
    """f = [dvy/dt m/s^2, dw/dt rad/s^2, dvx/dt m/s^2] of eq. (2) and its exact Jacobian, for W
    lanes: X (3, W) -> (3, W), (9, W). Code forms with the same values: ``equal_tests`` (sincos's
    quadrant decisions), ``stacked`` (both axles' magic formulas in one call)."""
    vy, w, vx = X[0, :], X[1, :], X[2, :]
    m, Iz, lf, lr = p[I["m"], :], p[I["Iz"], :], p[I["lf"], :], p[I["lr"], :]
    cd, sd = p[I["cos_d"], :], p[I["sin_d"], :]
    inv_m, inv_Iz = 1.0 / m, 1.0 / Iz  # loop-invariant: hoisted, no division per stage
    pf = on_positive_side(front_speed(vy, w, vx, p), p, S_FRONT)
    px = on_positive_side(vx, p, S_SPEED)
    af, ar, daf, dar = slip_angles(vy, w, vx, lf, lr, p[I["delta"], :], cd, sd, p[I["v_eps"], :], pf, px)
    forces = ti.static(lateral_forces if stacked else lateral_forces_apart)
    Fsf, kf, Fsr, kr = forces(af, ar, p, equal_tests)  # both axles (stacked: in one call)
    F = ti.Matrix.rows(
        [
            -vx * w + (Fsf * cd + Fsr) * inv_m,
            (Fsf * cd * lf - Fsr * lr) * inv_Iz,
            vy * w - Fsf * sd * inv_m,
        ]
    )
    dFf = [kf * daf[j, :] for j in ti.static(range(3))]
    dFr = [kr * dar[j, :] for j in ti.static(range(3))]
    r0 = [(dFf[j] * cd + dFr[j]) * inv_m for j in ti.static(range(3))]
    r1 = [(dFf[j] * cd * lf - dFr[j] * lr) * inv_Iz for j in ti.static(range(3))]
    r2 = [-dFf[j] * sd * inv_m for j in ti.static(range(3))]
    JJ = ti.Matrix.rows([r0[0], r0[1] - vx, r0[2] - w, r1[0], r1[1], r1[2], r2[0] + w, r2[1] + vy, r2[2]])
    return F, JJ


#: the plain sub-step kernel (no switch landing) takes the sub-step form (one call per axle,
#: sincos's quadrant decisions as equality tests) only with AVX-512, where it was measured faster;
#: with AVX2 the fixed step's form is faster there (3-DOF `rk4-rho` against fixed RK4 1.11 / 1.26
#: instead of 1.22 / 1.49, high / low road, paper grid; benchmarks/README.md)
_APART_IN_PLAIN_KERNEL = vector_doubles() >= 8


@ti.func
def rhs_3dof_lanes_substeps(X: ti.template(), p: ti.template()):
    """:func:`rhs_3dof_lanes` for the sub-step RK4 step (same bits): in the kernel with the switch
    landing (the step loop appended the frozen sides) sincos's quadrant decisions as equality
    tests and the axles' magic formulas stacked; in the plain kernel, with AVX-512, equality tests
    and one call per axle, else the fixed step's form; measured in benchmarks/README.md."""
    landing = ti.static(p.n > N_PARAMS)
    apart = ti.static(_APART_IN_PLAIN_KERNEL and not landing)
    return rhs_3dof_lanes(X, p, ti.static(landing or apart), ti.static(not apart))


@ti.func
def switches_3dof_lanes(X: ti.template(), p: ti.template()):
    """g = [v_xf, vx] [m/s] (eq. 7's switches), their gradients (6, W) and the lanes where f jumps."""
    G, active = switches_planar(X[0, :], X[1, :], X[2, :], p)
    sd, zero = p[I["sin_d"], :], ti.Vector.zero(ti.f64, X.m)
    DG = ti.Matrix.rows([sd, p[I["lf"], :] * sd, p[I["cos_d"], :], zero, zero, zero + 1.0])
    return G, DG, active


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
    rhs_jac_lanes=rhs_3dof_lanes,
    rhs_jac_lanes_substeps=rhs_3dof_lanes_substeps,
    n_switches=2,
    switches_jump=jumps_where_steered,
    switch_lanes=switches_3dof_lanes,
    speed_index=2,
    zmax_factor=1.5,  # h * rho <= 1.5: RK4 still positive and monotone; 1.10 instead of 1.17 sub-steps (low road)
    description="3-DOF single-track (lateral, yaw, longitudinal)",
    dof=3,
    complete=complete_with_speed,
    outcome=outcome_recovered,
    reference="paper eq. (2), slip angles eq. (7) with sgn factors",
)
