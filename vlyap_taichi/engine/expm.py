"""Matrix exponentials of small lane matrices by scaling and squaring (Higham, SIAM J. Matrix
Anal. Appl. 26, 2005; Moler & Van Loan, SIAM Rev. 45, 2003), for exponential integrators.

Lane layout as in :mod:`.lanes`: an n x n matrix per lane is (n*n, W), row r*n + c. Each lane is
scaled by its own power of two, 2^-s with s the least integer such that ||A||_1 / 2^s <= THETA,
the scaled exponential is the degree-12 Taylor polynomial (Paterson & Stockmeyer, SIAM J. Comput.
2, 1973: five matrix products) and is squared s times (a dynamic loop to the lanes' largest s;
each lane squares only its own s times, so lanes give what one point gives alone).

With a vector b (n, W) the exponential is that of the augmented matrix [[A, b], [0, 0]], whose
last column is phi1(A) b = A^-1 (e^A - I) b (Hochbruck & Ostermann, Acta Numer. 19, 2010, sec. 2):
one exponential gives e^A and phi1(A) b, kept in affine form (the zero last row is never stored).
"""

import math
from collections.abc import Callable
from typing import Any

import taichi as ti

from .lanes import lane_sum, select_rows, tangent_product

#: the scaled matrix has ||A / 2^s||_1 <= THETA: the Taylor remainder is below 2e-14 there
THETA = 0.5
#: degree of the Taylor polynomial of the scaled exponential (blocks of four powers)
DEGREE = 12
#: 1 / k!, k = 0..DEGREE
INV_FACT = tuple(1.0 / math.factorial(k) for k in range(DEGREE + 1))
LN2 = math.log(2.0)


@ti.func
def matvec(A: ti.template(), v: ti.template()):
    """A v per lane: (n*n, W) x (n, W) -> (n, W)."""
    n = ti.static(v.n)
    return ti.Matrix.rows(
        [lane_sum([A[r * n + c, :] * v[c, :] for c in ti.static(range(n))]) for r in ti.static(range(n))]
    )


def make_expm(n: int, W: int, with_vector: bool) -> Callable[..., Any]:
    """The lane ``ti.func`` ``expm(A (n*n, W), b (n, W)) -> (E = e^A (n*n, W), v = phi1(A) b
    (n, W))``; with ``with_vector`` False, b is ignored and v is zero."""
    nn = n * n
    eye = [1.0 if r == c else 0.0 for r in range(n) for c in range(n)]

    @ti.func
    def one_norm(A: ti.template()):
        """max_c sum_r |A_rc| per lane (W,): the matrix 1-norm."""
        best = lane_sum([ti.abs(A[r * n, :]) for r in ti.static(range(n))])
        for c in ti.static(range(1, n)):
            col = lane_sum([ti.abs(A[r * n + c, :]) for r in ti.static(range(n))])
            best = ti.select(col > best, col, best)
        return best

    @ti.func
    def block(B: ti.template(), B2: ti.template(), B3: ti.template(), c: ti.template()):
        """c[0] I + c[1] B + c[2] B^2 + c[3] B^3 (one Paterson-Stockmeyer block of the Taylor series,
        c[i] = 1 / (k + i)! for the block of B^k)."""
        return ti.Matrix.rows(
            [c[0] * eye[r] + c[1] * B[r, :] + c[2] * B2[r, :] + c[3] * B3[r, :] for r in ti.static(range(nn))]
        )

    @ti.func
    def taylor(B: ti.template()):
        """sum_{k <= 12} B^k / k! per lane by Paterson-Stockmeyer, P2 + B^4 / 12! then twice
        P_j + B^4 (...) in a dynamic loop (one product in the compiled body)."""
        B2 = tangent_product(B, B)
        B3 = tangent_product(B2, B)
        B4 = tangent_product(B2, B2)
        acc = block(B, B2, B3, [INV_FACT[8 + i] for i in ti.static(range(4))]) + INV_FACT[12] * B4
        for it in range(2):  # blocks P1 (it 0) and P0 (it 1)
            c = [ti.select(it == 0, INV_FACT[4 + i], INV_FACT[i]) for i in ti.static(range(4))]
            acc = block(B, B2, B3, c) + tangent_product(B4, acc)
        return acc

    @ti.func
    def phi1_taylor(B: ti.template(), b: ti.template()):
        """sum_{k <= 12} B^(k-1) b / k! per lane by Horner (a dynamic loop): the last column of the
        augmented Taylor polynomial."""
        v = INV_FACT[DEGREE] * b
        ck = INV_FACT[DEGREE]
        for it in range(DEGREE - 1):  # k = DEGREE - 1 - it down to 1
            ck *= DEGREE - it  # 1 / k!
            v = matvec(B, v) + ck * b
        return v

    @ti.func
    def expm(A: ti.template(), b: ti.template()):
        """e^A and phi1(A) b per lane by scaling and squaring (Higham 2005)."""
        nrm = one_norm(A)
        s = ti.max(ti.ceil(ti.log(ti.max(nrm, THETA) / THETA) / LN2), 0.0)
        scale = ti.pow(2.0, -s)
        B = ti.Matrix.rows([A[r, :] * scale for r in ti.static(range(nn))])
        E = taylor(B)
        v = ti.Matrix.zero(ti.f64, n, W)
        if ti.static(with_vector):
            v = phi1_taylor(B, ti.Matrix.rows([b[r, :] * scale for r in ti.static(range(n))]))
        si = ti.cast(s, ti.i32)
        smax = si[0]
        for lane in ti.static(range(1, W)):
            smax = ti.max(smax, si[lane])
        for k in range(smax):
            due = k < si
            if ti.static(with_vector):
                v = select_rows(due, matvec(E, v) + v, v)  # [[E, v], [0, 1]]^2 = [[E^2, E v + v], [0, 1]]
            E = select_rows(due, tangent_product(E, E), E)
        return E, v

    return expm
