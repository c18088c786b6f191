"""The Lorenz (1963) system, a test model with a known spectrum (0.9056, 0, -14.5723)."""

import taichi as ti

from .base import Model

vec3 = ti.types.vector(3, ti.f64)


@ti.func
def rhs_lorenz(x: ti.template(), p: ti.template()):
    """f and J of x' = s(y - x), y' = x(r - z) - y, z' = xy - b z; p = [sigma, rho, beta]."""
    s, r, b = p[0], p[1], p[2]
    f = vec3(s * (x[1] - x[0]), x[0] * (r - x[2]) - x[1], x[0] * x[1] - b * x[2])
    J = ti.Matrix([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]], ti.f64)
    return f, J


MODEL = Model(
    name="lorenz",
    n=3,
    n_params=3,
    state_names=("x", "y", "z"),
    state_units=("-", "-", "-"),
    rhs_jac=rhs_lorenz,
    description="Lorenz (1963) system",
    reference="Lorenz, J. Atmos. Sci. 20 (1963) 130; spectrum from Sprott, Chaos and Time-Series Analysis (2003)",
)
