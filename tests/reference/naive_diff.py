"""Naive twins of the differentiator blocks (plain Python / SciPy; nothing from pidac).

* :func:`levant_naive`: Levant's non-recursive differentiator, explicit Euler as a list
  computation, implicit Euler with the scalar equation solved by ``scipy.optimize.brentq``.
* :func:`bd_naive`: backward differences filtered by ``scipy.signal.lfilter``.
* :func:`kalman_naive`: the constant-acceleration Kalman filter with its covariance iterated
  (P ← F(P − K H P)Fᵀ + Q from a large P0) instead of the algebraic Riccati solution.
"""
from __future__ import annotations

import numpy as np


def _phi(lam, L, n, i, s):
    return lam[n - i] * L ** ((i + 1) / (n + 1)) * abs(s) ** ((n - i) / (n + 1)) * np.sign(s)


def levant_naive(y, order, L, lam, dt, method="explicit", substeps=1):
    """z (len(y), order+1) after each sample, from z = [y0, 0, ...]."""
    from scipy.optimize import brentq
    n = order
    z = [float(y[0])] + [0.0] * n
    out = []
    for yk in y:
        if method == "explicit":
            h = dt / substeps
            for _ in range(substeps):
                s = z[0] - yk
                dz = [-_phi(lam, L, n, i, s) + z[i + 1] for i in range(n)] + [-lam[0] * L * np.sign(s)]
                z = [z[i] + h * dz[i] for i in range(n + 1)]
        else:
            h = dt
            sstar = sum(h ** j * z[j] for j in range(n + 1)) - yk
            jump = lam[0] * L * h ** (n + 1)
            if abs(sstar) <= jump:
                s, v = 0.0, sstar / h ** (n + 1)
            else:
                f = lambda x: x + sum(h ** (i + 1) * _phi(lam, L, n, i, x) for i in range(n)) \
                    + jump * np.sign(x) - sstar
                s = brentq(f, -abs(sstar), abs(sstar), xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500) \
                    if sstar > 0 else -brentq(lambda x: f(-x) * -1, 0.0, abs(sstar), xtol=1e-300,
                                              rtol=4 * np.finfo(float).eps, maxiter=500)
                v = lam[0] * L * np.sign(s)
            new = [0.0] * (n + 1)
            new[n] = z[n] - h * v
            for i in range(n - 1, -1, -1):
                new[i] = z[i] - h * _phi(lam, L, n, i, s) + h * new[i + 1]
            z = new
        out.append(list(z))
    return np.array(out)


def bd_naive(y, order, cutoff_hz, dt):
    """(velocity, acceleration) arrays for a signal starting at rest at y[0]."""
    from scipy import signal
    b, a = signal.butter(order, cutoff_hz, btype="low", fs=1.0 / dt)
    y = np.asarray(y, float)
    dv = np.diff(np.concatenate([[y[0]], y])) / dt
    v = signal.lfilter(b, a, dv)
    da = np.diff(np.concatenate([[0.0], v])) / dt
    return v, signal.lfilter(b, a, da)


def kalman_naive(y, q, r, dt, iters=20000):
    """Steady-state CA Kalman (gain from the iterated covariance), state from [y0, 0, 0]."""
    T = dt
    F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    Q = q * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]])
    H = np.array([[1.0, 0.0, 0.0]])
    P = np.eye(3) * 1e3
    for _ in range(iters):
        K = P @ H.T / (H @ P @ H.T + r)
        P = F @ (P - K @ H @ P) @ F.T + Q
    K = (P @ H.T / (H @ P @ H.T + r)).ravel()
    x = np.array([y[0], 0.0, 0.0])
    out = []
    for yk in y:
        x = F @ x
        x = x + K * (yk - x[0])
        out.append(x.copy())
    return np.array(out), K
