"""Online identification around the RLS: gating, change detection, covariance reset, restart.

One update per sample, for any model linear in its p parameters (Λσ = τ, Eq. 7-9):

1. no update during ``warmup`` s, when max|θ̈| < ``excitation``, on a sample whose τ(k-1) was
   never applied (``learn`` false), or within ``blanking`` s of a detected change;
2. RLS (Eq. 10-11, :func:`pidac.blocks.rls.rls_update`) with forgetting λ and trace bound;
3. a non-finite result restarts the identifier at σ0, P0 (flag ``IDENTIFIER_RESTART``);
4. change detection: ``detect_count`` consecutive a-priori errors ‖Λσ - τ‖ above
   ``detect_threshold`` [N m] reset the covariance by ``reset_scope``:
   ``"all"``: P ← p_reset·I; ``"payload"``: only the non-friction rows and columns;
   ``"tip-mass"``: P ← P + p_reset·d dᵀ with d = ∂σ/∂m of the payload point mass (a new
   point mass moves σ only along d, so the well-determined gravity terms carry the inertia
   terms along; exact only for such a payload). Then ``blanking`` s without updates (the
   filters' memory straddles the jump) and ``refractory`` s more without a new detection.

Keeping M̂ positive definite after an update is the model's projection; the caller applies it
when :func:`online_update` reports an update (``projection`` on). Paper defaults: only step 2
with λ = 1, σ0 = 0, P0 = 100·I (Table 2). The options are measured one by one in
``pidac reproduce`` (the ablation table).

State ``ms`` (4,): [t of the last reset, detection count, number of updates, number of resets].
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..flags import Flag
from ..params import check, code, param
from .filters import SVFParams
from .rls import rls_update

__all__ = ["IdentificationConfig", "online_update", "reset_covariance", "I", "ID_STATE",
           "BIT_COVARIANCE_RESET", "BIT_IDENTIFIER_RESTART"]

_T2 = "Table 2"
#: indices of the packed options
I = enum.IntEnum("I", [(k, i) for i, k in enumerate((
    "ENABLED", "SIGNALS", "FILTER_COLUMNS", "WARMUP", "P0", "FORGETTING", "TRACE_MAX", "DETECT",
    "DETECT_THRESHOLD", "DETECT_COUNT", "BLANKING", "REFRACTORY", "P_RESET", "RESET_SCOPE",
    "PROJECTION", "JMIN", "MARGIN", "EXCITATION"))])
#: the identifier's scalar state
ID_STATE = enum.IntEnum("ID_STATE", [("T_RESET", 0), ("DET_COUNT", 1), ("N_UPDATES", 2), ("N_RESETS", 3)])
BIT_COVARIANCE_RESET = int(Flag.COVARIANCE_RESET)
BIT_IDENTIFIER_RESTART = int(Flag.IDENTIFIER_RESTART)


@dataclass(frozen=True)
class IdentificationConfig:
    """Online identification (paper Eq. 7-11) and its improvements, each a named option.

    Paper (defaults): Λ from θ_m and the ESDS estimates, τ = the previous torque, σ0 = 0,
    P0 = 100·I, no forgetting, no detection, no projection, no gating. The options are measured
    one by one in ``pidac reproduce`` (the ablation table).
    """
    enabled: bool = param(False, doc="identify the model's parameters online (Fig. 4)", source="Eq. 10-11")
    signals: str = param("esds", doc="Λ from the ESDS estimates (paper) or from one 4th-order "
                         "state-variable filter on θ_m and τ (not in the paper)", choices=("esds", "svf"))
    svf_cutoff_hz: float = param(8.0, doc="cut-off of the state-variable filter", unit="Hz", gt=0, le=100)
    filter_columns: bool = param(False, doc="svf: filter the gravity and Coulomb columns of Λ as columns")
    warmup: float = param(0.0, doc="no updates at the start (filter start-up)", unit="s", ge=0)
    sigma0: str = param("zero", doc="initial estimate: 0 (Table 2) or the controller model's σ",
                        choices=("zero", "nominal"), source=_T2)
    p0: float = param(100.0, doc="initial covariance P0 = p0·I", gt=0, le=1e10, source=_T2)
    forgetting: float = param(1.0, doc="forgetting factor λ (paper: 1, none)", gt=0, le=1)
    trace_max: float | None = param(None, doc="bound on trace(P); None = unbounded (paper)", gt=0)
    detect: bool = param(False, doc="change detection with a covariance reset (not in the paper)")
    detect_threshold: float = param(0.05, doc="a-priori error norm ‖Λσ - τ‖ that counts as a jump",
                                    unit="N m", ge=0)
    detect_count: int = param(10, doc="consecutive samples above the threshold", ge=1)
    blanking: float = param(0.2, doc="no updates (and no detection) after a detected jump", unit="s",
                            ge=0, le=10)
    refractory: float = param(1.0, doc="after the blanking, no new detection", unit="s", ge=0, le=100)
    p_reset: float = param(1.0, doc="P ← p_reset·I on a detected change", gt=0, le=1e10)
    reset_scope: str = param("all", doc="covariance reset: every parameter, all but friction, or along "
                             "∂σ/∂m of the payload", choices=("all", "payload", "tip-mass"))
    projection: bool = param(False, doc="keep M̂ ≻ 0 by the model's projection after each update")
    projection_mode: str = param("clamp", doc="the model's bare projection, or with the other "
                                 "parameters shifted by their regression under P", choices=("clamp", "consistent"))
    jmin: float = param(1e-5, doc="floor on the diagonal inertia parameters in the projection",
                        unit="kg m²", gt=0)
    margin: float = param(0.05, doc="margin of the projection (J3² ≤ 4(1 - margin) J1 J2 on the paper arm)",
                          ge=0, lt=1)
    feedforward_at: str = param("reference", doc="controller.feedforward evaluated at θ_d or at θ_m",
                                choices=("reference", "measured"))
    excitation: float = param(0.0, doc="update only if max|θ̈| exceeds it (0 = always)", unit="rad/s²",
                              ge=0)

    def __post_init__(self):
        check(self, "identification.")

    @property
    def trace_bound(self) -> float:
        """The bound on trace(P) (inf when ``trace_max`` is None)."""
        return math.inf if self.trace_max is None else float(self.trace_max)

    def svf(self, dt: float) -> SVFParams:
        """The state-variable filter parameters (cutoff ``svf_cutoff_hz`` Hz) for sample time dt (s)."""
        return SVFParams(self.svf_cutoff_hz, dt)

    def pack(self) -> np.ndarray:
        """The options as the float array :func:`online_update` reads (indices :class:`I`)."""
        c = np.zeros(len(I))
        c[I.ENABLED] = float(self.enabled)
        c[I.SIGNALS] = code(self, "signals")
        c[I.FILTER_COLUMNS] = float(self.filter_columns)
        c[I.WARMUP] = self.warmup
        c[I.P0] = self.p0
        c[I.FORGETTING] = self.forgetting
        c[I.TRACE_MAX] = self.trace_bound
        c[I.DETECT] = float(self.detect)
        c[I.DETECT_THRESHOLD] = self.detect_threshold
        c[I.DETECT_COUNT] = self.detect_count
        c[I.BLANKING] = self.blanking
        c[I.REFRACTORY] = self.refractory
        c[I.P_RESET] = self.p_reset
        c[I.RESET_SCOPE] = code(self, "reset_scope")
        c[I.PROJECTION] = (code(self, "projection_mode") + 1.0) if self.projection else 0.0
        c[I.JMIN] = self.jmin
        c[I.MARGIN] = self.margin
        c[I.EXCITATION] = self.excitation
        return c

    def initial_sigma(self, nominal) -> np.ndarray:
        """σ0: zeros (Table 2) or the model's nominal σ."""
        nominal = np.asarray(nominal, float)
        return nominal.copy() if self.sigma0 == "nominal" else np.zeros_like(nominal)


@njit
def reset_covariance(P, p_reset, scope, pdir, fmask):
    """Covariance reset on a detected change by ``scope`` (0 all, 1 payload, 2 tip-mass; see
    the module docstring); fmask[i] != 0 marks friction parameters, pdir = ∂σ/∂m."""
    p = P.shape[0]
    if scope == 2:
        for i in range(p):
            di = pdir[i]
            for k in range(p):
                P[i, k] += p_reset * di * pdir[k]
        return
    for i in range(p):
        fi = fmask[i] != 0.0
        for k in range(p):
            fk = fmask[k] != 0.0
            if scope == 1 and fi and fk:
                continue
            P[i, k] = p_reset if i == k else 0.0


@njit
def online_update(c, sigma, P, W, Lam, tau_id, ms, sigma0, pdir, fmask, t, learn, amax):
    """One sample of the identifier (module docstring); returns (fault bits, updated)."""
    flags = 0
    if not learn or t < c[I.WARMUP] or (c[I.EXCITATION] > 0.0 and amax < c[I.EXCITATION]):
        return flags, False
    det = c[I.DETECT] != 0.0
    since = t - ms[ID_STATE.T_RESET]
    if det and ms[ID_STATE.N_RESETS] > 0.0 and since < c[I.BLANKING]:
        return flags, False               # blanking after a detected jump: no update
    e2 = rls_update(c[I.FORGETTING], c[I.TRACE_MAX], sigma, P, Lam, tau_id, W)
    ms[ID_STATE.N_UPDATES] += 1.0
    p = sigma.shape[0]
    finite = math.isfinite(e2)
    for i in range(p):
        finite = finite and math.isfinite(sigma[i]) and math.isfinite(P[i, i])
    if not finite:       # overflow (e.g. forgetting without excitation): restart at σ0, P0
        for i in range(p):
            sigma[i] = sigma0[i]
            for k in range(p):
                P[i, k] = c[I.P0] if i == k else 0.0
        return flags | BIT_IDENTIFIER_RESTART, False
    if det:
        if math.sqrt(e2) > c[I.DETECT_THRESHOLD]:
            ms[ID_STATE.DET_COUNT] += 1.0
        else:
            ms[ID_STATE.DET_COUNT] = 0.0
        armed = ms[ID_STATE.N_RESETS] == 0.0 or since >= c[I.BLANKING] + c[I.REFRACTORY]
        if ms[ID_STATE.DET_COUNT] >= c[I.DETECT_COUNT] and armed:
            reset_covariance(P, c[I.P_RESET], int(c[I.RESET_SCOPE]), pdir, fmask)
            ms[ID_STATE.T_RESET] = t
            ms[ID_STATE.DET_COUNT] = 0.0
            ms[ID_STATE.N_RESETS] += 1.0
            flags |= BIT_COVARIANCE_RESET
    return flags, True
