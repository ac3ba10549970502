"""pkmdyn._linalg against LAPACK through scipy: the same pivots and factors as ``getrf``, the
solves of ``getrs``, and numpy's inverse and 1-norm condition number, on random
matrices of the kernels' sizes (1 to 30), graded and nearly singular ones included, and on
block-sparse ones like the closure and reaction systems (the factor skips zero rows)."""

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from pkmdyn._linalg import invert, lu_factor, lu_solve, norm1


def _matrix(seed: int, n: int, kind: str) -> np.ndarray:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    if kind == "graded":  # columns over 12 decades
        A *= np.logspace(-6, 6, n)[None, :]
    elif kind == "near_singular" and n > 1:
        A[:, -1] = A[:, 0] + 1e-9 * rng.standard_normal(n)
    elif kind == "block":  # 6x6 blocks on the diagonal, sparse coupling
        mask = np.kron(np.eye((n + 5) // 6), np.ones((6, 6)))[:n, :n]
        mask[rng.random((n, n)) < 0.1] = 1.0
        A *= mask
        A[np.diag_indices(n)] += 3.0
    return A


CASES = [(seed, n, kind) for kind in ("dense", "graded", "near_singular", "block")
         for n in (1, 2, 3, 6, 9, 15, 18, 30) for seed in (0, 1)]  # fmt: skip


def _tol(A):
    """Round-off of two backward-stable algorithms on A: eps times its condition, with a
    margin of 50."""
    return 50 * np.finfo(float).eps * max(np.linalg.cond(A, 1), 1.0)


def _factor(A):
    n = A.shape[0]
    LU = np.zeros((n + 2, n + 3))  # a larger buffer: only the leading block is used
    LU[:n, :n] = A
    piv = np.zeros(n + 1)
    sign, small = lu_factor(LU, piv, n)
    return LU, piv, sign, small


@pytest.mark.parametrize(("seed", "n", "kind"), CASES)
def test_lu_is_lapack_getrf(seed, n, kind):
    A = _matrix(seed, n, kind)
    LU, piv, sign, small = _factor(A)
    lu_ref, piv_ref = sla.lu_factor(A)
    np.testing.assert_array_equal(piv[:n].astype(int), piv_ref)
    tol = _tol(A)
    np.testing.assert_allclose(LU[:n, :n], lu_ref, rtol=tol, atol=tol * np.abs(lu_ref).max())
    assert sign == np.sign(np.linalg.det(A))
    assert small == pytest.approx(np.abs(np.diag(lu_ref)).min() / np.abs(A).max(), rel=1e-9)
    assert np.all(LU[n:, :] == 0.0) and np.all(LU[:, n:] == 0.0)


@pytest.mark.parametrize(("seed", "n", "kind"), CASES)
def test_solve_is_lapack_getrs(seed, n, kind):
    A = _matrix(seed, n, kind)
    LU, piv, _, _ = _factor(A)
    b = np.random.default_rng(seed + 7).standard_normal(n)
    x = np.append(b, 99.0)  # the entry past n is left alone
    lu_solve(LU, piv, x, n)
    ref = sla.lu_solve(sla.lu_factor(A), b)
    tol = _tol(A)
    np.testing.assert_allclose(x[:n], ref, rtol=tol, atol=tol * np.abs(ref).max())
    assert x[n] == 99.0


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 12), seed=st.integers(0, 2**32 - 1), scale=st.floats(-8, 8))
def test_factors_reproduce_the_matrix(n, seed, scale):
    """Any matrix and scale: L U equals P A to round-off, and |L| <= 1 (partial pivoting)."""
    A = np.random.default_rng(seed).standard_normal((n, n)) * 10.0**scale
    LU, piv, _, _ = _factor(A)
    L = np.tril(LU[:n, :n], -1) + np.eye(n)
    U = np.triu(LU[:n, :n])
    PA = A.copy()
    for k in range(n):
        PA[[k, int(piv[k])]] = PA[[int(piv[k]), k]]
    assert np.abs(L).max() <= 1.0
    atol = 8 * n * np.finfo(float).eps * np.abs(A).max()
    np.testing.assert_allclose(L @ U, PA, rtol=0, atol=atol)


def test_zero_pivot_and_nan():
    """An exactly singular matrix stops LU at the zero pivot, (0, 0), and gives the inverse an
    infinite condition; a NaN entry gives a NaN condition (so a kernel's ``not (cond <=
    limit)`` reports it), never a finite number."""
    A = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]])
    assert _factor(A)[2:] == (0.0, 0.0)
    assert invert(A, np.zeros((3, 3)), 3, np.zeros(3)) == np.inf
    B = np.eye(3)
    B[1, 2] = np.nan
    assert np.isnan(invert(B, np.zeros((3, 3)), 3, np.zeros(3)))
    assert norm1(np.zeros((0, 0)), 0) == 0.0


@pytest.mark.parametrize(("seed", "n", "kind"), CASES[:16])
def test_invert_and_its_exact_condition(seed, n, kind):
    A = _matrix(seed, n, kind)
    Ainv = np.zeros((n, n))
    cond = invert(A.copy(), Ainv, n, np.zeros(n))
    ref = np.linalg.inv(A)
    np.testing.assert_allclose(Ainv, ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())
    assert cond == pytest.approx(np.linalg.cond(A, 1), rel=1e-6)
    assert invert(np.zeros((2, 2)), np.zeros((2, 2)), 2, np.zeros(2)) == np.inf
