"""Exact zero-order-hold discretization with the same bits on every machine.

For ẋ = A x + B u with u held over one sample period T (zero-order hold),

    x(k+1) = A_d x(k) + B_d u(k),    [[A_d, B_d], [0, I]] = exp([[A, B], [0, 0]]·T)

(e.g. Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, Sec. 4.3.3; the same
result as ``scipy.signal.cont2discrete(..., method="zoh")``).

The exponential is taken by scaling and squaring of its Taylor series, in plain Python float
arithmetic with a fixed order of operations. scipy's ``expm`` multiplies matrices through BLAS,
whose kernel (chosen by CPU) changes the last bits; a filter designed that way feeds the closed
loop, where a last-bit difference can flip an encoder count. Here the bits depend on IEEE
double arithmetic only. Sizes are those of a filter (a few states), so speed does not matter.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["expm_fixed", "zoh"]


def _matmul(X: list[list[float]], Y: list[list[float]]) -> list[list[float]]:
    n, m, p = len(X), len(Y), len(Y[0])
    out = []
    for i in range(n):
        row = []
        for j in range(p):
            s = 0.0
            for k in range(m):                  # fixed summation order
                s += X[i][k] * Y[k][j]
            row.append(s)
        out.append(row)
    return out


def _balance(X: list[list[float]]) -> list[float]:
    """Diagonal d (powers of two) so that D⁻¹ X D has rows and columns of like norm (Parlett &
    Reinsch, the scheme of LAPACK's gebal); X is balanced in place. Powers of two keep it exact."""
    n = len(X)
    d = [1.0] * n
    done = False
    while not done:
        done = True
        for i in range(n):
            c = sum(abs(X[j][i]) for j in range(n) if j != i)
            r = sum(abs(X[i][j]) for j in range(n) if j != i)
            if c == 0.0 or r == 0.0:
                continue
            f, s = 1.0, c + r
            while c < r / 2.0:
                c, r, f = c * 2.0, r / 2.0, f * 2.0
            while c >= r * 2.0:
                c, r, f = c / 2.0, r * 2.0, f / 2.0
            if c + r < 0.95 * s:
                done = False
                d[i] *= f
                for j in range(n):
                    X[i][j] /= f
                    X[j][i] *= f
    return d


def expm_fixed(A) -> np.ndarray:
    """exp(A) of a small square matrix: balancing, then scaling and squaring of the Taylor series.

    A is first balanced by an exact power-of-two similarity D (exp(A) = D exp(D⁻¹AD) D⁻¹), then
    scaled by 2⁻ˢ so that its ∞-norm is ≤ 1/2; the series is summed to 20 terms (truncation
    below 0.5²¹/21! ≈ 1e-26 relative), then squared s times.
    """
    a = np.asarray(A, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or not np.all(np.isfinite(a)):
        raise ValueError(f"expm_fixed needs a finite square matrix, got shape {a.shape}")
    n = a.shape[0]
    X = [[float(v) for v in row] for row in a]
    d = _balance(X)
    norm = max(sum(abs(v) for v in row) for row in X) if n else 0.0
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    scale = 2.0 ** -s                           # exact: a power of two
    X = [[v * scale for v in row] for row in X]
    E = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [r[:] for r in E]
    for k in range(1, 21):
        term = _matmul(term, X)
        term = [[v / k for v in r] for r in term]
        E = [[E[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(s):
        E = _matmul(E, E)
    return np.array([[E[i][j] * d[i] / d[j] for j in range(n)] for i in range(n)], dtype=float)


def zoh(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of ẋ = A x + B u under zero-order hold with period ``dt`` [s] (module docstring)."""
    a = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(B, dtype=float).reshape(a.shape[0], -1)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"zoh needs a finite dt > 0, got {dt}")
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a * dt
    aug[:n, n:] = b * dt
    E = expm_fixed(aug)
    return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])
