"""Dense linear algebra of the compiled kernels: LU with partial pivoting, solves with A and
A^T, the 1-norm condition estimate, and the explicit inverse.

Every function works in place on the leading ``n x n`` block of arrays the caller owns and
allocates nothing, so it runs inside the per-sample kernels. Row interchanges are stored as in
LAPACK's ``getrf`` (0-based, as floats in the kernels' float workspaces): row ``k`` was swapped
with row ``piv[k]``, in order, so ``P A = L U`` with ``L`` unit lower triangular. The oracle is
LAPACK through scipy (``getrf``, ``getrs``, ``gecon``) in tests/test_linalg.py.

Which one a kernel uses: a system solved for a few right-hand sides, or for one per step of an
iteration, is factored (:func:`lu_factor`, n^3/3 multiply-adds) and guarded by
:func:`inv_norm1_estimate` (a few n^2 solves); one whose inverse is applied to many sparse
columns keeps :func:`invert` (n^3), whose exact 1-norm then comes with it.
"""

from __future__ import annotations

import math

from ._jit import njit

__all__ = ["inv_norm1_estimate", "invert", "lu_factor", "lu_solve", "lu_solve_t", "norm1"]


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
        p = k
        best = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > best:
                best = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            sign = -sign
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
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
    _tri(LU, b, n)


@njit(cache=True)
def lu_solve_t(LU, piv, b, n):
    """b <- A^-T b with the factors of :func:`lu_factor` (A^T = U^T L^T P)."""
    _tri_t(LU, b, n)
    for k in range(n - 1, -1, -1):
        p = int(piv[k])
        if p != k:
            b[k], b[p] = b[p], b[k]


@njit(cache=True)
def _tri(LU, b, n):
    """b <- (L U)^-1 b (no interchanges)."""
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
def _tri_t(LU, b, n):
    """b <- (L U)^-T b = L^-T U^-T b (no interchanges)."""
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= LU[j, i] * b[j]
        b[i] = s / LU[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= LU[j, i] * b[j]
        b[i] = s


@njit(cache=True)
def _asum(x, n):
    acc = 0.0
    for i in range(n):
        acc += abs(x[i])
    return acc


@njit(cache=True)
def _argmax_abs(x, n):
    j = 0
    for i in range(1, n):
        if abs(x[i]) > abs(x[j]):
            j = i
    return j


@njit(cache=True)
def inv_norm1_estimate(LU, n, x, sgn):
    """An estimate of ||A^-1||_1 from the factors of :func:`lu_factor`: Hager's method with
    Higham's refinements, step for step LAPACK's ``dlacn2`` as ``dgecon`` drives it (at most
    five iterations, then the alternating test vector). A lower bound, in practice within a
    factor of 3 and mostly exact; the 1-norm condition number is ``norm1(A) * estimate``.

    ``x`` and ``sgn`` (n,) are scratch. Costs 2 to 11 triangular solve pairs (n^2 each);
    NaN if the factors hold a NaN; 0 for n = 0."""
    if n == 0:
        return 0.0
    for i in range(n):
        x[i] = 1.0 / n
    _tri(LU, x, n)
    if n == 1:
        return abs(x[0])
    est = _asum(x, n)
    for i in range(n):
        sgn[i] = 1.0 if x[i] >= 0.0 else -1.0
        x[i] = sgn[i]
    _tri_t(LU, x, n)
    j = _argmax_abs(x, n)
    it = 2
    while True:
        for i in range(n):
            x[i] = 0.0
        x[j] = 1.0
        _tri(LU, x, n)
        old = est
        est = _asum(x, n)
        same = True
        for i in range(n):
            if (1.0 if x[i] >= 0.0 else -1.0) != sgn[i]:
                same = False
                break
        if same or est <= old:  # a repeated sign vector, or no growth: converged
            break
        for i in range(n):
            sgn[i] = 1.0 if x[i] >= 0.0 else -1.0
            x[i] = sgn[i]
        _tri_t(LU, x, n)
        last = j
        j = _argmax_abs(x, n)
        if not (x[last] != abs(x[j]) and it < 5):
            break
        it += 1
    alt = 1.0
    for i in range(n):
        x[i] = alt * (1.0 + i / (n - 1))
        alt = -alt
    _tri(LU, x, n)
    temp = 2.0 * _asum(x, n) / (3.0 * n)
    if temp > est or temp != temp:
        est = temp
    return est


@njit(cache=True)
def invert(M, Minv, n, piv):
    """Minv[:n, :n] = M^-1 by Gauss-Jordan with row pivoting; returns the exact 1-norm
    condition number (inf when singular). ``piv`` (n,) is float scratch."""
    for i in range(n):
        for k in range(n):
            Minv[i, k] = M[i, k]
    norm_a = norm1(M, n)
    for col in range(n):
        best = col
        bv = abs(Minv[col, col])
        for i in range(col + 1, n):
            if abs(Minv[i, col]) > bv:
                bv = abs(Minv[i, col])
                best = i
        piv[col] = best
        if bv == 0.0 or not math.isfinite(bv):
            return math.inf
        if best != col:
            for i in range(n):
                t = Minv[col, i]
                Minv[col, i] = Minv[best, i]
                Minv[best, i] = t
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
