"""Levant's arbitrary-order robust exact differentiator (non-recursive form), explicit and implicit.

Continuous form of order n (Levant 2003, *Int. J. Control* 76(9-10): 924-941; non-recursive
form and parameters: Levant 2005, *Automatica* 41(5): 823-830), for a signal f whose n-th
derivative is L-Lipschitz (|f⁽ⁿ⁺¹⁾| ≤ L), σ = z0 − f:

    ż_i = −λ_{n−i} L^{(i+1)/(n+1)} |σ|^{(n−i)/(n+1)} sign(σ) + z_{i+1},   i = 0 .. n−1
    ż_n = −λ_0 L sign(σ)

z_i estimates f⁽ⁱ⁾ (exactly, after a finite time, without noise). λ (λ_0 .. λ_n): Levant's
values for n = 1..5 (:data:`LAMBDAS`). Units: y in rad (then z1 rad/s, z2 rad/s²), L in
rad/s^(n+1), h = T/substeps in s.

Discretizations (``method``), y(k) held over the sample, Φ_i(σ) = λ_{n−i} L^{(i+1)/(n+1)}
|σ|^{(n−i)/(n+1)} sign σ:

- ``"explicit"`` (Euler): σ = z0(k) − y(k), z_i ← z_i + h(−Φ_i(σ) + z_{i+1}), z_n ← z_n − hλ_0 L sign σ,
  all from the old state, ``substeps`` times per sample.
- ``"implicit"`` (implicit Euler in all terms; Mojallizadeh, Brogliato & Acary 2021, *Int. J.
  Robust Nonlinear Control* 31(16): 7671-7697): z(k+1) = z(k) + h(A z(k+1) − Φ(σ⁺)),
  σ⁺ = z0(k+1) − y(k), A the upper shift. Eliminating z(k+1) leaves one scalar equation,
  σ⁺ + Σ_i h^{i+1} Φ_i(σ⁺) = s* with s* = Σ_j h^j z_j(k) − y(k), whose left side is odd and
  increasing, with a jump of 2λ_0 L h^{n+1} at 0 (the set-valued sign): σ⁺ = 0 when
  |s*| ≤ λ_0 L h^{n+1} (the estimate sticks, no chattering), else Newton with bisection
  safeguard on |σ⁺|. Then z_n(k+1) = z_n − hΦ_n, z_i(k+1) = z_i − hΦ_i + h z_{i+1}(k+1).
  Once converged on a smooth signal it is backward Euler: z0 = y and z1 the backward
  difference, so z_i lags by about h/2 (Seeber 2024, arXiv:2404.02770, corrects the outputs by
  linear combinations of the states; not done here).

Kernel state for n_ch channels: z (n_ch, n+1). Parameter pack: [T, substeps, method, order,
L, λ_0..λ_order].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit

__all__ = ["LAMBDAS", "LEVANT_METHODS", "Levant", "LevantParams", "levant_reset", "levant_step"]

LEVANT_METHODS = {"explicit": 0, "implicit": 1}

# λ_0 .. λ_n of the non-recursive form (Levant 2005), n = 1..5
LAMBDAS = {1: (1.1, 1.5), 2: (1.1, 2.12, 2.0), 3: (1.1, 3.06, 4.16, 3.0),
           4: (1.1, 4.57, 9.30, 10.03, 5.0), 5: (1.1, 6.75, 20.26, 32.24, 23.72, 7.0)}


@njit
def _phi(p, i, n, s):
    """Φ_i(σ) of the module docstring (p[5 + k] = λ_k)."""
    if s == 0.0:
        return 0.0
    lam = p[5 + n - i]
    L = p[4]
    mag = lam * L ** ((i + 1.0) / (n + 1.0)) * abs(s) ** ((n - i) / (n + 1.0))
    return mag if s > 0.0 else -mag


@njit
def _solve_sigma(p, n, h, sstar):
    """σ⁺ of the implicit step: σ + Σ_i h^{i+1} Φ_i(σ) = s* (module docstring)."""
    jump = p[5] * p[4] * h ** (n + 1.0)            # λ_0 L h^{n+1}: the sign term at σ ≠ 0
    r = abs(sstar) - jump
    if r <= 0.0:
        return 0.0
    lo, hi = 0.0, r                                 # g(x) = x + Σ_{i<n} h^{i+1}|Φ_i(x)|, g(0)=0, g(r) ≥ r
    x = r
    for _ in range(100):
        g, dg = x - r, 1.0
        for i in range(n):
            c = h ** (i + 1.0) * _phi(p, i, n, 1.0)         # Φ_i(x) = c_i x^{e_i}, x ≥ 0
            e = (n - i) / (n + 1.0)
            g += c * x ** e
            dg += c * e * x ** (e - 1.0) if x > 0.0 else 1e300
        if g > 0.0:
            hi = x
        else:
            lo = x
        xn = x - g / dg
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-14 * xn:
            x = xn
            break
        x = xn
    return x if sstar > 0.0 else -x


@njit
def levant_step(p, z, y, out):
    """One sample for every channel: z (n_ch, n+1) in place; out (n_ch, n+1) = z afterwards."""
    nsub = int(p[1])
    h = p[0] / nsub
    implicit = p[2] == 1.0
    n = int(p[3])
    for c in range(y.shape[0]):
        if implicit:
            sstar = -y[c]
            hj = 1.0
            for j in range(n + 1):
                sstar += hj * z[c, j]
                hj *= h
            s = _solve_sigma(p, n, h, sstar)
            if s == 0.0:
                v = sstar / h ** (n + 1.0)          # set-valued sign: the value that keeps σ⁺ = 0
            else:
                v = p[5] * p[4] * (1.0 if s > 0.0 else -1.0)
            z[c, n] = z[c, n] - h * v
            for i in range(n - 1, -1, -1):
                z[c, i] = z[c, i] - h * _phi(p, i, n, s) + h * z[c, i + 1]
        else:
            for _ in range(nsub):
                s = z[c, 0] - y[c]
                zn_old = z[c, n]
                for i in range(n):
                    z[c, i] = z[c, i] + h * (-_phi(p, i, n, s) + z[c, i + 1])
                sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
                z[c, n] = zn_old - h * p[5] * p[4] * sg
        for i in range(n + 1):
            out[c, i] = z[c, i]


@njit
def levant_reset(z, y0):
    """Start at rest on the first reading: z0 = y0, every derivative 0."""
    for c in range(z.shape[0]):
        z[c, 0] = y0[c]
        for i in range(1, z.shape[1]):
            z[c, i] = 0.0


@dataclass(frozen=True)
class LevantParams:
    """order n (1..5), Lipschitz constant L of f⁽ⁿ⁾ [rad/s^(n+1)], sample period dt [s],
    ``method`` ("explicit" | "implicit"), ``substeps`` (explicit only), λ (default Levant's)."""
    order: int = 2
    lipschitz: float = 50.0
    dt: float = 2e-3
    method: str = "implicit"
    substeps: int = 1
    lambdas: tuple | None = None

    def __post_init__(self):
        if self.order not in LAMBDAS:
            raise ValueError(f"Levant order must be 1..5, got {self.order}")
        if not (math.isfinite(self.lipschitz) and self.lipschitz > 0):
            raise ValueError(f"Levant L must be finite and > 0, got {self.lipschitz}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"Levant dt must be finite and > 0, got {self.dt}")
        if self.method not in LEVANT_METHODS:
            raise ValueError(f"unknown Levant method {self.method!r}; choose from {sorted(LEVANT_METHODS)}")
        if int(self.substeps) != self.substeps or self.substeps < 1 or (self.method == "implicit" and self.substeps != 1):
            raise ValueError(f"Levant substeps must be an integer >= 1 (1 for implicit), got {self.substeps}")
        lam = self.lambdas if self.lambdas is not None else LAMBDAS[self.order]
        if len(lam) != self.order + 1 or not all(math.isfinite(v) and v > 0 for v in lam):
            raise ValueError(f"Levant lambdas must be {self.order + 1} finite numbers > 0, got {lam}")

    def pack(self) -> np.ndarray:
        """The kernel's parameter array [T, substeps, method, order, L, λ_0 ..]."""
        lam = self.lambdas if self.lambdas is not None else LAMBDAS[self.order]
        return np.array([self.dt, float(self.substeps), float(LEVANT_METHODS[self.method]), float(self.order),
                         self.lipschitz, *lam], dtype=float)


class Levant:
    """Thin class over :func:`levant_step` for n channels: ``step(y) -> (velocity, acceleration)``
    (z1, z2; acceleration 0 for order 1); ``estimates`` holds all of z (n, order+1)."""

    def __init__(self, params: LevantParams = LevantParams(), n: int = 2):
        self.params, self.n = params, n
        self.p = params.pack()
        self.z = np.zeros((n, params.order + 1))
        self.estimates = np.zeros_like(self.z)
        self._y = np.zeros(n)

    def reset(self, y0=0.0) -> None:
        """Start at rest at y0 (rad): z0 = y0, every higher derivative 0."""
        levant_reset(self.z, np.broadcast_to(np.asarray(y0, float), (self.n,)).copy())

    def step(self, y):
        """One sample: y (rad, n) in; returns (velocity rad/s, acceleration rad/s², zeros for order 1)."""
        self._y[:] = y
        levant_step(self.p, self.z, self._y, self.estimates)
        acc = self.estimates[:, 2].copy() if self.params.order >= 2 else np.zeros(self.n)
        return self.estimates[:, 1].copy(), acc
