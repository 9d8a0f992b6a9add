"""Steady-state Kalman filter on a constant-acceleration model: angle, velocity, acceleration.

Model (Bélanger, Dobrovolny, Helmy & Zhang 1998, "Estimation of angular velocity and
acceleration from shaft-encoder measurements", *Int. J. Robotics Research* 17(11): 1225-1233;
Bar-Shalom, Li & Kirubarajan 2001, *Estimation with Applications to Tracking*, §6.2.3):
x = [θ, θ̇, θ̈], the jerk a white noise of spectral density q [rad²/s⁵],

    x(k+1) = F x(k) + w(k),   F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]]
    Q = q·[[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2], [T³/6, T²/2, T]]
    y(k) = θ(k) + v(k),  R = r [rad²] (the encoder's quantization: r = res²/12)

Fixed gain K = P Hᵀ(H P Hᵀ + R)⁻¹ from the predicted covariance P of the discrete algebraic
Riccati equation (``scipy.linalg.solve_discrete_are``), so the filter is linear:

    x⁻ = F x̂(k−1),   x̂(k) = x⁻ + K (y(k) − x⁻₀)

Outputs x̂₁ (velocity, rad/s) and x̂₂ (acceleration, rad/s²). Kernel state per channel:
x̂ (3); parameter pack [T, K0, K1, K2].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit

__all__ = ["KalmanCA", "KalmanParams", "kalman_reset", "kalman_step"]


@njit
def kalman_step(p, x, y, vel, acc):
    """One predict-update for every channel: x (n, 3) in place."""
    T = p[0]
    for c in range(y.shape[0]):
        x0 = x[c, 0] + T * x[c, 1] + 0.5 * T * T * x[c, 2]
        x1 = x[c, 1] + T * x[c, 2]
        x2 = x[c, 2]
        r = y[c] - x0
        x[c, 0] = x0 + p[1] * r
        x[c, 1] = x1 + p[2] * r
        x[c, 2] = x2 + p[3] * r
        vel[c] = x[c, 1]
        acc[c] = x[c, 2]


@njit
def kalman_reset(x, y0):
    """At rest on the first reading."""
    for c in range(x.shape[0]):
        x[c, 0] = y0[c]
        x[c, 1] = 0.0
        x[c, 2] = 0.0


@dataclass(frozen=True)
class KalmanParams:
    """jerk spectral density q [rad²/s⁵], measurement variance r [rad²] (default: the
    2π/4000 encoder's quantization, res²/12), sample period dt [s]."""
    q: float = 1e3
    r: float = (2 * math.pi / 4000) ** 2 / 12
    dt: float = 2e-3

    def __post_init__(self):
        for k in ("q", "r", "dt"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Kalman {k} must be finite and > 0, got {v}")

    def matrices(self):
        """(F, Q, H, R)."""
        T, q = self.dt, self.q
        F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
        Q = q * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2],
                          [T**3 / 6, T**2 / 2, T]])
        return F, Q, np.array([[1.0, 0.0, 0.0]]), np.array([[self.r]])

    def gain(self) -> np.ndarray:
        """Steady-state gain K (3,)."""
        import scipy.linalg
        F, Q, H, R = self.matrices()
        P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)   # predicted covariance
        return (P @ H.T / (H @ P @ H.T + R)).ravel()

    def pack(self) -> np.ndarray:
        """The kernel's parameter array [T, steady-state gain ...]."""
        return np.concatenate([[self.dt], self.gain()])


class KalmanCA:
    """Thin class over :func:`kalman_step` for n channels: ``step(y) -> (velocity, acceleration)``."""

    def __init__(self, params: KalmanParams = KalmanParams(), n: int = 2):
        self.params, self.n = params, n
        self.p = params.pack()
        self.x = np.zeros((n, 3))
        self._y, self._v, self._a = np.zeros(n), np.zeros(n), np.zeros(n)

    def reset(self, y0=0.0) -> None:
        """Start at rest at y0 (rad): angle y0, velocity and acceleration 0."""
        kalman_reset(self.x, np.broadcast_to(np.asarray(y0, float), (self.n,)).copy())

    def step(self, y):
        """One sample: y (rad, n) in; returns the estimated (velocity rad/s, acceleration rad/s²)."""
        self._y[:] = y
        kalman_step(self.p, self.x, self._y, self._v, self._a)
        return self._v.copy(), self._a.copy()
