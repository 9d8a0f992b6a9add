"""The ESDS outside its boundary layer: random-input describing function (statistical linearization).

The ESDS nonlinearity is UR²·sat(σ/φ) (paper Eq. 2-3). For a zero-mean Gaussian σ of RMS r·φ
its equivalent gain, relative to the linear slope UR²/φ, is (Gelb & Vander Velde,
*Multiple-Input Describing Functions and Nonlinear System Design*, 1968, ch. 2)

    N(r) = erf(1 / (√2·r))

so the quasi-linear ESDS is the linear one with K = UR²/φ replaced by N·K (UR² → N·UR²).
r depends on N through the closed loop (σ RMS under white quantization noise of RMS q/√12),
so N is found by a damped fixed-point iteration. The sinusoidal-input describing function,
for a limit cycle of amplitude A·φ in σ, is N_s(A) = (2/π)(asin(1/A) + √(1 − 1/A²)/A), A ≥ 1.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.special import erf

from .access import LoopSpec
from .loop import sampled_loop

__all__ = ["random_input_gains", "scaled_esds", "sigma_rows", "sine_input_gain"]


def scaled_esds(spec: LoopSpec, g1, g2) -> LoopSpec:
    """``spec`` with UR² of ESDS stage 1 (2) multiplied by g1 (g2) per joint: the equivalent gains."""
    e1, e2 = spec.esds1, spec.esds2
    return dataclasses.replace(
        spec, esds1=dataclasses.replace(e1, ur2=tuple(np.asarray(e1.ur2) * np.asarray(g1, float))),
        esds2=dataclasses.replace(e2, ur2=tuple(np.asarray(e2.ur2) * np.asarray(g2, float))))


def sigma_rows(spec: LoopSpec) -> slice:
    """Rows of the closed loop's σ/φ outputs (after τ_cmd and δθ)."""
    return slice(2 * spec.n, None)


def random_input_gains(spec: LoopSpec, t: float, noise_rms: float, iters: int = 40, tol: float = 1e-4):
    """Equivalent gains (g1 (n,), g2 (n,)) of the ESDS stages under white encoder noise of RMS
    ``noise_rms`` [rad] at the configuration of time t, and the σ/φ RMS they give. Returns
    (g1, g2, r, loop); r = NaN when the (quasi-)linear loop is unstable."""
    n = spec.n
    dac = spec.kind == "pidac"
    g1, g2 = np.ones(n), np.ones(n)
    lp, r = None, np.full(2 * n, np.nan)
    for _ in range(iters):
        lp = sampled_loop(scaled_esds(spec, g1, g2), t)
        r = lp.h2(sigma_rows(spec), slice(0, n)) * noise_rms
        if not np.all(np.isfinite(r)):
            return g1, g2, np.full(2 * n, np.nan), lp
        n1 = erf(1.0 / (math.sqrt(2.0) * np.maximum(r[:n], 1e-12)))
        n2 = erf(1.0 / (math.sqrt(2.0) * np.maximum(r[n:], 1e-12))) if dac else np.ones(n)
        new1, new2 = 0.5 * (g1 + n1), 0.5 * (g2 + n2)
        done = max(np.max(np.abs(new1 - g1)), np.max(np.abs(new2 - g2))) < tol
        g1, g2 = new1, new2
        if done:
            break
    return g1, g2, r, lp


def sine_input_gain(A: float) -> float:
    """N_s(A) of sat for a sine of amplitude A (in units of φ): 1 for A ≤ 1."""
    if A <= 1.0:
        return 1.0
    return (2.0 / math.pi) * (math.asin(1.0 / A) + math.sqrt(1.0 - 1.0 / A**2) / A)
