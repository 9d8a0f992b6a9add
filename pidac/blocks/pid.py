"""PID on a supplied error rate, with integral clamping and conditional-integration anti-windup.

Per joint, at sample k (paper Eq. 1, last three terms):

    I(k)  = clamp(I(k-1) + T·e(k), ±I_max)          (``integral="time"``: ∫e dt, rectangle rule)
    I(k)  = clamp(I(k-1) + e(k),   ±I_max)          (``integral="sum"``: Σe over samples)
    u(k)  = Kp·e(k) + Ki·I(k) + Kd·ė(k)

ė is supplied by the caller (θ̇_d - θ̇_e with the ESDS velocity), never differenced here.
Anti-windup (conditional integration): if u(k) exceeds ±u_max the output is clipped and the
integration of this sample is undone when it pushed further into saturation.
I_max and u_max = inf give the paper's plain PID.

Parameter pack (n joints): [T, integral_mode, Kp(n), Ki(n), Kd(n), I_max(n), u_max(n)];
state: I (n).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit

__all__ = ["PIDParams", "PID", "pid_step", "PAPER_PID"]

INTEGRAL_MODES = {"time": 0, "sum": 1}


@njit
def pid_step(p, I, e, de, out):
    """One PID sample for every joint; I in place; returns True if any output saturated."""
    n = e.shape[0]
    dt = p[0]
    scale = dt if p[1] == 0.0 else 1.0
    sat = False
    for j in range(n):
        kp, ki, kd = p[2 + j], p[2 + n + j], p[2 + 2 * n + j]
        imax, umax = p[2 + 3 * n + j], p[2 + 4 * n + j]
        i_old = I[j]
        i_new = min(max(i_old + scale * e[j], -imax), imax)
        u = kp * e[j] + ki * i_new + kd * de[j]
        if u > umax or u < -umax:
            sat = True
            lim = umax if u > 0 else -umax
            # undo the integration that pushed the output further into the limit
            if (ki * (i_new - i_old)) * lim > 0.0:
                i_new = i_old
            u = lim
        I[j] = i_new
        out[j] = u
    return sat


def _vec(v, n, name, positive=False):
    a = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    if np.any(np.isnan(a)) or np.any(a < 0) or (positive and np.any(a <= 0)):
        raise ValueError(f"PID {name} must be {'> 0' if positive else '>= 0'}, got {v}")
    return a


@dataclass(frozen=True)
class PIDParams:
    """Gains (Table 2: Kp = Kd = 1.5, Ki = 0.05, diagonal), limits and the integral's meaning."""
    kp: float | tuple = 1.5
    ki: float | tuple = 0.05
    kd: float | tuple = 1.5
    dt: float = 2e-3
    integral_limit: float | tuple = math.inf
    output_limit: float | tuple = math.inf
    integral: str = "time"

    def __post_init__(self):
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"PID dt must be finite and > 0, got {self.dt}")
        if self.integral not in INTEGRAL_MODES:
            raise ValueError(f"PID integral must be one of {sorted(INTEGRAL_MODES)}, got {self.integral!r}")
        for name in ("kp", "ki", "kd"):
            if not np.all(np.isfinite(np.asarray(getattr(self, name), float))):
                raise ValueError(f"PID {name} must be finite, got {getattr(self, name)}")

    def pack(self, n: int = 2) -> np.ndarray:
        """The kernel's parameter array for n joints: [T, integral mode, kp.., ki.., kd.., integral limit..,
        output limit..]."""
        return np.concatenate(([self.dt, float(INTEGRAL_MODES[self.integral])],
                               _vec(self.kp, n, "kp"), _vec(self.ki, n, "ki"), _vec(self.kd, n, "kd"),
                               _vec(self.integral_limit, n, "integral_limit", True),
                               _vec(self.output_limit, n, "output_limit", True)))


PAPER_PID = PIDParams()


class PID:
    """Thin class over :func:`pid_step`: ``step(e, de) -> u``."""

    def __init__(self, params: PIDParams = PAPER_PID, n: int = 2):
        self.params, self.n = params, n
        self.p = params.pack(n)
        self.I = np.zeros(n)
        self._e, self._de, self._u = np.zeros(n), np.zeros(n), np.zeros(n)
        self.saturated = False

    def reset(self) -> None:
        """Clear the integral."""
        self.I[:] = 0.0

    def step(self, e, de) -> np.ndarray:
        """One sample: error e (rad) and its rate de (rad/s) in; returns u = Kp·e + Ki·∫e + Kd·ė (N·m), with
        the clamps; ``saturated`` tells whether the output limit held it."""
        self._e[:] = e
        self._de[:] = de
        self.saturated = bool(pid_step(self.p, self.I, self._e, self._de, self._u))
        return self._u.copy()
