"""Reference trajectories θ_d(t) with analytic θ̇_d, θ̈_d.

- The paper's task (Sec. 4): θ_d,j(t) = A·sin(2π t / P), A = 0.7 rad, P = 5 s, both joints.
- Optional identification phase (not in the paper) for t < t_id: a distinct multi-sine per
  joint, θ_d,j = w(t)·Σ_i a_ij sin(ω_ij t + φ_ij), faded in and out by the smooth window
  w(t) (quintic smoothstep over ``fade`` seconds at each end), so θ_d, θ̇_d, θ̈_d are continuous
  at 0 and at t_id; afterwards the task starts at phase 0: θ_d = A·sin(2π (t - t_id)/P).

Parameter pack: [A, P, t_id, fade, n_comp, a(2·n_comp), ω(2·n_comp), φ(2·n_comp)], joint-major.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit

__all__ = ["reference_into", "pack_reference", "default_multisine"]


@njit
def _window(t, t_id, fade):
    """Quintic smoothstep up over [0, fade], down over [t_id - fade, t_id]: (w, w', w'')."""
    if t <= 0.0 or t >= t_id:
        return 0.0, 0.0, 0.0
    sgn = 1.0
    if t < fade:
        u = t / fade
    elif t > t_id - fade:
        u = (t_id - t) / fade
        sgn = -1.0
    else:
        return 1.0, 0.0, 0.0
    w = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    dw = 30.0 * u * u * (1.0 - u) * (1.0 - u) / fade * sgn
    ddw = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (fade * fade)
    return w, dw, ddw


@njit
def reference_into(rp, t, out):
    """out (3, 2) = [θ_d, θ̇_d, θ̈_d] at time t."""
    A, P, t_id, fade = rp[0], rp[1], rp[2], rp[3]
    nc = int(rp[4])
    if t < t_id:
        w, dw, ddw = _window(t, t_id, fade)
        for j in range(2):
            s = 0.0
            ds = 0.0
            dds = 0.0
            for i in range(nc):
                a = rp[5 + j * nc + i]
                om = rp[5 + 2 * nc + j * nc + i]
                ph = rp[5 + 4 * nc + j * nc + i]
                sn = math.sin(om * t + ph)
                cs = math.cos(om * t + ph)
                s += a * sn
                ds += a * om * cs
                dds -= a * om * om * sn
            out[0, j] = w * s
            out[1, j] = dw * s + w * ds
            out[2, j] = ddw * s + 2.0 * dw * ds + w * dds
    else:
        om = 2.0 * math.pi / P
        tt = t - t_id
        sn = math.sin(om * tt)         # the same sine on both joints: evaluate it once
        cs = math.cos(om * tt)
        for j in range(2):
            out[0, j] = A * sn
            out[1, j] = A * om * cs
            out[2, j] = -A * om * om * sn


def default_multisine(amplitude: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A distinct multi-sine per joint (amplitudes a, angular frequencies ω, phases φ), shape (2, 4).

    Frequencies 0.3-2.1 Hz, different per joint so joint accelerations are not collinear;
    Schroeder-like phases keep the peak near ``amplitude`` rad, inside the arm's range.
    """
    f = np.array([[0.31, 0.73, 1.27, 1.93], [0.43, 0.97, 1.51, 2.11]])
    a = np.full((2, 4), amplitude / 4 * 1.6)
    k = np.arange(4)
    phi = np.vstack([-np.pi * k * (k + 1) / 4, -np.pi * k * (k + 1) / 4 + 0.5])
    return a, 2 * np.pi * f, phi


def pack_reference(amplitude: float = 0.7, period: float = 5.0, t_id: float = 0.0,
                   fade: float = 0.5, multisine=None) -> np.ndarray:
    if multisine is None:
        multisine = default_multisine()
    a, om, ph = (np.asarray(m, dtype=float) for m in multisine)
    nc = a.shape[1]
    return np.concatenate(([amplitude, period, t_id, fade, float(nc)],
                           a.ravel(), om.ravel(), ph.ravel()))
