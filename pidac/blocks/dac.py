"""Digital acceleration control (DAC) and the readings of the paper's Eq. 1.

Eq. 1 as printed:

    τ(kT⁺) = τ(kT⁻) + M(θ)·{θ̈_d - θ̈} + Kp·e + Kd·ė + Ki·∫e

with θ̈ = θ̈_e (ESDS acceleration) and a first-order low-pass filter "on the input torque".
The paper leaves three things open; each is a named option (``memory``, ``lpf_position``):

- ``memory`` — what τ(kT⁻) is:
    ``"applied"``  : the whole torque actually sent in the previous sample (default),
    ``"prefilter"``: the previous value at the filter's input,
    ``"dac"``      : only the previous DAC part (so the PID terms do not accumulate).
- ``lpf_position`` — where the 4 Hz filter acts, with a = M(θ̈_d - θ̈_e), m = memory, u = PID:
    ``"dac-path"`` (default): d = LPF[m + a],  τ = d + u
    ``"whole"``             : d = m + a,        τ = LPF[d + u]
    ``"none"``              : d = m + a,        τ = d + u

Of the nine combinations only ``applied`` + ``dac-path`` tracks well (``pidac reproduce``
measures every one, report §3), i.e. τ(k) = LPF[τ(k-1) + M̂(θ̈_d - θ̈_e)] + Kp e + Kd ė + Ki ∫e;
its memory then acts as integral action on the PID output.

DAC is a form of time-delay control / incremental nonlinear dynamic inversion: the memory
term stands for everything the model M θ̈ does not explain.
"""
from __future__ import annotations

from .._jit import njit
from ..blocks.filters import lpf_step

__all__ = ["MEMORY_CODES", "LPF_POSITION_CODES", "dac_compose"]

MEMORY_CODES = {"applied": 0, "prefilter": 1, "dac": 2}
LPF_POSITION_CODES = {"dac-path": 0, "whole": 1, "none": 2}


@njit
def dac_compose(memory, lpf_pos, M, ddq_d, ddq_e, u_pid, lpf_p, lpf_z, mem, tmp, tau):
    """Eq. 1 under the chosen reading.

    M (2, 2); ddq_d, ddq_e, u_pid (2,); mem (6,) = [τ_applied(k-1), v(k-1), d(k-1)] (v: the
    filter's input, d: the DAC part), updated here except τ_applied, which the caller stores
    after saturation; tmp (2, 2) scratch; result in tau (2,).
    """
    off = 0 if memory == 0 else (2 if memory == 1 else 4)
    for j in range(2):
        a = M[j, 0] * (ddq_d[0] - ddq_e[0]) + M[j, 1] * (ddq_d[1] - ddq_e[1])
        tmp[0, j] = mem[off + j] + a              # m + a
    if lpf_pos == 0:
        lpf_step(lpf_p, lpf_z, tmp[0], tmp[1])    # d = LPF[m + a]
        for j in range(2):
            mem[2 + j] = tmp[0, j]
            mem[4 + j] = tmp[1, j]
            tau[j] = tmp[1, j] + u_pid[j]
    else:
        for j in range(2):
            mem[4 + j] = tmp[0, j]
            tmp[0, j] += u_pid[j]                 # v = d + u
            mem[2 + j] = tmp[0, j]
        if lpf_pos == 1:
            lpf_step(lpf_p, lpf_z, tmp[0], tau)
        else:
            for j in range(2):
                tau[j] = tmp[0, j]
