"""Lane primitives: W points per thread as the columns of every local matrix.

Layout: states (n, W), tangent frames (n*n, W) (row r*n + c holds Q[r, c] of every lane),
parameters (n_params, W), Jacobians (n*n, W). Each operation is one instruction over the W lanes
(LLVM's SLP vectoriser packs them into vector registers) and the W independent dependency chains
hide the latency of divisions and polynomials. W = 1 is the one-point kernel.
"""

import functools
import operator
import warnings
from typing import Any

import taichi as ti

#: points per thread, per state dimension, by the doubles in one vector register of the CPU
#: (:func:`vector_doubles`; measured in benchmarks/README.md): 8 with AVX-512; with AVX2 too, two
#: registers per quantity, for the 2- and 3-DOF models (paper grid, two threads: 2-DOF fixed RK4
#: 1.43x faster than 4 lanes, 3-DOF fixed 1.0-1.02x and its `rk4-rho` 1.07x), 4 for the 5-DOF
#: model (8: 1.38x slower). Other widths: :data:`LANES`, at most one register.
LANES_BY_WIDTH = {8: {2: 8, 3: 8, 5: 4}, 4: {2: 8, 3: 8, 5: 4}}
LANES = LANES_BY_WIDTH[8]
DEFAULT_LANES = 4


@functools.cache
def vector_doubles() -> int:
    """float64 values in one vector register of this CPU: 8 with AVX-512, 4 with AVX/AVX2, else 2.

    Taichi's LLVM backend compiles for the host CPU, so its SLP vectoriser packs a lane vector into
    registers of this width; W above it splits every quantity over several registers.
    Read from NumPy's runtime CPU-feature table (what ``numpy.show_runtime`` prints)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # pragma: no cover - NumPy without the table
        return 4
    if feats.get("AVX512F"):
        return 8
    if feats.get("AVX"):
        return 4
    return 2


def lanes_for(n: int) -> int:
    """Points per thread for a model of dimension n on this CPU (:data:`LANES_BY_WIDTH`)."""
    vd = vector_doubles()
    if vd in LANES_BY_WIDTH:
        return LANES_BY_WIDTH[vd].get(n, min(DEFAULT_LANES, vd))
    return min(LANES.get(n, DEFAULT_LANES), vd)


#: ``if OWN_BLOCK:`` puts a piece of a lane function into a block of its own (a constant branch
#: that LLVM folds away). Taichi 1.7's IR passes (AST lowering, scalarisation, constant folding)
#: rewrite a statement by walking its whole enclosing block, nested blocks included, so a kernel
#: whose big pieces share one block compiles in time quadratic in its size; each piece in a block
#: of its own, beside the others rather than inside them, keeps those walks short (the 5-DOF
#: ``exp-midpoint`` kernel: 217 s -> 18 s cold, the same numbers; benchmarks/README.md). The
#: values a piece leaves are declared before its block.
OWN_BLOCK = 1

# fold is called from ti.funcs on purpose (a plain Python function, evaluated at trace time)
for _name in ("fold", "const_matrix", "const_vector"):
    warnings.filterwarnings("ignore", message=f'.*Calling non-taichi function "{_name}"', category=SyntaxWarning)


def fold(terms: list[Any]) -> Any:
    """The sum of a list of lane expressions, left to right, as one expression: plain Python at
    trace time, so no Taichi variable is declared per partial sum (the order of :func:`lane_sum`,
    the same bits; a kernel's cold compile grows with its variable declarations)."""
    return functools.reduce(operator.add, terms)


@ti.func
def lane_sum(terms: ti.template()):
    """The sum of a static list of lane vectors, left to right."""
    acc = terms[0]
    for k in ti.static(range(1, len(terms))):
        acc = acc + terms[k]
    return acc


@ti.func
def stack(parts: ti.template()):
    """The lane vectors ``parts`` (k of (W,)) side by side as one (k W,): an elementwise function of
    it gives each part's bits, with the k parts' serial chains overlapping in one instruction window."""
    return ti.Vector([parts[k][i] for k in ti.static(range(len(parts))) for i in ti.static(range(parts[k].n))])


@ti.func
def part(v: ti.template(), k: ti.template(), W: ti.template()):
    """Lanes k W .. (k + 1) W - 1 of a stacked lane vector v: the k-th part given to :func:`stack`."""
    return ti.Vector([v[k * W + i] for i in ti.static(range(W))])


def const_matrix(value: float, rows: int, W: int, dtype: Any = ti.f64) -> Any:
    """A (rows, W) lane matrix of the constant ``value`` (float64 or int32): plain Python at trace
    time, so no cast per entry is left for the compiler to fold (``ti.Matrix.zero``, ``one`` and a
    ``dtype`` cast each entry, and each fold walks the enclosing block: :data:`OWN_BLOCK`)."""
    if dtype not in (ti.f64, ti.i32):
        raise TypeError(f"const_matrix: float64 or int32, not {dtype}")
    v = float(value) if dtype == ti.f64 else int(value)
    with warnings.catch_warnings():  # Taichi's advice against matrices of > 32 entries: these are lanes
        warnings.filterwarnings("ignore", message=".*entries are not suggested", category=UserWarning)
        return ti.Matrix([[v] * W for _ in range(rows)])


def const_vector(value: float, W: int, dtype: Any = ti.f64) -> Any:
    """The lane vector (W,) of the constant ``value`` (float64 or int32), as :func:`const_matrix`."""
    if dtype not in (ti.f64, ti.i32):
        raise TypeError(f"const_vector: float64 or int32, not {dtype}")
    return ti.Vector([float(value) if dtype == ti.f64 else int(value)] * W)


def rhs_in_own_block(rhs: Any, n: int, W: int) -> Any:
    """The lane ``ti.func`` ``(X, P) -> (f, J)`` of a model's ``rhs`` evaluated in a block of its
    own (:data:`OWN_BLOCK`): for steps whose kernel holds much more than the model."""

    @ti.func
    def rhs_own_block(X: ti.template(), P: ti.template()):
        """f (n, W) and J (n*n, W) of the model, in a block of their own."""
        F = const_matrix(0.0, n, W)
        JJ = const_matrix(0.0, n * n, W)
        if OWN_BLOCK:
            F, JJ = rhs(X, P)
        return F, JJ

    return rhs_own_block


@ti.func
def axpy_rows(Y: ti.template(), c: ti.template(), F: ti.template()):
    """Y + c F row by row, c a scalar or one value per lane."""
    return ti.Matrix.rows([Y[r, :] + c * F[r, :] for r in ti.static(range(Y.n))])


@ti.func
def select_rows(mask: ti.template(), A: ti.template(), B: ti.template()):
    """Row by row, A's lanes where mask is set, else B's (A, B (rows, W), mask (W,))."""
    return ti.Matrix.rows([ti.select(mask, A[r, :], B[r, :]) for r in ti.static(range(A.n))])


@ti.func
def tangent_product(JJ: ti.template(), Qs: ti.template()):
    """K = J Q lane by lane: (n*n, W) x (n*n, W) -> (n*n, W) (the variational equation, eq. 9)."""
    n = ti.static(round(JJ.n**0.5))
    return ti.Matrix.rows(
        [
            fold([JJ[a * n + c, :] * Qs[c * n + b, :] for c in ti.static(range(n))])
            for a in ti.static(range(n))
            for b in ti.static(range(n))
        ]
    )


@functools.cache
def tangent_product_for(n: int, zeros: tuple[tuple[int, int], ...] = ()) -> Any:
    """:func:`tangent_product` for an n-state model whose J is zero at the entries ``zeros`` at
    every state (:attr:`Model.jacobian_zeros`): their products are left out of each sum, which
    changes no value (a sum's other terms in the same order)."""
    if not zeros:
        return tangent_product
    kept = [[c for c in range(n) if (a, c) not in zeros] for a in range(n)]

    @ti.func
    def tangent_product_sparse(JJ: ti.template(), Qs: ti.template()):
        """K = J Q lane by lane with J's structural zeros left out (eq. 9)."""
        return ti.Matrix.rows(
            [
                fold([JJ[a * n + c, :] * Qs[c * n + b, :] for c in ti.static(kept[a])])
                for a in ti.static(range(n))
                for b in ti.static(range(n))
            ]
        )

    return tangent_product_sparse


@ti.func
def rayleigh_quotients(Q: ti.template(), K: ti.template()):
    """q_j^T k_j per lane (n, W) for a frame Q and K = J Q (both (n*n, W)): the frame's Rayleigh
    quotients q_j^T J q_j [1/s], the integrands of the continuous-QR exponents."""
    n = ti.static(round(Q.n**0.5))
    return ti.Matrix.rows(
        [fold([Q[r * n + j, :] * K[r * n + j, :] for r in ti.static(range(n))]) for j in ti.static(range(n))]
    )


@ti.func
def gram_schmidt(Q: ti.template()):
    """Modified Gram-Schmidt on the columns of each lane's frame Q (n*n, W): the orthonormal frame
    and the n norms per lane (n, W) (eq. 9's renormalisation)."""
    nn = ti.static(Q.n)
    n = ti.static(round(nn**0.5))
    R = [Q[i, :] for i in ti.static(range(nn))]
    norms = [Q[0, :] for _ in ti.static(range(n))]
    for j in ti.static(range(n)):
        nrm = ti.sqrt(lane_sum([R[r * n + j] * R[r * n + j] for r in ti.static(range(n))]))
        norms[j] = nrm
        inv = 1.0 / nrm
        for r in ti.static(range(n)):
            R[r * n + j] = R[r * n + j] * inv
        for k in ti.static(range(j + 1, n)):
            dot = lane_sum([R[r * n + j] * R[r * n + k] for r in ti.static(range(n))])
            for r in ti.static(range(n)):
                R[r * n + k] = R[r * n + k] - dot * R[r * n + j]
    return ti.Matrix.rows(R), ti.Matrix.rows(norms)


@ti.func
def gather_cols(a: ti.template(), pt: ti.template(), c0: ti.template(), k: ti.template()):
    """The lane matrix (k, W) of a[pt[lane], c0 + r], r < k, for a per-point array a (N, >= c0 + k)."""
    return ti.Matrix([[a[pt[lane], c0 + r] for lane in ti.static(range(pt.n))] for r in ti.static(range(k))])


@ti.func
def gather_col(a: ti.template(), pt: ti.template(), col: ti.template()):
    """The lane vector (W,) of a[pt[lane], col] for a per-point array a (N, > col)."""
    return ti.Vector([a[pt[lane], col] for lane in ti.static(range(pt.n))])


@ti.func
def gather_frame(Q: ti.template(), pt: ti.template(), n: ti.template()):
    """The lane matrix (n*n, W) of the tangent frames Q[pt[lane]] (N, n, n), row r*n + c = Q[., r, c]."""
    return ti.Matrix([[Q[pt[lane], r // n, r % n] for lane in ti.static(range(pt.n))] for r in ti.static(range(n * n))])


@ti.func
def gather_params(params: ti.template(), case: ti.template(), pt: ti.template(), P: ti.template()):
    """The lane matrix (P, W) of each lane's parameter row params[case[pt[lane]]]."""
    return ti.Matrix([[params[case[pt[lane]], k] for lane in ti.static(range(pt.n))] for k in ti.static(range(P))])
