"""The controller of one sample (paper Eq. 1-3, Fig. 2) as a linear state-space map.

With the ESDS inside its boundary layer (:mod:`pidac.analysis.esds_lin`), no saturation and
M̂ frozen at the configuration q0, one call of the controller is linear in its state x_c and
its inputs w = [θ_m, θ_d, θ̇_d, a_ff] (n each; a_ff = M̂(θ_d) θ̈_d, the DAC's reference
acceleration term):

    ESDS 1: θ̇_e = out₁(θ_m);  ESDS 2: θ̈_e = out₂(θ̇_e)
    e = θ_d − θ_m,  ė = θ̇_d − θ̇_e
    I(k) = I(k−1) + s·e(k)   (s = T for ``integral="time"``, 1 for ``"sum"``)
    u = Kp e + Ki I(k) + Kd ė
    a = a_ff − M̂(q0) θ̈_e
    m = τ(k−1) (memory "applied"), v(k−1) ("prefilter", the filter's previous input) or
        d(k−1) ("dac", the previous DAC part)
    "dac-path": d = LPF[m + a], v = m + a, τ = d + u
    "whole":    d = m + a, v = d + u, τ = LPF[v];   "none": τ = v
    PID (``kind="pid"``): τ = u (or LPF[u] with "whole")

as in :func:`pidac.blocks.dac.dac_compose`; LPF = the first-order Butterworth section of
:class:`pidac.blocks.filters.LowPassParams` (y = b0 u + z, z ← b1 u − a1 y). The memory's
τ(k−1) is the controller's own previous command (the delay sits after it, in the actuator).
The term ∂M̂/∂θ2·θ̈_d·δθ_m2 is left out: at most J3·θ̈_d,max ≈ 0.008 N m/rad, under 1 % of
the gravity stiffness.

Returns (A, B, C, D) with x_c⁺ = A x_c + B w, τ = C x_c + D w, and the ESDS boundary-layer
outputs σ/φ of both stages (rows C_sig, D_sig) for the linear-region check. Units: SI.
"""
from __future__ import annotations

import numpy as np

from ..blocks.filters import LowPassParams
from .access import LoopSpec
from .esds_lin import stage_matrices

__all__ = ["ControllerLTI", "controller_matrices"]


class ControllerLTI:
    """(A, B, C, D) and the σ/φ outputs (C_sig, D_sig) of the linear controller; inputs
    w = [θ_m, θ_d, θ̇_d, a_ff] (4n), state names in ``states``."""

    def __init__(self, A, B, C, D, C_sig, D_sig, states):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.C_sig, self.D_sig = C_sig, D_sig
        self.states = states


def controller_matrices(spec: LoopSpec, Mhat: np.ndarray) -> ControllerLTI:
    """The linear controller of ``spec`` with M̂ = ``Mhat`` (n, n) (module docstring)."""
    n, T = spec.n, spec.dt
    dac = spec.kind == "pidac"
    names = ["esds1"] * 2 * n + ["integral"] * n
    if dac:
        names += ["esds2"] * 2 * n
    uses_lpf = spec.lpf_position == "whole" or (dac and spec.lpf_position == "dac-path")
    if uses_lpf:
        names += ["lpf"] * n
    if dac:
        names += ["tau_prev"] * n + ["v_prev"] * n + ["d_prev"] * n
    nx, nw = len(names), 4 * n
    off = {}
    for i, nm in enumerate(names):
        off.setdefault(nm, i)

    def st(name, size):          # coefficient rows of a state block w.r.t. [x; w]
        m = np.zeros((size, nx + nw))
        m[:, off[name]:off[name] + size] = np.eye(size)
        return m

    def inp(k):                  # k-th input block (0 θ_m, 1 θ_d, 2 θ̇_d, 3 a_ff)
        m = np.zeros((n, nx + nw))
        m[:, nx + k * n:nx + (k + 1) * n] = np.eye(n)
        return m

    new = {}
    A1, B1, Co1, Do1, Cs1, Ds1 = stage_matrices(spec.esds1, T, n)
    x1, qm = st("esds1", 2 * n), inp(0)
    new["esds1"] = A1 @ x1 + B1 @ qm
    vel = Co1 @ x1 + Do1 @ qm
    sig = [Cs1 @ x1 + Ds1 @ qm]
    e = inp(1) - qm
    de = inp(2) - vel
    s_int = T if spec.integral == "time" else 1.0
    new["integral"] = st("integral", n) + s_int * e
    kp, ki, kd = (np.diag(v) for v in (spec.kp, spec.ki, spec.kd))
    u = kp @ e + ki @ new["integral"] + kd @ de
    b0, b1, a1 = LowPassParams(spec.lpf_cutoff_hz, T).pack() if uses_lpf else (1.0, 0.0, 0.0)

    def lpf(x_in):
        y = b0 * x_in + st("lpf", n)
        new["lpf"] = b1 * x_in - a1 * y
        return y

    if not dac:
        tau = lpf(u) if spec.lpf_position == "whole" else u
    else:
        A2, B2, Co2, Do2, Cs2, Ds2 = stage_matrices(spec.esds2, T, n)
        x2 = st("esds2", 2 * n)
        new["esds2"] = A2 @ x2 + B2 @ vel
        acc = Co2 @ x2 + Do2 @ vel
        sig.append(Cs2 @ x2 + Ds2 @ vel)
        a = inp(3) - np.asarray(Mhat, float) @ acc
        m = st({"applied": "tau_prev", "prefilter": "v_prev", "dac": "d_prev"}[spec.memory], n)
        if spec.lpf_position == "dac-path":
            d = lpf(m + a)
            new["v_prev"], new["d_prev"] = m + a, d
            tau = d + u
        else:
            new["d_prev"] = m + a
            new["v_prev"] = m + a + u
            tau = lpf(new["v_prev"]) if spec.lpf_position == "whole" else new["v_prev"]
        new["tau_prev"] = tau
    rows = np.zeros((nx, nx + nw))
    for nm in dict.fromkeys(names):
        k = names.count(nm)
        rows[off[nm]:off[nm] + k] = new[nm]
    sig = np.vstack(sig)
    return ControllerLTI(rows[:, :nx], rows[:, nx:], tau[:, :nx], tau[:, nx:], sig[:, :nx], sig[:, nx:],
                         tuple(names))
