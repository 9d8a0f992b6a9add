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

__all__ = ["MEMORIES", "LPF_POSITIONS", "MEMORY_CODES", "LPF_POSITION_CODES", "dac_compose"]

MEMORIES = ("applied", "prefilter", "dac")
LPF_POSITIONS = ("dac-path", "whole", "none")
MEMORY_CODES = {k: i for i, k in enumerate(MEMORIES)}
LPF_POSITION_CODES = {k: i for i, k in enumerate(LPF_POSITIONS)}


@njit
def dac_compose(memory, lpf_pos, M, ddq_d, ddq_e, u_pid, lpf_p, lpf_z, mem, tmp, tau):
    """Eq. 1 under the chosen reading, for n joints.

    M (n, n); ddq_d, ddq_e, u_pid (n,); mem (3, n) rows = [τ_applied(k-1), v(k-1), d(k-1)]
    (v: the filter's input, d: the DAC part), updated here except τ_applied, which the caller
    stores after saturation; tmp (2, n) scratch; result in tau (n,) [N m].
    """
    n = tau.shape[0]
    row = memory                                  # applied 0, prefilter 1 (v), dac 2 (d)
    for j in range(n):
        a = M[j, 0] * (ddq_d[0] - ddq_e[0])
        for k in range(1, n):
            a += M[j, k] * (ddq_d[k] - ddq_e[k])
        tmp[0, j] = mem[row, j] + a               # m + a
    if lpf_pos == 0:
        lpf_step(lpf_p, lpf_z, tmp[0], tmp[1])    # d = LPF[m + a]
        for j in range(n):
            mem[1, j] = tmp[0, j]
            mem[2, j] = tmp[1, j]
            tau[j] = tmp[1, j] + u_pid[j]
    else:
        for j in range(n):
            mem[2, j] = tmp[0, j]
            tmp[0, j] += u_pid[j]                 # v = d + u
            mem[1, j] = tmp[0, j]
        if lpf_pos == 1:
            lpf_step(lpf_p, lpf_z, tmp[0], tau)
        else:
            for j in range(n):
                tau[j] = tmp[0, j]
