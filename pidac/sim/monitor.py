"""Per-sample checks inside the compiled loop, in place of logging (the soak's observer).

At every sample :func:`monitor_sample` checks, without allocating:

- finiteness of the applied torque, σ̂ and every entry of P (and, after the plant step, the
  plant state; counted, the first sample kept);
- symmetry of P: max |P_ij - P_ji| (the RLS writes both halves with one value, so anything
  above 0 is a bug);
- positive definiteness of P: a Cholesky factorization must succeed; its smallest pivot² is
  tracked (a lower-bound proxy, not the eigenvalue);
- the tracking error on the true angles: max |e|, Σe² and the window maximum per joint;
- counts of the flags: saturated, M̂ not positive definite, input faults
  (:data:`pidac.control.flags.INPUT_FAULTS`, the same set ``SimResult.summary`` counts).
"""
from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np

from .._jit import njit
from ..flags import INPUT_FAULTS, Flag

__all__ = ["Monitor", "ST", "new_monitor", "monitor_sample", "monitor_state"]

#: indices of the monitor's scalar state ``st``: non-finite count and first sample, P asymmetry,
#: P not positive definite (count, first), smallest pivot², OR of the flags, counts of saturation,
#: input faults and M̂ not positive definite, samples seen
ST = enum.IntEnum("ST", [(k, i) for i, k in enumerate((
    "NONFINITE", "FIRST_NONFINITE", "ASYM", "PDFAIL", "FIRST_PDFAIL", "MINPIV", "FLAGS", "NSAT",
    "NFAULT", "NMHAT", "N"))])
_INPUT, _SAT, _MHAT = int(INPUT_FAULTS), int(Flag.SATURATED), int(Flag.MHAT_NOT_PD)


class Monitor(NamedTuple):
    """The checks' accumulators; ``st`` empty means no monitoring."""
    st: np.ndarray      # (len(ST),) counters and extremes
    emax: np.ndarray    # (n,) max |e|
    esq: np.ndarray     # (n,) Σ e²
    wmax: np.ndarray    # (n,) max |e| in the current window (reset by the caller)
    L: np.ndarray       # (p, p) Cholesky scratch


def new_monitor(n: int, p: int, enabled: bool = True) -> Monitor:
    """A fresh monitor for n joints and p parameters (empty arrays if not ``enabled``)."""
    st = np.zeros(len(ST) if enabled else 0)
    if enabled:
        st[ST.MINPIV] = math.inf
    return Monitor(st, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((p, p)))


@njit
def _chol_min_pivot(P, L):
    """Cholesky of the symmetric P into L; returns the smallest pivot² (<= 0: not PD)."""
    n = P.shape[0]
    piv = math.inf
    for i in range(n):
        for j in range(i + 1):
            acc = P[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:          # also catches NaN
                    return acc if acc == acc else -math.inf
                piv = min(piv, acc)
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return piv


@njit
def monitor_sample(mon, k, flags, ref, q_true, tau, sigma, P):
    """Checks before the plant step; returns True if something was not finite."""
    st = mon.st
    st[ST.N] += 1.0
    st[ST.FLAGS] = float(int(st[ST.FLAGS]) | flags)
    if flags & _SAT:
        st[ST.NSAT] += 1.0
    if flags & _MHAT:
        st[ST.NMHAT] += 1.0
    if flags & _INPUT:
        st[ST.NFAULT] += 1.0
    n = tau.shape[0]
    bad = False
    for j in range(n):
        e = ref[0, j] - q_true[j]
        a = abs(e)
        mon.emax[j] = max(mon.emax[j], a)
        mon.wmax[j] = max(mon.wmax[j], a)
        mon.esq[j] += e * e
        if not math.isfinite(tau[j]):
            bad = True
    p = sigma.shape[0]
    for i in range(p):
        if not math.isfinite(sigma[i]):
            bad = True
    asym = 0.0
    for i in range(p):
        for j in range(p):
            if not math.isfinite(P[i, j]):
                bad = True
            asym = max(asym, abs(P[i, j] - P[j, i]))
    if asym > st[ST.ASYM] or asym != asym:
        st[ST.ASYM] = asym if asym == asym else math.inf
    piv = _chol_min_pivot(P, mon.L)
    if not piv > 0.0:
        if st[ST.PDFAIL] == 0.0:
            st[ST.FIRST_PDFAIL] = k
        st[ST.PDFAIL] += 1.0
    elif piv < st[ST.MINPIV]:
        st[ST.MINPIV] = piv
    return bad


@njit
def monitor_nonfinite(mon, k):
    """Count a sample with a non-finite value."""
    if mon.st[ST.NONFINITE] == 0.0:
        mon.st[ST.FIRST_NONFINITE] = k
    mon.st[ST.NONFINITE] += 1.0


def monitor_state(mon: Monitor) -> dict:
    """The accumulators by name (Python values)."""
    return {k.lower(): float(mon.st[v]) for k, v in ST.__members__.items()}
