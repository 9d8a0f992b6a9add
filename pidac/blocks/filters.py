"""Linear filters: the paper's torque low-pass filter and the identification's state-variable filter.

Low-pass (paper Sec. 4): first-order Butterworth, cut-off f_c, designed for the sample period T
by scipy.signal.butter (bilinear transform with pre-warping, so the -3 dB point is exactly f_c):

    y(k) = b0·u(k) + z(k),   z(k+1) = b1·u(k) - a1·y(k)        (direct form II transposed)

State-variable filter (identification, not in the paper): F(s) = ω⁴ / (s + ω)⁴ realized in
controllable form, states [y_f, ẏ_f, ÿ_f, y⃛_f] of the filtered signal, discretized exactly
(zero-order hold, :func:`pidac.blocks.zoh.zoh`, the same bits on every machine):
z(k+1) = A_d z(k) + B_d u(k).
Its first three states are F·y, s·F·y, s²·F·y: filtered angle, velocity and an acceleration
whose path still rolls off (relative degree 2), so Λ can be built from them consistently with
F·τ (the same filter on both sides of Λσ = τ).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .subnormal import flush
from .zoh import zoh

__all__ = ["LowPassParams", "LowPass", "lpf_step", "lpf_reset", "SVFParams", "SVF", "svf_step",
           "svf_reset"]


@njit
def lpf_step(p, z, u, out):
    """One sample of the first-order section p = [b0, b1, a1] on every channel (z in place)."""
    b0, b1, a1 = p[0], p[1], p[2]
    for j in range(u.shape[0]):
        y = b0 * u[j] + z[j]
        z[j] = b1 * u[j] - a1 * y
        out[j] = y


@njit
def lpf_reset(p, z, u0):
    """Steady state for a constant input u0: y = u0 (unit DC gain) ⇒ z = (1 - b0)·u0."""
    for j in range(u0.shape[0]):
        z[j] = (1.0 - p[0]) * u0[j]


@dataclass(frozen=True)
class LowPassParams:
    """First-order Butterworth low-pass: cut-off [Hz] (paper: 4 Hz) and sample period T [s].

    ``cutoff_hz = inf`` is a pass-through (b0 = 1).
    """
    cutoff_hz: float = 4.0
    dt: float = 2e-3

    def __post_init__(self):
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"low-pass dt must be finite and > 0, got {self.dt}")
        if not self.cutoff_hz > 0 or (math.isfinite(self.cutoff_hz) and self.cutoff_hz >= 0.5 / self.dt):
            raise ValueError(f"low-pass cut-off must be in (0, {0.5 / self.dt:g}) Hz, got {self.cutoff_hz}")

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(b, a) of the discrete filter."""
        if math.isinf(self.cutoff_hz):
            return np.array([1.0, 0.0]), np.array([1.0, 0.0])
        from scipy import signal      # imported when needed: it costs ~0.7 s at start-up
        b, a = signal.butter(1, self.cutoff_hz, btype="low", fs=1.0 / self.dt)
        return b / a[0], a / a[0]

    def pack(self) -> np.ndarray:
        """The kernel's parameter array [b0, b1, a1] of the discretized first-order filter."""
        b, a = self.coefficients()
        return np.array([b[0], b[1], a[1]])


class LowPass:
    """Thin class over :func:`lpf_step` for ``n`` channels."""

    def __init__(self, params: LowPassParams = LowPassParams(), n: int = 2):
        self.params, self.n = params, n
        self.p = params.pack()
        self.z = np.zeros(n)
        self._u = np.zeros(n)
        self._y = np.zeros(n)

    def reset(self, u0=0.0) -> None:
        """Start in steady state at the input u0 (the output equals u0)."""
        lpf_reset(self.p, self.z, np.broadcast_to(np.asarray(u0, float), (self.n,)).copy())

    def step(self, u) -> np.ndarray:
        """One sample: u (n) in; returns the filtered output y (n), same units as u."""
        self._u[:] = u
        lpf_step(self.p, self.z, self._u, self._y)
        return self._y.copy()


@njit
def svf_step(Ad, Bd, z, u):
    """z (n_ch, 4) ← A_d z + B_d u for every channel, in place, without temporaries."""
    for c in range(z.shape[0]):
        z0, z1, z2, z3 = z[c, 0], z[c, 1], z[c, 2], z[c, 3]
        for i in range(4):
            # flushed: a channel at rest decays into subnormals (pidac.blocks.subnormal)
            z[c, i] = flush(Ad[i, 0] * z0 + Ad[i, 1] * z1 + Ad[i, 2] * z2 + Ad[i, 3] * z3 + Bd[i] * u[c])


@njit
def svf_reset(z, u0):
    """Steady state for a constant input: y_f = u0, derivatives 0."""
    for c in range(z.shape[0]):
        z[c, 0] = u0[c]
        z[c, 1] = 0.0
        z[c, 2] = 0.0
        z[c, 3] = 0.0


@dataclass(frozen=True)
class SVFParams:
    """State-variable filter F(s) = ω⁴/(s+ω)⁴, ω = 2π·cutoff_hz, for sample period dt."""
    cutoff_hz: float = 8.0
    dt: float = 2e-3

    def __post_init__(self):
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"SVF cut-off must be finite and > 0, got {self.cutoff_hz}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"SVF dt must be finite and > 0, got {self.dt}")

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, B_d), fresh copies (computed once per cut-off and dt)."""
        Ad, Bd = _svf_matrices(self.cutoff_hz, self.dt)
        return Ad.copy(), Bd.copy()

    def settling_time(self) -> float:
        """About when the start-up transient has decayed below 1 % (warm-up to skip) [s]."""
        return 10.0 / (2.0 * math.pi * self.cutoff_hz)


@functools.lru_cache(maxsize=64)
def _svf_matrices(cutoff_hz: float, dt: float):
    w = 2.0 * math.pi * cutoff_hz
    # (s + w)^4 = s^4 + 4w s^3 + 6w² s² + 4w³ s + w⁴
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = A[2, 3] = 1.0
    A[3] = [-w**4, -4 * w**3, -6 * w**2, -4 * w]
    B = np.array([[0.0], [0.0], [0.0], [w**4]])
    Ad, Bd = zoh(A, B, dt)
    return Ad, np.ascontiguousarray(Bd[:, 0])


class SVF:
    """Thin class over :func:`svf_step`: ``step(u) -> (n_ch, 4)`` filtered value and derivatives."""

    def __init__(self, params: SVFParams = SVFParams(), n: int = 2):
        self.params, self.n = params, n
        self.Ad, self.Bd = params.matrices()
        self.z = np.zeros((n, 4))
        self._u = np.zeros(n)

    def reset(self, u0=0.0) -> None:
        """Start in steady state at u0: the filtered value u0 and every derivative 0."""
        svf_reset(self.z, np.broadcast_to(np.asarray(u0, float), (self.n,)).copy())

    def step(self, u) -> np.ndarray:
        """One sample: u (n) in; returns the filter state (the filtered u and its derivatives)."""
        self._u[:] = u
        svf_step(self.Ad, self.Bd, self.z, self._u)
        return self.z.copy()
