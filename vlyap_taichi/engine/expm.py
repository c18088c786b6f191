"""Matrix exponentials of small lane matrices by scaling and squaring (Higham, SIAM J. Matrix
Anal. Appl. 26, 2005; Moler & Van Loan, SIAM Rev. 45, 2003), for exponential integrators.

Lane layout as in :mod:`.lanes`: an n x n matrix per lane is (n*n, W), row r*n + c. Each lane is
scaled by its own power of two, 2^-s with s the least integer such that alpha / 2^s <= theta,
alpha = max(||A^3||_1^(1/3), ||A^4||_1^(1/4)) (Al-Mohy & Higham, SIAM J. Matrix Anal. Appl. 31,
2009, Thm. 4.2: the Taylor remainder of degree 12 is bounded by that of the scalar series at
alpha, so sum_{k > 12} theta^k / k! bounds it; alpha <= ||A||_1 and, for the non-normal Jacobians
of the vehicle models, often several times smaller, which saves squarings). The powers A^2..A^4
are formed unscaled and scaled afterwards (by 2^-ks, exactly), so the estimate costs no product.
The scaled exponential is the degree-12 Taylor polynomial (Paterson & Stockmeyer, SIAM J.
Comput. 2, 1973: five matrix products) and is squared s times (a dynamic loop to the lanes'
largest s; each lane squares only its own s times, so lanes give what one point gives alone).

With a vector b (n, W) the exponential is that of the augmented matrix [[A, b], [0, 0]], whose
last column is phi1(A) b = A^-1 (e^A - I) b (Hochbruck & Ostermann, Acta Numer. 19, 2010, sec. 2):
one exponential gives e^A and phi1(A) b, kept in affine form (the zero last row is never stored);
the scaled phi1 is evaluated on the same powers (b, Bb, B^2 b, B^3 b and two products with B^4).
"""

import math
from collections.abc import Callable
from typing import Any

import taichi as ti

from .lanes import OWN_BLOCK, const_matrix, const_vector, fold, select_rows, tangent_product

#: the default bound on alpha / 2^s: there the degree-12 Taylor remainder is below 2e-14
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
    return ti.Matrix.rows([fold([A[r * n + c, :] * v[c, :] for c in ti.static(range(n))]) for r in ti.static(range(n))])


def taylor_remainder(theta: float) -> float:
    """sum_{k > DEGREE} theta^k / k!: the bound on the relative truncation error of the scaled
    exponential (before squaring) where alpha / 2^s <= theta."""
    return sum(theta**k / math.factorial(k) for k in range(DEGREE + 1, DEGREE + 40))


def make_one_norm(n: int) -> Callable[..., Any]:
    """The lane ``ti.func`` ``one_norm(A (n*n, W)) -> (W,)``: max_c sum_r |A_rc| per lane."""

    @ti.func
    def one_norm(A: ti.template()):
        """max_c sum_r |A_rc| per lane (W,): the matrix 1-norm."""
        best = fold([ti.abs(A[r * n, :]) for r in ti.static(range(n))])
        for c in ti.static(range(1, n)):
            col = fold([ti.abs(A[r * n + c, :]) for r in ti.static(range(n))])
            best = ti.select(col > best, col, best)
        return best

    return one_norm


def make_expm(n: int, W: int, with_vector: bool) -> Callable[..., Any]:
    """The lane ``ti.func`` ``expm(A (n*n, W), b (n, W), theta) -> (E = e^A (n*n, W), v = phi1(A) b
    (n, W))`` with scaling bound ``theta`` (a scalar, run time); with ``with_vector`` False, b is
    ignored and v is zero."""
    nn = n * n
    eye = [1.0 if r == c else 0.0 for r in range(n) for c in range(n)]
    one_norm = make_one_norm(n)

    @ti.func
    def block(B: ti.template(), B2: ti.template(), B3: ti.template(), c: ti.template()):
        """c[0] I + c[1] B + c[2] B^2 + c[3] B^3 (one Paterson-Stockmeyer block of the Taylor series,
        c[i] = 1 / (k + i)! for the block of B^k)."""
        return ti.Matrix.rows(
            [c[0] * eye[r] + c[1] * B[r, :] + c[2] * B2[r, :] + c[3] * B3[r, :] for r in ti.static(range(nn))]
        )

    @ti.func
    def taylor(B: ti.template(), B2: ti.template(), B3: ti.template(), B4: ti.template()):
        """sum_{k <= 12} B^k / k! per lane from B..B^4 by Paterson-Stockmeyer, P2 + B^4 / 12! then
        twice P_j + B^4 (...) in a dynamic loop (one product in the compiled body)."""
        acc = block(B, B2, B3, [INV_FACT[8 + i] for i in ti.static(range(4))]) + INV_FACT[12] * B4
        for it in range(2):  # blocks P1 (it 0) and P0 (it 1)
            c = [ti.select(it == 0, INV_FACT[4 + i], INV_FACT[i]) for i in ti.static(range(4))]
            acc = block(B, B2, B3, c) + tangent_product(B4, acc)
        return acc

    @ti.func
    def phi1_taylor(B: ti.template(), B2: ti.template(), B3: ti.template(), B4: ti.template(), b: ti.template()):
        """sum_{k <= 12} B^(k-1) b / k! per lane: the last column of the augmented Taylor
        polynomial, sum_i B^(4i) sum_l B^l b / (4i + l + 1)! with Horner in B^4 (five products
        with a vector)."""
        u = [b, matvec(B, b), matvec(B2, b), matvec(B3, b)]
        v = fold([INV_FACT[9 + j] * u[j] for j in ti.static(range(4))])
        for i in ti.static(range(1, -1, -1)):
            v = matvec(B4, v) + fold([INV_FACT[4 * i + j + 1] * u[j] for j in ti.static(range(4))])
        return v

    @ti.func
    def scaled(c: ti.template(), A: ti.template()):
        """c A row by row, c one value per lane."""
        return ti.Matrix.rows([c * A[r, :] for r in ti.static(range(A.n))])

    @ti.func
    def expm(A: ti.template(), b: ti.template(), theta: ti.template()):
        """e^A and phi1(A) b per lane by scaling and squaring (Higham 2005), s from
        alpha = max(||A^3||^(1/3), ||A^4||^(1/4)) (Al-Mohy & Higham 2009)."""
        # A and b once as variables (a matrix expression passed in is otherwise formed again at
        # each use), then each product and series in a block of its own (OWN_BLOCK: compile time)
        Am = A
        bm = b
        Z = const_matrix(0.0, nn, W)
        A2, A3, A4, B, B2, B3, B4, E = Z, Z, Z, Z, Z, Z, Z, Z
        s = const_vector(0.0, W)
        scale = const_vector(0.0, W)
        if OWN_BLOCK:
            A2 = tangent_product(Am, Am)
        if OWN_BLOCK:
            A3 = tangent_product(A2, Am)
        if OWN_BLOCK:
            A4 = tangent_product(A2, A2)
        if OWN_BLOCK:
            la = ti.max(ti.log(ti.max(one_norm(A3), 1e-300)) / 3.0, ti.log(ti.max(one_norm(A4), 1e-300)) / 4.0)
            s = ti.max(ti.ceil((la - ti.log(theta)) / LN2), 0.0)
            scale = ti.pow(2.0, -s)
        if OWN_BLOCK:
            scale2 = scale * scale
            B = scaled(scale, Am)
            B2 = scaled(scale2, A2)
        if OWN_BLOCK:
            scale2 = scale * scale
            B3 = scaled(scale2 * scale, A3)
            B4 = scaled(scale2 * scale2, A4)
        if OWN_BLOCK:
            E = taylor(B, B2, B3, B4)
        v = const_matrix(0.0, n, W)
        if ti.static(with_vector):
            if OWN_BLOCK:
                v = phi1_taylor(B, B2, B3, B4, scaled(scale, bm))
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


def make_expm_compact(n: int, W: int) -> Callable[..., Any]:
    """The lane ``ti.func`` ``expm_compact(A (n*n, W)) -> e^A (n*n, W)``: the degree-12 Taylor
    polynomial of A / 2^s by Horner's rule, squared s times, s the least with ||A||_1 / 2^s <=
    :data:`THETA` (relative truncation error below 2e-14 before squaring). One product in each of
    two dynamic loops and no libm call: small compiled code, for exponentials formed rarely (the
    frame at rest) where :func:`make_expm`'s fewer products do not pay for its size."""
    nn = n * n
    eye = [1.0 if r == c else 0.0 for r in range(n) for c in range(n)]
    one_norm = make_one_norm(n)

    @ti.func
    def expm_compact(A: ti.template()):
        """e^A per lane by scaling (||A||_1 halved to THETA) and squaring, Taylor-Horner inside."""
        norm = one_norm(A)
        s = const_vector(0, W, ti.i32)
        scale = const_vector(1.0, W)
        # (comparisons give 1-bit lanes: cast before summing them)
        big = ti.cast(norm * scale > THETA, ti.i32)
        more = ti.cast(big.sum() > 0, ti.i32)
        while more:  # halve each lane's scale until within THETA (any finite norm: < 1100 times)
            scale = ti.select(big, 0.5 * scale, scale)
            s += big
            big = ti.cast(norm * scale > THETA, ti.i32)
            more = ti.cast((big.sum() > 0) & (s.max() < 1100), ti.i32)
        B = ti.Matrix.rows([scale * A[r, :] for r in ti.static(range(nn))])
        E = ti.Matrix([[eye[r] for _ in ti.static(range(W))] for r in ti.static(range(nn))], ti.f64)
        for k in range(DEGREE):  # E = I + B E / (DEGREE - k): Horner from the highest term
            c = 1.0 / (DEGREE - k)
            BE = tangent_product(B, E)
            E = ti.Matrix.rows([eye[r] + c * BE[r, :] for r in ti.static(range(nn))])
        smax = s.max()
        for k in range(smax):
            EE = tangent_product(E, E)
            E = select_rows(k < s, EE, E)
        return E

    return expm_compact
