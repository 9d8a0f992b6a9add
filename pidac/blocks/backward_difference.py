"""Backward difference followed by a first- or second-order Butterworth low-pass.

Velocity and acceleration from a sampled angle (Brown, Schneider & Mulligan 1992, "Analysis
of algorithms for velocity estimation from discrete position versus time data", *IEEE Trans.
Ind. Electron.* 39(1): 11-19), per channel at sample k:

    d_v(k) = (y(k) − y(k−1)) / T,      v(k) = F[d_v](k)          velocity [rad/s]
    d_a(k) = (v(k) − v(k−1)) / T,      a(k) = F[d_a](k)          acceleration [rad/s²]

F: a Butterworth low-pass of order 1 or 2, cut-off f_c [Hz], designed for T by
``scipy.signal.butter`` (bilinear with pre-warping), realized as a biquad in direct form II
transposed: F(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) (b2 = a2 = 0 for order 1),

    out = b0 u + s1,   s1 ← b1 u − a1 out + s2,   s2 ← b2 u − a2 out.

Linear: velocity/y = F(z)(1 − z⁻¹)/T, acceleration/y = F(z)²(1 − z⁻¹)²/T². Units: y rad, T s.
Kernel state per channel: [y(k−1), v(k−1), s1_v, s2_v, s1_a, s2_a]; parameter pack
[T, b0, b1, b2, a1, a2].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit

__all__ = ["BackwardDifference", "BackwardDifferenceParams", "bd_reset", "bd_step"]


@njit
def _biquad(p, x, j, u):
    """One step of F on state x[j], x[j+1]; returns the output."""
    out = p[1] * u + x[j]
    x[j] = p[2] * u - p[4] * out + x[j + 1]
    x[j + 1] = p[3] * u - p[5] * out
    return out


@njit
def bd_step(p, x, y, vel, acc):
    """One sample for every channel: x (n, 6) in place; velocity and acceleration out."""
    T = p[0]
    for c in range(y.shape[0]):
        v = _biquad(p, x[c], 2, (y[c] - x[c, 0]) / T)
        a = _biquad(p, x[c], 4, (v - x[c, 1]) / T)
        x[c, 0] = y[c]
        x[c, 1] = v
        vel[c] = v
        acc[c] = a


@njit
def bd_reset(x, y0):
    """At rest on the first reading: previous y = y0, filters empty."""
    for c in range(x.shape[0]):
        x[c, 0] = y0[c]
        for j in range(1, 6):
            x[c, j] = 0.0


@dataclass(frozen=True)
class BackwardDifferenceParams:
    """Low-pass order (1 or 2), cut-off [Hz] below Nyquist, sample period dt [s]."""
    order: int = 2
    cutoff_hz: float = 30.0
    dt: float = 2e-3

    def __post_init__(self):
        if self.order not in (1, 2):
            raise ValueError(f"backward-difference filter order must be 1 or 2, got {self.order}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"backward-difference dt must be finite and > 0, got {self.dt}")
        if not (math.isfinite(self.cutoff_hz) and 0 < self.cutoff_hz < 0.5 / self.dt):
            raise ValueError(f"backward-difference cut-off must be in (0, {0.5 / self.dt:g}) Hz, got {self.cutoff_hz}")

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(b, a) of F, each padded to length 3."""
        from scipy import signal
        b, a = signal.butter(self.order, self.cutoff_hz, btype="low", fs=1.0 / self.dt)
        b, a = b / a[0], a / a[0]
        return np.pad(b, (0, 3 - b.size)), np.pad(a, (0, 3 - a.size))

    def pack(self) -> np.ndarray:
        """The kernel's parameter array [T, b0, b1, b2, a1, a2] (the filter of :meth:`coefficients`)."""
        b, a = self.coefficients()
        return np.array([self.dt, b[0], b[1], b[2], a[1], a[2]])


class BackwardDifference:
    """Thin class over :func:`bd_step` for n channels: ``step(y) -> (velocity, acceleration)``."""

    def __init__(self, params: BackwardDifferenceParams = BackwardDifferenceParams(), n: int = 2):
        self.params, self.n = params, n
        self.p = params.pack()
        self.x = np.zeros((n, 6))
        self._y, self._v, self._a = np.zeros(n), np.zeros(n), np.zeros(n)

    def reset(self, y0=0.0) -> None:
        """Start at rest at y0 (rad): the history holds y0, so the first velocity is 0."""
        bd_reset(self.x, np.broadcast_to(np.asarray(y0, float), (self.n,)).copy())

    def step(self, y):
        """One sample: y (rad, n) in; returns the filtered (velocity rad/s, acceleration rad/s²)."""
        self._y[:] = y
        bd_step(self.p, self.x, self._y, self._v, self._a)
        return self._v.copy(), self._a.copy()
