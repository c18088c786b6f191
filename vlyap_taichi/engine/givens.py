"""A frame step in the frame's own coordinates, factored by Givens rotations, for exponential
tangent steps whose contractions lie far below the rounding of the leading directions.

Forming e^{hJ} Q and orthonormalising by Gram-Schmidt loses a column whose norm is below about
1e-16 times the leading one (h lambda < -36 between them): its residual is rounding, neither
orthogonal to the others nor of the right length. Here the step is e^{hJ} Q = Q e^{hB} with
B = Q^T J Q; e^{hB} = G R by Givens rotations (Golub & Van Loan, Matrix Computations, 4th ed.,
sec. 5.2.5), which combine entries with weights c, s instead of subtracting projections, so a
tiny diagonal entry of R keeps its relative accuracy; the last one is taken from the determinant,
|det e^{hB}| = e^{h tr J}, exactly. The step returns (Q G) diag(R): orthonormal columns scaled by
the diagonal of R, which the engine's Gram-Schmidt then separates into the same frame and
norms (its projections remove only rounding there: the columns are orthogonal already).
"""

from collections.abc import Callable
from typing import Any

import taichi as ti

from .lanes import fold, tangent_product

#: the smallest diagonal entry of R kept: the square of a smaller one underflows in the engine's Gram-Schmidt
#: (a zero norm fails the point); one step contracts that far only where h lambda < -345
R_FLOOR = 1e-150


def make_frame_step(n: int, W: int) -> Callable[..., Any]:
    """The lane ``ti.func`` ``frame_step(Q (n*n, W), M (n*n, W), htr (W,)) -> Q1 (n*n, W)``: Q G diag(R)
    for M = e^{hB} = G R and ``htr`` = h tr J (ln |det M|)."""

    @ti.func
    def transpose_product(Q: ti.template(), K: ti.template()):
        """Q^T K per lane: (n*n, W) x (n*n, W) -> (n*n, W)."""
        return ti.Matrix.rows(
            [
                fold([Q[r * n + a, :] * K[r * n + b, :] for r in ti.static(range(n))])
                for a in ti.static(range(n))
                for b in ti.static(range(n))
            ]
        )

    @ti.func
    def frame_coordinates(JJ: ti.template(), Q: ti.template()):
        """B = Q^T J Q [1/s] per lane: the Jacobian in the frame's orthonormal coordinates."""
        K = tangent_product(JJ, Q)
        return transpose_product(Q, K)

    @ti.func
    def frame_step(Q: ti.template(), M: ti.template(), htr: ti.template()):
        """Q G diag(R) with M = G R (Givens, column by column, rows below the diagonal zeroed
        bottom-up) and R_nn = e^{htr} / prod_{j<n} |R_jj|."""
        R = [M[k, :] for k in ti.static(range(n * n))]
        Y = [Q[k, :] for k in ti.static(range(n * n))]
        for j in ti.static(range(n - 1)):
            for i in ti.static(range(n - 1, j, -1)):
                a, b = R[(i - 1) * n + j], R[i * n + j]  # rotate rows i - 1 and i to zero R[i, j]
                r = ti.sqrt(a * a + b * b)
                c = ti.select(r > 0.0, a / ti.select(r > 0.0, r, 1.0), 1.0)
                s = ti.select(r > 0.0, b / ti.select(r > 0.0, r, 1.0), 0.0)
                for k in ti.static(range(j, n)):
                    u, v = R[(i - 1) * n + k], R[i * n + k]
                    R[(i - 1) * n + k] = c * u + s * v
                    R[i * n + k] = c * v - s * u
                for row in ti.static(range(n)):  # Y G^T on columns i - 1, i
                    u, v = Y[row * n + i - 1], Y[row * n + i]
                    Y[row * n + i - 1] = c * u + s * v
                    Y[row * n + i] = c * v - s * u
        logs = fold([ti.log(ti.max(ti.abs(R[j * n + j]), R_FLOOR)) for j in ti.static(range(n - 1))])
        last = ti.max(ti.exp(htr - logs), R_FLOOR)
        last = ti.select(R[n * n - 1] < 0.0, -last, last)  # the sign of det M
        for j in ti.static(range(n)):
            d = last
            if ti.static(j < n - 1):
                d = ti.max(ti.abs(R[j * n + j]), R_FLOOR)
            for row in ti.static(range(n)):
                Y[row * n + j] = Y[row * n + j] * d
        return ti.Matrix.rows(Y)

    return frame_coordinates, frame_step
