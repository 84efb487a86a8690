"""Small dense linear algebra compiled for the Kalman filter and the smoother (numba).

Explicit loops instead of ``@``, ``np.linalg.cholesky``/``pinv``: numba's BLAS/LAPACK bindings
cost seconds of compilation at the first run, and these n x n problems (n = the error state,
15-60) are small.  All functions are ``@numba.njit(cache=True)``; outputs go to ``out``/``L``
arguments (allocation free); matrices are contiguous float64.
"""

from __future__ import annotations

import math

import numba
import numpy as np

jit = numba.njit(cache=True)


@jit
def matmul_jit(A, B, out):
    """out = A B by explicit loops, row by row, the zeros of ``A`` skipped.

    ``out[i, :] = sum_k A[i, k] B[k, :]`` over the non-zero ``A[i, k]`` in increasing ``k``
    (contiguous ``row += a row``).  Used by the compiled filter and smoother instead of ``@``,
    whose numba BLAS binding costs seconds of compilation at the first run.

    Parameters
    ----------
    A : (n, p) ndarray
        Left factor, e.g. a transition matrix Phi [-] (its zeros cost nothing).
    B : (p, m) ndarray
        Right factor, e.g. a covariance.
    out : (n, m) ndarray
        Output, overwritten; must not alias ``A`` or ``B``.

    Returns
    -------
    out : (n, m) ndarray
        The same array, ``A B`` (units of A times those of B).

    Examples
    --------
    >>> A = np.array([[1.0, 0.0, 2.0], [0.0, 3.0, 0.0]])
    >>> B = np.arange(6.0).reshape(3, 2)
    >>> bool(np.array_equal(matmul_jit(A, B, np.empty((2, 2))), A @ B))
    True
    """
    n = A.shape[0]
    p = A.shape[1]
    m = B.shape[1]
    for i in range(n):
        for c in range(m):
            out[i, c] = 0.0
        for k in range(p):
            a = A[i, k]
            if a != 0.0:
                for c in range(m):
                    out[i, c] += a * B[k, c]
    return out


@numba.njit(cache=True, inline="always")
def cholesky_lower_jit(A, L, tiny=0.0):
    """Lower Cholesky factor of the symmetric n x n ``A`` into ``L`` (A = L L^T).

    Returns False (L then incomplete) when a pivot is not finite or not above ``tiny``, i.e. A is
    not (numerically) positive definite; the caller decides what to do then.

    Parameters
    ----------
    A : (n, n) ndarray
        Symmetric matrix (only its lower triangle and diagonal are read), e.g. a covariance.
    L : (n, n) ndarray
        Output: the lower triangular factor (upper triangle set to 0); must not alias ``A``.
    tiny : float
        A pivot ``L[j, j]^2`` must be above this (units of A).

    Returns
    -------
    bool
        True when ``L`` is complete, False when a pivot failed.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > tiny) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@numba.njit(cache=True, inline="always")
def chol_solve_rows_jit(L, X):
    """Solve (L L^T) Y = X in place, one right-hand side per column of X.

    Forward substitution L W = X, then back substitution L^T Y = W, each step a whole-row update
    ``row -= l * row`` (contiguous, vectorised by LLVM).

    Parameters
    ----------
    L : (n, n) ndarray
        Lower triangular Cholesky factor (:func:`cholesky_lower_jit`), non-zero diagonal.
    X : (n, c) ndarray
        Right-hand sides, overwritten by the solution Y.
    """
    n = L.shape[0]
    c = X.shape[1]
    for r in range(n):
        for q in range(r):
            l = L[r, q]
            for j in range(c):
                X[r, j] -= l * X[q, j]
        d = 1.0 / L[r, r]
        for j in range(c):
            X[r, j] *= d
    for r in range(n - 1, -1, -1):
        for q in range(r + 1, n):
            l = L[q, r]
            for j in range(c):
                X[r, j] -= l * X[q, j]
        d = 1.0 / L[r, r]
        for j in range(c):
            X[r, j] *= d


#: cyclic Jacobi sweeps of :func:`pinv_sym_jit` at most (it converges quadratically: a few
#: sweeps for n = 22)
_MAX_SWEEPS = 60


@jit
def pinv_sym_jit(A, out):
    """Moore-Penrose pseudo-inverse of the symmetric n x n ``A`` into ``out``.

    Eigen-decomposition ``A = V diag(lam) V^T`` by cyclic Jacobi rotations (at most
    ``_MAX_SWEEPS`` sweeps, until the off-diagonal part is below round-off), then
    ``out = V diag(1/lam) V^T`` over the eigenvalues with ``|lam| > 1e-15 max|lam|`` (numpy's
    ``pinv`` cut-off; for a symmetric matrix the singular values are the ``|lam|``).  Used
    where a covariance is singular (a state with zero variance), e.g. by the smoother.

    Parameters
    ----------
    A : (n, n) ndarray
        Symmetric matrix (the mean of A and A^T is used), e.g. a covariance.
    out : (n, n) ndarray
        Output, overwritten; must not alias ``A``.

    Returns
    -------
    out : (n, n) ndarray
        The same array, the pseudo-inverse (units of A to the power -1).

    Examples
    --------
    >>> A = np.array([[4.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 0.0]])   # rank 1
    >>> X = pinv_sym_jit(A, np.empty((3, 3)))
    >>> bool(np.allclose(X, np.linalg.pinv(A), rtol=0.0, atol=1e-15))
    True
    """
    n = A.shape[0]
    B = np.empty((n, n))
    V = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            B[i, j] = 0.5 * (A[i, j] + A[j, i])
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(_MAX_SWEEPS):
        off = 0.0
        dia = 0.0
        for i in range(n):
            dia += B[i, i] * B[i, i]
            for j in range(i + 1, n):
                off += B[i, j] * B[i, j]
        if not off > 1e-34 * dia:            # converged (also: all zero, or not finite)
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = B[p, q]
                if apq == 0.0:
                    continue
                theta = (B[q, q] - B[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):           # B <- B J, V <- V J
                    bp = B[k, p]
                    bq = B[k, q]
                    B[k, p] = c * bp - s * bq
                    B[k, q] = s * bp + c * bq
                    vp = V[k, p]
                    vq = V[k, q]
                    V[k, p] = c * vp - s * vq
                    V[k, q] = s * vp + c * vq
                for k in range(n):           # B <- J^T B
                    bp = B[p, k]
                    bq = B[q, k]
                    B[p, k] = c * bp - s * bq
                    B[q, k] = s * bp + c * bq
    big = 0.0
    for i in range(n):
        big = max(big, abs(B[i, i]))
    cut = 1e-15 * big
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
    for m in range(n):
        lam = B[m, m]
        if abs(lam) > cut:
            w = 1.0 / lam
            for i in range(n):
                a = V[i, m] * w
                for j in range(n):
                    out[i, j] += a * V[j, m]
    return out
