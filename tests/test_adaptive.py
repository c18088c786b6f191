"""Stiff modes (wheel spin, low speed): rk4-rho (the 2-/3-DOF default) resolves them; coarse fixed RK4 does not."""

import dataclasses

import numpy as np
import pytest

from vlyap_taichi.api import compute, converge
from vlyap_taichi.grid import Grid
from vlyap_taichi.lyapunov import lyapunov_spectrum
from vlyap_taichi.models import VEHICLE_MODELS, linear_model
from vlyap_taichi.steppers import STEPPERS

RK4, RK4_RHO = STEPPERS["rk4"], STEPPERS["rk4-rho"]


def stiff_matrix(angle=np.deg2rad(10.0)):
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag([-1.0, -1000.0]) @ R.T


def test_every_models_zmax_inside_rk4s_monotone_range():
    """With h * rho <= zmax_used (the method's zmax times the model's zmax_factor), RK4's
    amplification factor R(z) = 1 + z + z^2/2 + z^3/6 of every real mode z = h*lambda in
    [-zmax_used, 0] is positive and increasing in z: each mode contracts, none overtakes a slower
    one. R' has one real root, z* = -1.596 (np.roots); a zmax_used beyond it fails here."""
    zstar = min(r.real for r in np.roots([1 / 6, 1 / 2, 1, 1]) if abs(r.imag) < 1e-12)
    assert -1.6 < zstar < -1.59
    for dof, model in VEHICLE_MODELS.items():
        zu = RK4_RHO.zmax * model.zmax_factor
        z = np.linspace(-zu, 0.0, 2001)
        amp = 1 + z + z**2 / 2 + z**3 / 6
        assert zu < -zstar and (amp > 0).all() and (np.diff(amp) > 0).all(), dof


def test_stiff_linear_system():
    """Rates -1 and -1000 (eigenvectors rotated 10 deg from the frame): fixed RK4 at dt = 0.01
    (|lambda dt| = 10, outside RK4's stability region) blows up; the default method recovers both
    exponents to 1e-4 (the finite-time offset ln(cos 10 deg)/T is 8e-5 at T = 200 s)."""
    A = stiff_matrix()
    x0 = np.array([[1.0, 1.0]])
    _, bad, _ = lyapunov_spectrum(linear_model(2), x0, A.ravel(), t_end=200.0, dt=0.01, integrator=RK4)
    assert bad.status[0] != 0
    _, good, _ = lyapunov_spectrum(linear_model(2), x0, A.ravel(), t_end=200.0, dt=0.01, integrator=RK4_RHO)
    assert good.status[0] == 0
    assert np.max(np.abs(good.spectrum[0] - [-1.0, -1000.0])) <= 1e-4


def test_trace_identity_holds_under_the_adaptive_method():
    """Every point of a low-road 3-DOF grid, including cars that come to rest on the v_eps floor.

    Directions that RK4 resolves keep their Gram-Schmidt logs; stiff ones use the continuous-QR
    trapezoid (second order), while trace_mean uses RK4's stage weights: the gap is that
    quadrature difference, O(h^2), so it must shrink about 4x when the setting is halved."""
    grid = Grid(nvy=7, nw=5)
    res = compute(dof=3, road="low", grid=grid, t_end=100.0)
    assert res.n_failed == 0 and res["came_to_rest"].sum() >= 5
    gap = np.abs(res["lsum"] - res["trace_mean"]) / np.abs(res["trace_mean"])
    assert gap.max() <= 1e-4
    half = compute(dof=3, road="low", grid=grid, t_end=100.0, dt=0.005, method=RK4_RHO.refined(2))
    gap2 = np.abs(half["lsum"] - half["trace_mean"]) / np.abs(half["trace_mean"])
    sel = gap > 1e-7
    assert sel.sum() >= 5 and np.median(gap[sel] / gap2[sel]) >= 3.0


def test_spinning_car_runs_to_completion_and_converges():
    """5-DOF, a large initial yaw rate: the car spins round and ends up travelling backwards."""
    coarse, fine, summary = converge(dof=5, road="high", points=np.array([[6.0, 1.0]]), t_end=30.0, method=RK4_RHO)
    assert coarse.n_failed == 0 and fine.n_failed == 0
    assert coarse["vx_sign_changes"][0] >= 1 and coarse["final_state"][0, 2] < 0
    assert np.all(np.isfinite(coarse["spectrum"]))
    assert abs(coarse["d_lle"][0]) <= 1e-3 and coarse["d_lsum_rel"][0] <= 1e-3
    assert summary["share_converged"] == 1.0
    assert coarse["rk4_steps"][0] > 3000 and coarse["min_step"][0] < 0.01  # it did sub-step


def test_sub_steps_land_on_the_kinks_of_the_slip_ratio():
    """5-DOF low road, a car that spins round through vx = 0 (paper grid point (-8.5, 0.44)): its
    wheels cross the kinks of eq. (5)'s max(|w Re|, |v|, v_eps) with kappa ~ 1-2, where J jumps
    by ~kappa * rho. RK4 across them (kink_bisections = 0) is first order there, and lambda_1(T)
    moves by > 2e-3 1/s between the setting and the 4x finer one (4.6e-3 measured; 0.12 without
    the low-speed floor too); landing the sub-steps on the kinks (the default) brings that below
    1e-3 and the sum below 1e-4, for ~1 % more trial steps."""
    pt = np.array([[-8.5, 0.44]])
    old = dataclasses.replace(RK4_RHO, kink_bisections=0)
    across, _, _ = converge(dof=5, road="low", points=pt, t_end=20.0, method=old)
    landed, _, _ = converge(dof=5, road="low", points=pt, t_end=20.0, method=RK4_RHO)
    assert across["kink_landings"][0] == 0 and abs(across["d_lle"][0]) > 2e-3
    assert landed["kink_landings"][0] >= 1
    assert abs(landed["d_lle"][0]) <= 1e-3 and landed["d_lsum_rel"][0] <= 1e-4
    # the extra trial steps (kink_bisections per landing) are a negligible share of the work
    assert landed["kink_landings"][0] * RK4_RHO.kink_bisections <= 0.02 * landed["rk4_steps"][0]


def test_paper_procedure_is_flagged_unconverged_for_5dof():
    """--method rk4 --dt 0.01 --v-eps 0 on 5-DOF: converge flags the points that are not converged."""
    pts = np.array([[6.0, 1.0], [-8.0, -0.9], [0.5, 0.05]])
    coarse, _, summary = converge(dof=5, road="high", points=pts, t_end=20.0, method="rk4", v_eps=0.0)
    assert summary["share_converged"] < 1.0
    assert not coarse["converged"].all()


@pytest.mark.parametrize("method", ["rk4", "rk4-rho"])
def test_default_method_costs_nothing_extra_in_normal_driving(method):
    """At 30 m/s the 3-DOF model is not stiff: rk4-rho takes exactly the fixed steps."""
    r = compute(dof=3, points=np.array([[0.5, 0.05]]), t_end=10.0, method=method)
    assert r["rk4_steps"][0] == 1000


def test_low_speed_floor_makes_a_spinning_3dof_car_converge():
    """3-DOF low road, paper grid point (-3.25, -0.6): the car spins through vx = 0 three times
    (where eq. 7's sgn(vx) makes f jump) with tyres saturated, so the spectral bound alone lets it
    take whole output steps there and lambda_1(T) moves by ~4e-3 1/s between the setting and the 4x
    finer one; with the low-speed floor (rho >= rho_slow while |vx| < v_slow) by <= 1e-3."""
    pt = np.array([[-3.25, -0.6]])
    no_floor = dataclasses.replace(RK4_RHO, v_slow=0.0)
    bare, _, _ = converge(dof=3, road="low", points=pt, method=no_floor)
    floored, _, _ = converge(dof=3, road="low", points=pt)
    assert bare["vx_sign_changes"][0] >= 2 and bare["status"][0] == 0
    assert abs(bare["d_lle"][0]) > 2e-3
    assert abs(floored["d_lle"][0]) <= 1e-3 and floored["d_lsum_rel"][0] <= 1e-4
