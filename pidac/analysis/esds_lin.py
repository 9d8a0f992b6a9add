"""The ESDS (paper Eq. 2-3) inside its boundary layer, exactly as discretized by the kernel.

Inside the layer sat(σ) = σ, so with K = UR²/φ one sub-step h = T/N of
:func:`pidac.blocks.esds.esds_step`, y held over the sample, is linear:

    euler:          x1 ← x1 + h·x2,          x2 ← x2 + h·(-K(S(x1 - y) + x2))   (old state)
                    A_h = [[1, h], [-hKS, 1 - hK]],               B_h = [0, hKS]
    semi-implicit:  x2 first, then x1 ← x1 + h·x2(new)
                    A_h = [[1 - h²KS, h(1 - hK)], [-hKS, 1 - hK]], B_h = [h²KS, hKS]

Lifted over the N sub-steps of one sample: A_d = A_hᴺ, B_d = Σ_{i<N} A_hⁱ B_h, and the block
returns x2 *after* the update: out(k) = C(A_d x(k) + B_d y(k)), C = [0, 1]. Its z-domain
transfer function is out/y = z·C (zI - A_d)⁻¹ B_d (the one ``tests/test_esds.py`` checks
against the kernel). The boundary-layer variable before the sample, σ(k)/φ with
σ = S(x1 - y) + x2, tells whether the kernel stays in this linear region.
Units: y in rad (stage 1) or rad/s (stage 2); K [1/s], S [1/s].
"""
from __future__ import annotations

import numpy as np

from .access import ESDSStage

__all__ = ["esds_frequency_response", "esds_sample", "esds_substep", "stage_matrices"]


def esds_substep(K: float, S: float, h: float, method: str) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, B_h) of one linear sub-step (module docstring)."""
    if method == "euler":
        return np.array([[1.0, h], [-h * K * S, 1.0 - h * K]]), np.array([0.0, h * K * S])
    if method == "semi-implicit":
        return (np.array([[1.0 - h * h * K * S, h * (1.0 - h * K)], [-h * K * S, 1.0 - h * K]]),
                np.array([h * h * K * S, h * K * S]))
    raise ValueError(f"unknown ESDS method {method!r}; choose 'euler' or 'semi-implicit'")


def esds_sample(ur2: float, s: float, phi: float, dt: float, substeps: int = 1,
                method: str = "euler") -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of one sample T = dt of one channel: x(k+1) = A_d x(k) + B_d y(k)."""
    A, B = esds_substep(ur2 / phi, s, dt / substeps, method)
    Ad, Bd = np.eye(2), np.zeros(2)
    for _ in range(int(substeps)):
        Ad, Bd = A @ Ad, A @ Bd + B
    return Ad, Bd


def stage_matrices(stage: ESDSStage, dt: float, n: int):
    """One ESDS stage over n channels, state [x1_0..x1_{n-1}, x2_0..x2_{n-1}] (the kernel's layout).

    Returns (A, B, C_out, D_out, C_sig, D_sig): x⁺ = A x + B y, out = C_out x + D_out y (x2
    after the update), σ/φ = C_sig x + D_sig y (before it), all per channel (block diagonal).
    """
    A, B = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n))
    Co, Do = np.zeros((n, 2 * n)), np.zeros((n, n))
    Cs, Ds = np.zeros((n, 2 * n)), np.zeros((n, n))
    for j in range(n):
        Ad, Bd = esds_sample(stage.ur2[j], stage.s[j], stage.phi[j], dt, stage.substeps, stage.method)
        idx = (j, n + j)
        A[np.ix_(idx, idx)] = Ad
        B[idx, j] = Bd
        Co[j, idx] = Ad[1]
        Do[j, j] = Bd[1]
        Cs[j, j], Cs[j, n + j] = stage.s[j] / stage.phi[j], 1.0 / stage.phi[j]
        Ds[j, j] = -stage.s[j] / stage.phi[j]
    return A, B, Co, Do, Cs, Ds


def esds_frequency_response(ur2, s, phi, dt, f_hz, substeps=1, method="euler") -> np.ndarray:
    """out/y at the frequencies ``f_hz`` (Hz), complex: z·C(zI - A_d)⁻¹B_d, z = e^{j2πfT}."""
    Ad, Bd = esds_sample(ur2, s, phi, dt, substeps, method)
    z = np.exp(2j * np.pi * np.asarray(f_hz, float) * dt)
    out = np.empty(z.shape, complex)
    for i, zi in enumerate(z.ravel()):
        out.ravel()[i] = zi * np.linalg.solve(zi * np.eye(2) - Ad, Bd)[1]
    return out
