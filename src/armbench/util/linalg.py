"""Small dense linear algebra for compiled kernels: no allocation, no LAPACK call (a
numpy.linalg call from a 1 kHz kernel costs more than the factorization of a 3 x 3)."""

from __future__ import annotations

import math

from armbench.util.jit import njit

__all__ = ["cholesky", "chol_solve"]


@njit
def cholesky(A, L, tol):  # pragma: no cover - numba
    """L L^T = A for a small symmetric A into the lower triangle of ``L`` (upper set to 0);
    returns False, with NaN on the failing diagonal, where a pivot is not above ``tol``
    (0: A not positive definite; a small positive tol refuses near-singular A too)."""
    k = A.shape[0]
    for i in range(k):
        for j in range(i + 1):
            s = A[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            if i == j:
                if not s > tol:
                    L[i, i] = math.nan
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
                L[j, i] = 0.0
    return True


@njit
def chol_solve(L, b, out):  # pragma: no cover - numba
    """out = A^-1 b from the Cholesky factor L of A (forward then back substitution)."""
    k = L.shape[0]
    for i in range(k):
        s = b[i]
        for p in range(i):
            s -= L[i, p] * out[p]
        out[i] = s / L[i, i]
    for i in range(k - 1, -1, -1):
        s = out[i]
        for p in range(i + 1, k):
            s -= L[p, i] * out[p]
        out[i] = s / L[i, i]
