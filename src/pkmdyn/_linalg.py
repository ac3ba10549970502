"""Dense linear algebra of the compiled kernels: LU with partial pivoting and its solve, and
the Gauss-Jordan inverse with its exact 1-norm condition number.

Every function works in place on the leading ``n x n`` block of arrays the caller owns and
allocates nothing, so it runs inside the per-sample kernels. Row interchanges are stored as in
LAPACK's ``getrf`` (0-based, as floats in the kernels' float workspaces): row ``k`` was swapped
with row ``piv[k]``, in order, so ``P A = L U`` with ``L`` unit lower triangular. The oracle is
LAPACK through scipy in tests/test_linalg.py.

The Newton matrices (loop closure, friction) are factored; the reduced reaction systems keep
their explicit inverse, which they apply to one sparse column per friction scalar. An LU with
LAPACK's condition estimate (Hager-Higham, ``dgecon``; implemented and matched to LAPACK to
round-off, then dropped) was measured in place of :func:`invert` on 2026-12-25: at n = 3, 6, 9,
15, 18 the factor plus estimate took 251, 627, 1035, 2269, 3235 ns against 68, 301, 455, 1607,
2589 ns for the inverse plus its exact norm (one process, 2e5 calls each). The estimate's four
to eleven triangular solves are chains of dependent multiply-adds, while Gauss-Jordan's row
updates are independent and vectorise. The factor alone (36, 136, 301, 948, 1438 ns) takes about
half the inverse's time, but it gives neither the condition nor the inverse's columns.
"""

from __future__ import annotations

import math

from ._jit import njit

__all__ = ["invert", "lu_factor", "lu_solve", "norm1"]


@njit(cache=True)
def norm1(A, n):
    """The 1-norm (largest column sum of absolute values) of A[:n, :n]."""
    best = 0.0
    for k in range(n):
        acc = 0.0
        for i in range(n):
            acc += abs(A[i, k])
        if acc > best or acc != acc:
            best = acc
    return best


@njit(cache=True, inline="always")
def _pivot(A, k, n):
    """The row at or below k with the largest |A[i, k]| (the first of equals), and that value."""
    p = k
    best = abs(A[k, k])
    for i in range(k + 1, n):
        if abs(A[i, k]) > best:
            best = abs(A[i, k])
            p = i
    return p, best


@njit(cache=True, inline="always")
def _swap_rows(A, k, p, n):
    for j in range(n):
        A[k, j], A[p, j] = A[p, j], A[k, j]


@njit(cache=True)
def lu_factor(A, piv, n):
    """A[:n, :n] <- its LU factors with partial pivoting (``P A = L U``, the unit diagonal of
    ``L`` not stored), row interchanges in ``piv`` (n,) as floats.

    Returns (sign of det A, smallest |pivot| relative to the largest |entry| of A); (0.0, 0.0)
    at an exactly zero pivot, where the factorisation stops and the factors are unusable.
    A NaN pivot is not caught here: the callers check their residuals or the condition."""
    big = 0.0
    for i in range(n):
        for j in range(n):
            big = max(big, abs(A[i, j]))
    sign = 1.0
    small = math.inf
    for k in range(n):
        p, _ = _pivot(A, k, n)
        piv[k] = p
        if p != k:
            sign = -sign
            _swap_rows(A, k, p, n)
        d = A[k, k]
        small = min(small, abs(d) / max(big, 1e-300))
        if d == 0.0:
            return 0.0, 0.0
        if d < 0:
            sign = -sign
        for i in range(k + 1, n):
            f = A[i, k] / d
            A[i, k] = f
            if f != 0.0:  # the kernels' systems are block-sparse: skip the empty rows
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return sign, small


@njit(cache=True)
def lu_solve(LU, piv, b, n):
    """b <- A^-1 b with the factors of :func:`lu_factor`."""
    for k in range(n):
        p = int(piv[k])
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= LU[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= LU[i, j] * b[j]
        b[i] = s / LU[i, i]


@njit(cache=True)
def invert(M, Minv, n, piv):
    """Minv[:n, :n] = M^-1 by Gauss-Jordan with row pivoting; returns the exact 1-norm
    condition number (inf when singular). ``piv`` (n,) is float scratch."""
    for i in range(n):
        for k in range(n):
            Minv[i, k] = M[i, k]
    norm_a = norm1(M, n)
    for col in range(n):
        best, bv = _pivot(Minv, col, n)
        piv[col] = best
        if bv == 0.0 or not math.isfinite(bv):
            return math.inf
        if best != col:
            _swap_rows(Minv, col, best, n)
        inv_p = 1.0 / Minv[col, col]
        Minv[col, col] = 1.0
        for i in range(n):
            Minv[col, i] *= inv_p
        for i in range(n):
            if i != col:
                fct = Minv[i, col]
                if fct != 0.0:
                    Minv[i, col] = 0.0
                    for k in range(n):
                        Minv[i, k] -= fct * Minv[col, k]
    for col in range(n - 1, -1, -1):
        pc = int(piv[col])
        if pc != col:
            for i in range(n):
                t = Minv[i, col]
                Minv[i, col] = Minv[i, pc]
                Minv[i, pc] = t
    return norm_a * norm1(Minv, n)
