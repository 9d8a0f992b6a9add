"""The controller's packed parameters and state: named tuples of arrays, sized for n joints, p parameters.

The compiled kernels take :class:`CtlParams` (read-only) and :class:`CtlState` (updated in
place) and address them by field name; the scalar options are one float array ``cfg`` whose
indices :class:`C` are generated from the declared options, so adding an option to
:class:`~pidac.control.config.ControllerConfig` needs no index written by hand.

:func:`flatten` puts every array of a tuple into one buffer and remakes the fields as views
into it: the Python entry point unboxes two buffers instead of about thirty arrays.
"""
from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np

from ..blocks.online_id import ID_STATE
from ..params import code
from .config import ControllerConfig

__all__ = ["CtlParams", "CtlState", "C", "W", "MISC", "pack_config", "fresh_state", "flatten"]

# Scalar options the kernels read, in this order (all from ControllerConfig).
_SCALARS = ("kind", "mass_matrix", "mass_scale", "mhat_fallback", "memory", "lpf_position",
            "feedforward", "glitch_threshold", "glitch_resync", "angle_limit", "encoder_resolution",
            "encoder_rounding", "feedforward_at")
#: indices into ``cfg``
C = enum.IntEnum("C", [(k.upper(), i) for i, k in enumerate(_SCALARS)])
#: rows of the (W_ROWS, n) workspace
W = enum.IntEnum("W", [(k, i) for i, k in enumerate((
    "QM", "VEL", "ACC", "E", "DE", "U", "TAU", "IOLD", "TAU_ID", "TMP0", "TMP1", "FF", "SAVE_Z",
    "SAVE_V", "SAVE_D", "QF", "DQF", "DDQF", "UIN", "MEM0"))])
#: the controller's own scalar state
MISC = enum.IntEnum("MISC", [("INIT", 0), ("N_GLITCH", 1), ("AMAX", 2)])


class CtlParams(NamedTuple):
    """Packed, read-only parameters of one controller (n joints, p model parameters)."""
    cfg: np.ndarray        # (len(C),) scalar options
    idc: np.ndarray        # identifier options (IdentificationConfig.pack)
    esds_v: np.ndarray     # ESDS stage 1 (angle → velocity) pack
    esds_a: np.ndarray     # ESDS stage 2 (velocity → acceleration) pack
    pid: np.ndarray        # PIDParams pack
    lpf: np.ndarray        # (3,) low-pass section
    svf_A: np.ndarray      # (4, 4) state-variable filter
    svf_B: np.ndarray      # (4,)
    sigma_nom: np.ndarray  # (p,) the model's nominal parameters
    sigma0: np.ndarray     # (p,) the identifier's σ0 (restart value)
    armature: np.ndarray   # (n,) rotor inertia the controller knows [kg m²]
    tlim: np.ndarray       # (n,) controller-side torque limit [N m] (inf: none)
    pdir: np.ndarray       # (p,) ∂σ/∂m of the payload
    fmask: np.ndarray      # (p,) 1.0 for friction parameters
    fidx: np.ndarray       # (n, 2) viscous, Coulomb parameter index per joint (as floats)


class CtlState(NamedTuple):
    """The controller's state, updated in place by the kernels."""
    esds_v: np.ndarray     # (2n,) ESDS stage 1
    esds_a: np.ndarray     # (2n,) ESDS stage 2
    integral: np.ndarray   # (n,) PID integral
    lpf: np.ndarray        # (n,) low-pass state
    sigma: np.ndarray      # (p,) current estimate σ̂
    P: np.ndarray          # (p, p) RLS covariance
    rls_w: np.ndarray      # (2p + n + 1, n) RLS workspace
    svf: np.ndarray        # (2n + n·p, 4) state-variable filter channels: θ, τ, static columns of Λ
    id_ms: np.ndarray      # (len(ID_STATE),) identifier scalars
    misc: np.ndarray       # (len(MISC),) controller scalars
    mem: np.ndarray        # (3, n) DAC memory: τ_applied(k-1), v(k-1), d(k-1)
    q_prev: np.ndarray     # (n,) last accepted reading
    cand: np.ndarray       # (n,) last rejected reading (re-sync candidate)
    ff_prev: np.ndarray    # (n,) feedforward of the previous sample
    Lam: np.ndarray        # (n, p) regressor of this sample
    Ys: np.ndarray         # (n, p) static columns at θ_m, θ̇_e (scratch)
    Ys_f: np.ndarray       # (n, p) static columns at the filtered signals (scratch)
    M: np.ndarray          # (n, n) M for the DAC term
    work: np.ndarray       # (len(W), n) per-joint workspace rows
    sig_tmp: np.ndarray    # (p,) scratch
    sigma_true: np.ndarray  # (p,) what the oracle mass options see (set by the simulation loop)
    arm_true: np.ndarray   # (n,) the plant's rotor inertia, likewise
    ref: np.ndarray        # (3, n) the reference of this sample (filled by the entry point)


def pack_config(cfg: ControllerConfig) -> np.ndarray:
    """The scalar options as floats, choices as their codes (indices :class:`C`)."""
    out = np.zeros(len(C))
    for name in _SCALARS:
        if name == "feedforward_at":
            out[C.FEEDFORWARD_AT] = code(cfg.identification, name)
            continue
        v = getattr(cfg, name)
        out[C[name.upper()]] = code(cfg, name) if isinstance(v, str) else float(v)
    return out


def fresh_state(n: int, p: int, sigma0: np.ndarray, p0: float) -> CtlState:
    """A controller at rest: everything zero but σ̂ = σ0, P = p0·I."""
    z = np.zeros
    return CtlState(esds_v=z(2 * n), esds_a=z(2 * n), integral=z(n), lpf=z(n),
                    sigma=np.array(sigma0, dtype=float), P=p0 * np.eye(p), rls_w=z((2 * p + n + 1, n)),
                    svf=z((2 * n + n * p, 4)), id_ms=z(len(ID_STATE)), misc=z(len(MISC)), mem=z((3, n)),
                    q_prev=z(n), cand=z(n), ff_prev=z(n), Lam=z((n, p)), Ys=z((n, p)), Ys_f=z((n, p)),
                    M=z((n, n)), work=z((len(W), n)), sig_tmp=z(p), sigma_true=z(p), arm_true=z(n),
                    ref=z((3, n)))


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
