"""Small matrix products in a fixed order of operations (compiled), for results that must not
depend on the machine.

NumPy's ``@`` and ``dot`` call BLAS, whose kernel (chosen by CPU) sums in another order and
changes the last bits. A product that feeds the closed loop (a model's M̂ or ĝ of an estimate)
goes through these instead: plain loops, each sum from the first index to the last. At a
robot's sizes (n ≤ 10, a few hundred columns) they are as fast as a BLAS call from Python.
"""
from __future__ import annotations

import numpy as np

from ._jit import njit

__all__ = ["matvec", "congruence_sum", "rows_times", "qr_householder", "solve_upper"]


@njit
def matvec(A, x, out):
    """out = A x, A (m, k), x (k,), out (m,); each sum over k in index order."""
    m, k = A.shape
    for i in range(m):
        s = 0.0
        for j in range(k):
            s += A[i, j] * x[j]
        out[i] = s
    return out


@njit
def rows_times(X, B, out):
    """out = X B, X (r, k), B (k, c), out (r, c); each sum over k in index order."""
    r, k = X.shape
    c = B.shape[1]
    for i in range(r):
        for j in range(c):
            s = 0.0
            for l in range(k):
                s += X[i, l] * B[l, j]
            out[i, j] = s
    return out


@njit
def congruence_sum(J, S, out):
    """out = Σ_b J_bᵀ S_b J_b, J (nb, 6, n), S (nb, 6, 6), out (n, n); bodies summed in order,
    each product as (J_bᵀ (S_b J_b)) with sums in index order."""
    nb, six, n = J.shape
    SJ = np.empty((six, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
    for b in range(nb):
        for r in range(six):
            for j in range(n):
                s = 0.0
                for l in range(six):
                    s += S[b, r, l] * J[b, l, j]
                SJ[r, j] = s
        for i in range(n):
            for j in range(n):
                s = 0.0
                for r in range(six):
                    s += J[b, r, i] * SJ[r, j]
                out[i, j] += s
    return out


@njit
def qr_householder(W, pivoting, tie):
    """Householder QR W Π = Q R (Golub & Van Loan, *Matrix Computations*, Alg. 5.4.1 with
    column pivoting), in a fixed order of operations; returns (R (k, p), Π (p,)), k = min(m, p).

    With ``pivoting``, step j takes the trailing column of largest norm, norms recomputed over
    rows j.. (not downdated: exact and order-fixed). Columns whose squared norm is within the
    relative ``tie`` of the largest count as tied, and the first of them is taken, so that
    rounding alone (another BLAS, another CPU) does not change which columns are independent.
    """
    A = W.copy()
    m, p = A.shape
    k = min(m, p)
    piv = np.arange(p)
    for j in range(k):
        if pivoting:
            best, c_best = -1.0, j
            nrm = np.empty(p)
            for c in range(j, p):
                s = 0.0
                for i in range(j, m):
                    s += A[i, c] * A[i, c]
                nrm[c] = s
                if s > best:
                    best = s
            for c in range(j, p):
                if nrm[c] >= best * (1.0 - tie):
                    c_best = c
                    break
            if c_best != j:
                for i in range(m):
                    A[i, j], A[i, c_best] = A[i, c_best], A[i, j]
                piv[j], piv[c_best] = piv[c_best], piv[j]
        s = 0.0
        for i in range(j, m):
            s += A[i, j] * A[i, j]
        normx = np.sqrt(s)
        if normx == 0.0:
            continue
        x0 = A[j, j]
        alpha = -normx if x0 >= 0.0 else normx
        v0 = x0 - alpha
        vtv = s - x0 * x0 + v0 * v0
        A[j, j] = v0                      # v = (v0, A[j+1:, j]) in place while it is applied
        for c in range(j + 1, p):
            d = 0.0
            for i in range(j, m):
                d += A[i, j] * A[i, c]
            f = 2.0 * d / vtv
            for i in range(j, m):
                A[i, c] -= f * A[i, j]
        A[j, j] = alpha
        for i in range(j + 1, m):
            A[i, j] = 0.0
    R = np.zeros((k, p))
    for i in range(k):
        for c in range(i, p):
            R[i, c] = A[i, c]
    return R, piv


@njit
def solve_upper(R, B):
    """X with R X = B by back substitution, R (r, r) upper triangular, B (r, c)."""
    r, c = B.shape
    X = np.empty((r, c))
    for col in range(c):
        for i in range(r - 1, -1, -1):
            s = B[i, col]
            for l in range(i + 1, r):
                s -= R[i, l] * X[l, col]
            X[i, col] = s / R[i, i]
    return X
