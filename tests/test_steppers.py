"""The stepper contract: a method added from outside the package (one class, one register call)
runs in the engine's lanes and gives the Lorenz spectrum; every stepper's record is complete."""

import dataclasses

import numpy as np
import pytest
import taichi as ti

from vlyap_taichi.engine.lanes import axpy_rows, lane_sum, tangent_product
from vlyap_taichi.lyapunov import LyapunovRun, lyapunov_spectrum
from vlyap_taichi.models import LORENZ, linear_model
from vlyap_taichi.steppers import STEPPERS, Stepper, register

LORENZ_SPECTRUM = np.array([0.9056, 0.0, -14.5723])
LORENZ_P = np.array([10.0, 28.0, 8.0 / 3.0])


@dataclasses.dataclass(frozen=True)
class Midpoint(Stepper):
    """Explicit midpoint rule (second order) for the state and the frame, at the fixed step dt."""

    name = "midpoint-test"
    description = "explicit midpoint rule at the fixed step dt (test stepper)"

    def build(self, model, W, frame, kinks):
        n, rhs = model.n, model.rhs_jac_lanes

        @ti.func
        def midpoint_step(X: ti.template(), Q: ti.template(), P: ti.template(), h: ti.template(),
                          C: ti.template(), aux: ti.template()):  # fmt: skip
            """x1 = x + h f(x + h/2 f(x)); Q likewise with J; tr J at the midpoint."""
            F, JJ = rhs(X, P)
            F2, J2 = rhs(axpy_rows(X, 0.5 * h, F), P)
            Q1 = Q
            if ti.static(frame):
                Q1 = axpy_rows(Q, h, tangent_product(J2, axpy_rows(Q, 0.5 * h, tangent_product(JJ, Q))))
            tr = lane_sum([J2[r * n + r, :] for r in ti.static(range(n))])
            return axpy_rows(X, h, F2), Q1, h * tr, h, ti.Matrix.zero(ti.f64, n, W), ti.Vector.zero(ti.i32, W)

        return midpoint_step


@pytest.fixture(scope="module")
def midpoint():
    stepper = register(Midpoint())
    yield stepper
    STEPPERS.pop(stepper.name)


def test_a_stepper_registered_from_outside_gives_the_lorenz_spectrum(midpoint):
    """By name through the registry, in lanes (W > 1): exponents over [50, 1050] within 0.03 of the
    reference spectrum, and their sum equals -(sigma + 1 + beta) to 1e-3 (the map's O(h^2) offset is
    6e-4 at h = 1 ms)."""
    x0 = np.array([[1.0, 1.0, 1.0], [-3.0, 2.0, 20.0], [5.0, -5.0, 30.0], [0.1, 0.2, 0.3], [2.0, 1.0, 9.0]])
    t0, t1 = 50.0, 1050.0
    run, snap, snaps = lyapunov_spectrum(
        LORENZ, x0, LORENZ_P, t_end=t1, dt=0.001, integrator="midpoint-test", snapshot_times=[t0], chunk_steps=100_000
    )
    assert run.integrator is midpoint and run.W > 1
    assert np.all(snap.status == 0)
    spec = (snap.spectrum * t1 - snaps[t0].spectrum * t0) / (t1 - t0)
    assert np.max(np.abs(spec - LORENZ_SPECTRUM)) <= 0.03, spec
    assert np.max(np.abs(snap.spectrum.sum(axis=1) + (10 + 1 + 8 / 3))) <= 1e-3


def test_the_registered_stepper_is_second_order(midpoint):
    """On x' = A x the midpoint map is I + hA + (hA)^2/2: its exponents are ln|eig| / h, which
    differ from eig(A) by O(h^2): the error falls 4x when h is halved."""
    A = np.array([[-0.5, 1.0], [0.0, -2.0]])
    errs = []
    for h in (0.02, 0.01):
        _, snap, _ = lyapunov_spectrum(
            linear_model(2), np.ones((1, 2)), A.ravel(), t_end=20.0, dt=h, integrator=midpoint
        )
        M = np.eye(2) + h * A + (h * A) @ (h * A) / 2
        exact_map = np.sort(np.log(np.abs(np.linalg.eigvals(M))) / h)[::-1]
        # the finite-time estimate of the map's exponents (the frame's alignment costs O(1/T))
        assert np.max(np.abs(snap.spectrum[0] - exact_map)) <= 0.1 / 20.0
        errs.append(np.max(np.abs(exact_map - np.array([-0.5, -2.0]))))
    assert 3.5 <= errs[0] / errs[1] <= 4.5


@pytest.mark.parametrize("name", ["rk4", "rk4-rho", "exp-midpoint"])
def test_every_field_is_in_the_record_and_changes_it(name):
    """The record (result metadata, sweep fingerprint) names every parameter of the stepper, and
    changing any one changes the record."""
    stepper = STEPPERS[name]
    rec = stepper.record()
    assert rec["name"] == name and rec["description"]
    for f in dataclasses.fields(stepper):
        assert f.name in rec, f.name
        value = getattr(stepper, f.name)
        if value is None:  # an optional override (exp-midpoint's error_weights): any value
            new = (1.0,)
        else:
            new = value * 2 if value else type(value)(1)
        other = dataclasses.replace(stepper, **{f.name: new})
        assert other.record() != rec, f.name


def test_sum_only_runs_the_state_alone():
    """With the tangent frame off the state follows the same trajectory and tr J the same
    integral (equal to the full run's trace mean), and no spectrum is reported."""
    x0 = np.array([[1.0, 1.0, 1.0], [-3.0, 2.0, 20.0]])
    full = LyapunovRun(LORENZ, x0, LORENZ_P, dt=0.01)
    bare = LyapunovRun(LORENZ, x0, LORENZ_P, dt=0.01, tangent=False)
    for r in (full, bare):
        r.advance(500)
    a, b = full.snapshot(), bare.snapshot()
    assert np.array_equal(full.state(), bare.state())
    assert np.array_equal(a.trace_mean, b.trace_mean)
    assert np.all(np.isnan(b.spectrum))
