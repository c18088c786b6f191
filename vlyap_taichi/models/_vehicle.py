"""Shared pieces of the single-track vehicle models: parameter access and axle forces."""

import taichi as ti

from ..params import PARAM_INDEX as I
from ..params import PARAM_NAMES
from ..tyres import combined_weight, magic_formula, slip_ratio

N_PARAMS = len(PARAM_NAMES)
vec5 = ti.types.vector(5, ti.f64)


@ti.func
def lateral_force(alpha: ti.f64, p: ti.template(), front: ti.template()):
    """Steady-state axle lateral force F_s0 [N] and dF/dalpha [N/rad] (eq. 4, lateral coefficients)."""
    F, dF = 0.0, 0.0
    if ti.static(front):
        F, dF = magic_formula(alpha, p[I["Bfy"]], p[I["Cfy"]], p[I["Dfy"]], p[I["Efy"]])
    else:
        F, dF = magic_formula(alpha, p[I["Bry"]], p[I["Cry"]], p[I["Dry"]], p[I["Ery"]])
    return F, dF


@ti.func
def longitudinal_force(kappa: ti.f64, p: ti.template(), front: ti.template()):
    """Steady-state axle longitudinal force F_l0 [N] and dF/dkappa [N] (eq. 4, longitudinal)."""
    F, dF = 0.0, 0.0
    if ti.static(front):
        F, dF = magic_formula(kappa, p[I["Bfx"]], p[I["Cfx"]], p[I["Dfx"]], p[I["Efx"]])
    else:
        F, dF = magic_formula(kappa, p[I["Brx"]], p[I["Crx"]], p[I["Drx"]], p[I["Erx"]])
    return F, dF


@ti.func
def combined_axle_forces(
    alpha: ti.f64, dalpha: vec5, kappa: ti.f64, dkappa: vec5, p: ti.template(), front: ti.template()
):
    """(F_l [N], grad F_l, F_s [N], grad F_s) of one axle under combined slip (eqs. 4 and 8);
    gradients w.r.t. the 5-DOF state [vy, w, vx, wf, wr]."""
    Fs0, dFs0 = lateral_force(alpha, p, front)
    Fl0, dFl0 = longitudinal_force(kappa, p, front)
    Gx, dGx_da, dGx_dk = combined_weight(alpha, kappa, p[I["rx1"]], p[I["rx2"]])
    Gy, dGy_dk, dGy_da = combined_weight(kappa, alpha, p[I["ry1"]], p[I["ry2"]])
    Fl = Fl0 * Gx
    Fs = Fs0 * Gy
    dFl = (dFl0 * Gx + Fl0 * dGx_dk) * dkappa + (Fl0 * dGx_da) * dalpha
    dFs = (dFs0 * Gy + Fs0 * dGy_da) * dalpha + (Fs0 * dGy_dk) * dkappa
    return Fl, dFl, Fs, dFs


__all__ = ["N_PARAMS", "I", "lateral_force", "longitudinal_force", "combined_axle_forces", "slip_ratio"]
