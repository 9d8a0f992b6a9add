"""The controller's packed parameters and state: named tuples of arrays, sized for n joints, p parameters.

The compiled kernels take :class:`CtlParams` (read-only) and :class:`CtlState` (updated in
place); the entry kernel unpacks them once and hands each phase the arrays it needs (a numba
tuple passed on to another function costs a reference-count update per member, which at this
size is more than the controller's arithmetic). The scalar options are one float array ``cfg`` whose
indices :class:`C` are generated from the declared options, so adding an option to
:class:`~pidac.control.config.ControllerConfig` needs no index written by hand.

:func:`flatten` puts every array of a tuple into one buffer and remakes the fields as views
into it: the Python entry point unboxes two buffers instead of about thirty arrays, and
:func:`flat_views` carves the fields back out of them in compiled code.
"""
from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np

from .._jit import carve, njit
from ..blocks.online_id import ID_STATE
from ..blocks.rls import workspace_rows
from ..params import code
from .config import ControllerConfig

__all__ = ["CtlParams", "CtlState", "C", "W", "MISC", "PV", "JV", "RG", "PS", "pack_config", "fresh_state",
           "flatten"]

# Scalar options the kernels read, in this order (all from ControllerConfig).
_SCALARS = ("kind", "mass_matrix", "mass_scale", "mhat_fallback", "memory", "lpf_position",
            "feedforward", "glitch_threshold", "glitch_resync", "angle_limit", "encoder_resolution",
            "encoder_rounding", "feedforward_at", "differentiator", "stale_detect", "stale_counts",
            "stale_follow", "stale_error", "stale_limit", "stale_action", "stale_resume", "sample_time")
#: indices into ``cfg``
C = enum.IntEnum("C", [(k.upper(), i) for i, k in enumerate(_SCALARS)])
#: rows of the (len(W), n) per-joint array ``work``: signals of the sample, the blocks' per-joint
#: state (integral, low-pass, DAC memory, last readings, the stale check's Q_RAW .. E0 of
#: :mod:`pidac.control.phases`) and scratch
W = enum.IntEnum("W", [(k, i) for i, k in enumerate((
    "QM", "VEL", "ACC", "E", "DE", "U", "TAU", "IOLD", "TAU_ID", "TMP0", "TMP1", "FF", "SAVE_Z",
    "SAVE_V", "SAVE_D", "QF", "DQF", "DDQF", "UIN", "MEM0",
    "INTEGRAL", "LPF", "Q_PREV", "CAND", "FF_PREV", "MEM_APPLIED", "MEM_V", "MEM_D", "ARM_TRUE",
    "REF0", "REF1", "REF2", "Q_RAW", "N_SAME", "V0", "SD", "E0",
    "SNAP_INTEGRAL", "SNAP_LPF", "SNAP_MEM_APPLIED", "SNAP_MEM_V", "SNAP_MEM_D"))])
#: the controller's own scalar state; STALE: 0 fresh, 1 riding through a stale reading, 2 the
#: safe output; N_STALE: samples predicted so far; N_SAME: consecutive samples with no joint's
#: reading changed; N_RUN: samples since the (re)start
MISC = enum.IntEnum("MISC", [("INIT", 0), ("N_GLITCH", 1), ("AMAX", 2), ("STALE", 3), ("N_STALE", 4),
                             ("N_SAME", 5), ("N_RUN", 6)])


#: rows of CtlParams.pvec (p,) per row
PV = enum.IntEnum("PV", [("NOM", 0), ("SIG0", 1), ("PDIR", 2), ("FMASK", 3)])
#: rows of CtlParams.jvec (n,) per row
JV = enum.IntEnum("JV", [("ARM", 0), ("TLIM", 1), ("FVISC", 2), ("FCOUL", 3)])
#: rows of CtlState.regs (n, p) per row
RG = enum.IntEnum("RG", [("LAM", 0), ("YS", 1), ("YS_F", 2)])
#: rows of CtlState.psc (p,) per row
PS = enum.IntEnum("PS", [("TMP", 0), ("TRUE", 1)])


class CtlParams(NamedTuple):
    """Packed, read-only parameters of one controller (n joints, p model parameters)."""
    cfg: np.ndarray        # (len(C),) scalar options
    idc: np.ndarray        # identifier options (IdentificationConfig.pack)
    esds_v: np.ndarray     # ESDS stage 1 (angle → velocity) pack
    esds_a: np.ndarray     # ESDS stage 2 (velocity → acceleration) pack
    pid: np.ndarray        # PIDParams pack
    lpf: np.ndarray        # (3,) low-pass section
    svf: np.ndarray        # (5, 4) state-variable filter: rows 0-3 A_d, row 4 B_d
    pvec: np.ndarray       # (len(PV), p): nominal σ, σ0 (restart value), ∂σ/∂m of the payload, friction mask
    jvec: np.ndarray       # (len(JV), n): known rotor inertia [kg m²], torque limit [N m] (inf: none),
                           # index in σ of each joint's viscous and Coulomb coefficient
    dif: np.ndarray        # the pack of a differentiator other than the ESDS (else empty)


class CtlState(NamedTuple):
    """The controller's state, updated in place by the kernels. Per-joint vectors are rows of
    ``work`` (:class:`W`): the integral, the low-pass state, the DAC memory τ_applied(k-1),
    v(k-1), d(k-1) (rows MEM_APPLIED..MEM_D), the last readings, the reference (REF0..REF2)."""
    esds: np.ndarray       # (2, 2n) ESDS stage 1, stage 2 states
    sigma: np.ndarray      # (p,) current estimate σ̂
    P: np.ndarray          # (p, p) RLS covariance
    rls_w: np.ndarray      # (workspace_rows(p, n), n) RLS workspace
    svf: np.ndarray        # (2n + n·p, 4) state-variable filter channels: θ, τ, static columns of Λ
    id_ms: np.ndarray      # (len(ID_STATE),) identifier scalars
    misc: np.ndarray       # (len(MISC),) controller scalars
    work: np.ndarray       # (len(W), n) per-joint rows
    regs: np.ndarray       # (len(RG), n, p): Λ of this sample, static columns at θ_m and filtered
    M: np.ndarray          # (n, n) M for the DAC term
    psc: np.ndarray        # (len(PS), p): scratch, and the true σ the oracle mass options see
    dif: np.ndarray        # (2n, 6): a non-ESDS differentiator's state (rows 0..n-1) and output


def pack_config(cfg: ControllerConfig, dt: float) -> np.ndarray:
    """The scalar options as floats, choices as their codes (indices :class:`C`); the sample
    period dt [s] as ``sample_time``."""
    out = np.zeros(len(C))
    for name in _SCALARS:
        if name == "sample_time":
            out[C.SAMPLE_TIME] = float(dt)
            continue
        if name == "feedforward_at":
            out[C.FEEDFORWARD_AT] = code(cfg.identification, name)
            continue
        v = getattr(cfg, name)
        out[C[name.upper()]] = code(cfg, name) if isinstance(v, str) else float(v)
    return out


def fresh_state(n: int, p: int, sigma0: np.ndarray, p0: float) -> CtlState:
    """A controller at rest: everything zero but σ̂ = σ0, P = p0·I."""
    z = np.zeros
    return CtlState(esds=z((2, 2 * n)), sigma=np.array(sigma0, dtype=float), P=p0 * np.eye(p),
                    rls_w=z((workspace_rows(p, n), n)), svf=z((2 * n + n * p, 4)), id_ms=z(len(ID_STATE)),
                    misc=z(len(MISC)), work=z((len(W), n)), regs=z((len(RG), n, p)), M=z((n, n)),
                    psc=z((len(PS), p)), dif=z((2 * n, 6)))


def flatten(tup):
    """(buffer, the tuple remade with views into it, offsets (len + 1,) int64)."""
    arrays = list(tup)
    sizes = [a.size for a in arrays]
    off = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    buf = np.empty(int(off[-1]))
    views = []
    for a, o in zip(arrays, off[:-1]):
        v = buf[o:o + a.size].reshape(a.shape)
        v[...] = a
        views.append(v)
    return buf, type(tup)(*views), off


_N_PV, _N_JV, _N_RG, _N_PS = len(PV), len(JV), len(RG), len(PS)     # compile-time constants


@njit(inline="always")
def flat_views(pb, lp, sb, ls, dims):
    """The CtlParams and CtlState fields, in order, carved out of the buffers pb, sb that
    :func:`flatten` made (offsets lp, ls; dims = n, p, svf rows, work rows), as two tuples.
    For compiled callers only: the arrays are borrowed (:func:`pidac._jit.carve`), and must not
    reach Python, where nothing would keep pb and sb alive for them."""
    n, p, nsv, nw = dims[0], dims[1], dims[2], dims[3]
    P = (carve(pb, lp[0], lp[1] - lp[0]), carve(pb, lp[1], lp[2] - lp[1]), carve(pb, lp[2], lp[3] - lp[2]),
         carve(pb, lp[3], lp[4] - lp[3]), carve(pb, lp[4], lp[5] - lp[4]), carve(pb, lp[5], lp[6] - lp[5]),
         carve(pb, lp[6], (5, 4)), carve(pb, lp[7], (_N_PV, p)), carve(pb, lp[8], (_N_JV, n)),
         carve(pb, lp[9], lp[10] - lp[9]))
    S = (carve(sb, ls[0], (2, 2 * n)), carve(sb, ls[1], ls[2] - ls[1]), carve(sb, ls[2], (p, p)),
         carve(sb, ls[3], (workspace_rows(p, n), n)), carve(sb, ls[4], (nsv, 4)), carve(sb, ls[5], ls[6] - ls[5]),
         carve(sb, ls[6], ls[7] - ls[6]), carve(sb, ls[7], (nw, n)), carve(sb, ls[8], (_N_RG, n, p)),
         carve(sb, ls[9], (n, n)), carve(sb, ls[10], (_N_PS, p)), carve(sb, ls[11], (2 * n, 6)))
    return P, S
