"""Linear test systems x' = A x, whose Lyapunov exponents are the real parts of eig(A)."""

from functools import cache

import taichi as ti

from .base import Model


@cache
def linear_model(n: int) -> Model:
    """The model x' = A x in dimension n; p is A flattened row-major (n*n values)."""

    @ti.func
    def rhs_linear(x: ti.template(), p: ti.template()):
        """f = A x and J = A, with A = p reshaped (n, n)."""
        J = ti.Matrix.zero(ti.f64, n, n)
        for i in ti.static(range(n)):
            for j in ti.static(range(n)):
                J[i, j] = p[i * n + j]
        return J @ x, J

    return Model(
        name=f"linear{n}",
        n=n,
        n_params=n * n,
        state_names=tuple(f"x{i}" for i in range(n)),
        state_units=("-",) * n,
        rhs_jac=rhs_linear,
        description=f"linear system x' = A x in dimension {n}",
    )
