"""Controllers composed of the blocks: PID, PID-DAC (Eq. 1), PID-DAC with online identification.

One sample of :func:`controller_step` (Fig. 2 and Fig. 4 of the paper):

1. encoder: θ_m = quantize(θ_sensor)                               (Table 1 resolution)
2. input check: a non-finite reading, a reading outside ±``angle_limit`` (the arm's range), or
   a jump larger than ``glitch_threshold`` in one sample holds the previous torque and raises a
   fault flag (blocks are not fed the bad value). After ``glitch_resync`` consecutive jumps to
   a level inside the range, the new level is accepted (flag ``resync``) and the ESDS restarted
   there: a frozen encoder that thaws is a real jump.
3. ESDS twice: θ̇_e = x2 of stage 1 fed θ_m; θ̈_e = x2 of stage 2 fed θ̇_e   (Eq. 2-3)
4. e = θ_d - θ_m, ė = θ̇_d - θ̇_e
5. identification (optional): Λ(θ_m, θ̇_e, θ̈_e) and τ(k-1) feed the RLS (Eq. 9-11), or, with
   ``signals="svf"``, the same 4th-order state-variable filter on θ_m and τ(k-1) (and, with
   ``filter_columns``, on the gravity and Coulomb columns); then change detection with a
   covariance reset and blanking, projection keeping M̂ ≻ 0 (:func:`_identify`)
6. M for the DAC term: nominal model, the current estimate M̂(σ̂), the true M (oracle),
   s·M_true, or 0 (``mass_matrix``); a non-positive-definite M̂ is flagged and replaced
7. PID (with ESDS ė), plus optional identified gravity (and friction) feedforward; for PID-DAC
   the feedforward is added outside the DAC memory (the memory holds τ(k-1) - ff(k-1))
8. Eq. 1 under the chosen reading (:mod:`pidac.dac`)
9. non-finite torque → hold the previous one (flagged); saturation to ``torque_limit`` with
   conditional-integration anti-windup (flagged)

Parameters are packed once into a tuple of float arrays, the state into another, so the
compiled step does no allocation and no Python object is touched inside it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._jit import compiled_entry, njit
from ..models.paper_arm import ArmParams, inertia_into, regressor_into, sgn
from ..blocks.dac import LPF_POSITION_CODES, MEMORY_CODES, dac_compose
from ..blocks.esds import PAPER_STAGE1, PAPER_STAGE2, ESDSParams, esds_reset, esds_step
from ..blocks.encoder import EncoderParams, quantize_into
from ..blocks.filters import LowPassParams, SVFParams, lpf_step, svf_reset, svf_step
from ..blocks.rls import inertia_is_pd, project_inertia, rls_update
from ..blocks.pid import PAPER_PID, PIDParams, pid_step

__all__ = ["IdentParams", "ControllerParams", "Controller", "controller_step", "controller_step_flat", "FAULT_BITS",
           "describe_flags", "KINDS", "MASS_SOURCES"]

KINDS = {"pid": 0, "pidac": 1}
MASS_SOURCES = {"nominal": 0, "estimate": 1, "oracle": 2, "zero": 3, "scaled-true": 4}
SIGNALS = {"esds": 0, "svf": 1}
FALLBACKS = {"none": 0, "projection": 1, "nominal": 2}
FEEDFORWARD = {"none": 0, "gravity": 1, "gravity+friction": 2}
FEEDFORWARD_AT = {"reference": 0, "measured": 1}
RESET_SCOPES = {"all": 0, "payload": 1, "tip-mass": 2}
PROJECTIONS = {"clamp": 1, "consistent": 2}

FAULT_BITS = {
    "nonfinite_input": 1, "glitch": 2, "mhat_not_pd": 4, "saturated": 8,
    "nonfinite_output": 16, "covariance_reset": 32, "dropped_sample": 64, "resync": 128,
    "identifier_restart": 256,
}


def describe_flags(flags: int) -> list[str]:
    return [k for k, b in FAULT_BITS.items() if int(flags) & b]


# cfg indices (floats; codes are small integers)
(C_KIND, C_MSRC, C_MSCALE, C_MEM, C_LPFPOS, C_ID, C_SIG, C_WARM, C_DET, C_DETTHR, C_DETN,
 C_BLANK, C_PRESET, C_PROJ, C_JMIN, C_MARGIN, C_EXC, C_FF, C_GLITCH, C_RESYNC, C_FALLBACK,
 C_LAM, C_TRMAX, C_RES, C_FLOOR, C_COLS, C_REFR, C_FFAT, C_RSCOPE, C_TIPDIR) = range(30)
C_QLIM = C_TIPDIR + 9                  # cfg[C_TIPDIR:C_TIPDIR+9]: ∂σ/∂m_p of the model
C_P0, C_S0NOM = C_QLIM + 1, C_QLIM + 2  # for restarting the identifier after a non-finite update
C_NCFG = C_QLIM + 3

# misc state indices
(S_TAU, S_V, S_D) = (0, 2, 4)          # mem block [0:6] for dac_compose
S_QPREV, S_INIT, S_TRESET, S_DETCNT, S_NGLITCH, S_NUPD, S_NRESET, S_FF, S_CAND, S_NMS = (
    6, 8, 9, 10, 11, 12, 13, 14, 16, 18)   # S_CAND: the last rejected reading (2)

# workspace rows (each of length 2)
(W_QM, W_VEL, W_ACC, W_E, W_DE, W_U, W_TAU, W_IOLD, W_TAUID, W_SVFU0, W_SVFU1, W_FF,
 W_SAVE_Z, W_SAVE_V, W_SAVE_D, W_NW) = range(16)   # W_SAVE_*: undo on a non-finite torque


@dataclass(frozen=True)
class IdentParams:
    """Online identification (paper Eq. 7-11) and its improvements, each a named option.

    Paper (defaults): signals="esds" (Λ from θ_m and the ESDS estimates, τ = previous torque),
    σ0 = 0 ("zero"), P0 = 100·I, no forgetting, no detection, no projection, no gating.
    The options are measured one by one in :mod:`pidac.studies` (ablation table).
    """
    enabled: bool = False
    signals: str = "esds"             # "esds" (paper) | "svf": consistent 4th-order filtering
    svf_cutoff_hz: float = 8.0
    filter_columns: bool = False      # svf: gravity and Coulomb columns filtered as columns
    warmup: float = 0.0               # s without updates at the start (filter start-up)
    sigma0: str = "zero"              # "zero" (Table 2) | "nominal": J of the controller's model
    p0: float = 100.0                 # Table 2
    forgetting: float = 1.0           # paper: 1 (none)
    trace_max: float = math.inf       # bound on trace(P) (paper: none)
    detect: bool = False              # change detection → covariance reset
    detect_threshold: float = 0.05    # N·m, a-priori error norm that counts as a jump
    detect_count: int = 10            # consecutive samples above it
    blanking: float = 0.2             # s after a detected jump without updates (and detection)
    refractory: float = 1.0           # s after the blanking during which no new jump is detected
    p_reset: float = 1.0              # P ← p_reset·I on a detected change
    reset_scope: str = "all"          # "all" | "payload": reset only J1-J3, J8, J9 (friction kept)
                                      # | "tip-mass": P += p_reset·d dᵀ, d = ∂σ/∂m_p (tip point mass)
    projection: bool = False          # keep M̂ ≻ 0 by projection after each update
    projection_mode: str = "clamp"    # "clamp": J1-J3 only | "consistent": clamp, then shift
                                      # the others by their regression on J1-J3 under P
    jmin: float = 1e-5                # kg m², floor on Ĵ1, Ĵ2 in the projection
    margin: float = 0.05              # J3² ≤ 4(1 - margin) J1 J2
    excitation: float = 0.0           # rad/s²: update only if max|θ̈_e| exceeds it (0 = always)

    def __post_init__(self):
        if self.signals not in SIGNALS:
            raise ValueError(f"identification signals must be one of {sorted(SIGNALS)}, got {self.signals!r}")
        if self.projection_mode not in PROJECTIONS:
            raise ValueError(f"identification projection_mode must be one of {sorted(PROJECTIONS)}, "
                             f"got {self.projection_mode!r}")
        if self.reset_scope not in RESET_SCOPES:
            raise ValueError(f"identification reset_scope must be one of {sorted(RESET_SCOPES)}, got {self.reset_scope!r}")
        if self.sigma0 not in ("zero", "nominal"):
            raise ValueError(f"identification sigma0 must be 'zero' or 'nominal', got {self.sigma0!r}")
        for name in ("p0", "p_reset", "svf_cutoff_hz", "trace_max", "jmin"):
            if not getattr(self, name) > 0:
                raise ValueError(f"identification {name} must be > 0, got {getattr(self, name)}")
        for name in ("p0", "p_reset"):      # inf·I puts NaN off the diagonal
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"identification {name} must be finite, got {getattr(self, name)}")
        if not (0 < self.forgetting <= 1):
            raise ValueError(f"identification forgetting must be in (0, 1], got {self.forgetting}")
        for name in ("warmup", "detect_threshold", "blanking", "refractory", "excitation"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"identification {name} must be finite and >= 0, got {v}")
        if not (0 <= self.margin < 1):
            raise ValueError(f"identification margin must be in [0, 1), got {self.margin}")
        if self.detect_count < 1:
            raise ValueError(f"identification detect_count must be >= 1, got {self.detect_count}")


@dataclass(frozen=True)
class ControllerParams:
    """Everything a controller needs, frozen. ``model`` is the controller's model of the arm."""
    kind: str = "pidac"                          # "pid" | "pidac"
    dt: float = 2e-3
    model: ArmParams = field(default_factory=ArmParams.paper)
    model_rotor_inertia: tuple = (0.0, 0.0)      # armature the controller knows [kg m²]
    pid: PIDParams = PAPER_PID
    esds_velocity: ESDSParams = PAPER_STAGE1
    esds_acceleration: ESDSParams = PAPER_STAGE2
    lpf: LowPassParams = LowPassParams()
    memory: str = "applied"
    lpf_position: str = "dac-path"
    mass_matrix: str = "nominal"                 # nominal | estimate | oracle | zero | scaled-true
    mass_scale: float = 1.0                      # s in s·M_true for "scaled-true"
    mhat_fallback: str = "projection"            # when M̂ is not ≻ 0: none | projection | nominal
    ident: IdentParams = IdentParams()
    feedforward: str = "none"                    # none | gravity | gravity+friction (from σ̂)
    feedforward_at: str = "reference"            # gravity at θ_d ("reference") or θ_m ("measured")
    torque_limit: tuple | None = None            # controller-side saturation [N m]
    glitch_threshold: float = 0.2                # rad per sample
    glitch_resync: int = 5
    angle_limit: float = 2 * math.pi             # |θ_m| beyond it is a sensor fault, never accepted
    encoder: EncoderParams = EncoderParams()

    def __post_init__(self):
        checks = [("kind", KINDS), ("memory", MEMORY_CODES), ("lpf_position", LPF_POSITION_CODES),
                  ("mass_matrix", MASS_SOURCES), ("mhat_fallback", FALLBACKS), ("feedforward", FEEDFORWARD),
                  ("feedforward_at", FEEDFORWARD_AT)]
        for name, codes in checks:
            if getattr(self, name) not in codes:
                raise ValueError(f"controller {name} must be one of {sorted(codes)}, got {getattr(self, name)!r}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"controller dt must be finite and > 0, got {self.dt}")
        if not (math.isfinite(self.mass_scale) and self.mass_scale >= 0):
            raise ValueError(f"mass_scale must be finite and >= 0, got {self.mass_scale}")
        if not self.glitch_threshold > 0:
            raise ValueError(f"glitch_threshold must be > 0, got {self.glitch_threshold}")
        if not (math.isfinite(self.angle_limit) and self.angle_limit > 0):
            raise ValueError(f"angle_limit must be finite and > 0, got {self.angle_limit}")
        if int(self.glitch_resync) != self.glitch_resync or self.glitch_resync < 1:
            raise ValueError(f"glitch_resync must be an integer >= 1, got {self.glitch_resync}")
        if self.torque_limit is not None and not all(
                isinstance(v, (int, float)) and v > 0 and not math.isnan(v) for v in self.torque_limit):
            raise ValueError(f"torque_limit must be > 0 on each joint, got {self.torque_limit}")
        if (self.mass_matrix == "estimate" or self.feedforward != "none") and not self.ident.enabled:
            raise ValueError(f"mass_matrix={self.mass_matrix!r} / feedforward={self.feedforward!r} "
                             "need identification enabled")

    def with_(self, **changes) -> "ControllerParams":
        return replace(self, **changes)

    def pack(self):
        """(params tuple, fresh state tuple) for :func:`controller_step`."""
        idp = self.ident
        cfg = np.zeros(C_NCFG)
        cfg[C_KIND] = KINDS[self.kind]
        cfg[C_MSRC] = MASS_SOURCES[self.mass_matrix]
        cfg[C_MSCALE] = self.mass_scale
        cfg[C_MEM] = MEMORY_CODES[self.memory]
        cfg[C_LPFPOS] = LPF_POSITION_CODES[self.lpf_position]
        cfg[C_ID] = float(idp.enabled)
        cfg[C_SIG] = SIGNALS[idp.signals]
        cfg[C_WARM] = idp.warmup
        cfg[C_DET] = float(idp.detect)
        cfg[C_DETTHR] = idp.detect_threshold
        cfg[C_DETN] = idp.detect_count
        cfg[C_BLANK] = idp.blanking
        cfg[C_PRESET] = idp.p_reset
        cfg[C_PROJ] = PROJECTIONS[idp.projection_mode] if idp.projection else 0.0
        cfg[C_JMIN] = idp.jmin
        cfg[C_MARGIN] = idp.margin
        cfg[C_EXC] = idp.excitation
        cfg[C_FF] = FEEDFORWARD[self.feedforward]
        cfg[C_GLITCH] = self.glitch_threshold
        cfg[C_RESYNC] = self.glitch_resync
        cfg[C_QLIM] = self.angle_limit
        cfg[C_P0] = idp.p0
        cfg[C_S0NOM] = float(idp.sigma0 == "nominal")
        cfg[C_FALLBACK] = FALLBACKS[self.mhat_fallback]
        cfg[C_LAM] = idp.forgetting
        cfg[C_TRMAX] = idp.trace_max
        cfg[C_RES] = self.encoder.resolution
        cfg[C_FLOOR] = float(self.encoder.mode == "floor")
        cfg[C_COLS] = float(idp.filter_columns)
        cfg[C_REFR] = idp.refractory
        cfg[C_FFAT] = FEEDFORWARD_AT[self.feedforward_at]
        cfg[C_RSCOPE] = RESET_SCOPES[idp.reset_scope]
        # σ is affine in m_p, so one unit step gives ∂σ/∂m_p exactly
        cfg[C_TIPDIR:C_TIPDIR + 9] = (self.model.replace(mp=self.model.mp + 1.0).base_params()
                                      - self.model.base_params())
        tlim = np.full(2, np.inf) if self.torque_limit is None else np.asarray(self.torque_limit, float)
        Ad, Bd = SVFParams(idp.svf_cutoff_hz, self.dt).matrices()
        J_nom = self.model.base_params()
        params = (cfg, self.esds_velocity.pack(2), self.esds_acceleration.pack(2),
                  self.pid.pack(2), self.lpf.pack(), Ad, Bd, J_nom,
                  np.asarray(self.model_rotor_inertia, float), tlim)
        return params, self.fresh_state()

    def fresh_state(self):
        sigma0 = self.model.base_params() if self.ident.sigma0 == "nominal" else np.zeros(9)
        return (np.zeros(4), np.zeros(4), np.zeros(2), np.zeros(2),       # esds v, esds a, I, lpf z
                sigma0.copy(), self.ident.p0 * np.eye(9), np.zeros((2 * 9 + 2 + 1, 2)),
                np.zeros((8, 4)), np.zeros(S_NMS), np.zeros((2, 9)),    # svf z, misc, Λ
                np.zeros((2, 2)), np.zeros((W_NW, 2)), np.zeros(9))      # M, workspace, σ scratch


@njit
def _mass(cfg, J_nom, arm_model, J_true, arm_true, sigma, sig_tmp, M):
    """M for the DAC term (step 6); returns fault bits."""
    src = int(cfg[C_MSRC])
    flags = 0
    q2 = M[0, 0]   # caller stores θ2 in M[0, 0] before the call
    if src == 0:
        inertia_into(J_nom, q2, M)
        M[0, 0] += arm_model[0]
        M[1, 1] += arm_model[1]
    elif src == 1:
        for i in range(9):
            sig_tmp[i] = sigma[i]
        if not (math.isfinite(sig_tmp[0]) and math.isfinite(sig_tmp[1]) and math.isfinite(sig_tmp[2])):
            flags |= 4
            for i in range(9):
                sig_tmp[i] = J_nom[i]
        elif not inertia_is_pd(sig_tmp):
            flags |= 4
            fb = int(cfg[C_FALLBACK])
            if fb == 1:
                project_inertia(sig_tmp, cfg[C_JMIN], cfg[C_MARGIN])
            elif fb == 2:
                for i in range(9):
                    sig_tmp[i] = J_nom[i]
        inertia_into(sig_tmp, q2, M)
        M[0, 0] += arm_model[0]
        M[1, 1] += arm_model[1]
    elif src == 3:
        M[0, 0] = 0.0
        M[0, 1] = 0.0
        M[1, 0] = 0.0
        M[1, 1] = 0.0
    else:
        inertia_into(J_true, q2, M)
        M[0, 0] += arm_true[0]
        M[1, 1] += arm_true[1]
        if src == 4:
            s = cfg[C_MSCALE]
            for a in range(2):
                for b in range(2):
                    M[a, b] *= s
    return flags


@njit
def _reset_covariance(P, p_reset, scope, cfg):
    """Covariance reset on a detected change, by ``reset_scope``:

    0 "all":      P ← p_reset·I;
    1 "payload":  the rows and columns of J1-J3, J8, J9 (what a payload changes) ← p_reset·I,
                  the friction block J4-J7 keeps its covariance;
    2 "tip-mass": P ← P + p_reset·d dᵀ with d = ∂σ/∂m_p = [l1², l2², 2 l1 l2, 0, 0, 0, 0, l1 g,
                  l2 g] of the model: a new point mass at the tip moves σ only along d, so the
                  well-determined gravity terms carry J1-J3 along (exact only for such a payload).
    """
    if scope == 2:
        for i in range(9):
            di = cfg[C_TIPDIR + i]
            for k in range(9):
                P[i, k] += p_reset * di * cfg[C_TIPDIR + k]
        return
    for i in range(9):
        fi = 3 <= i <= 6
        for k in range(9):
            fk = 3 <= k <= 6
            if scope == 1 and fi and fk:
                continue
            P[i, k] = p_reset if i == k else 0.0


@njit
def _project(sigma, P, cfg):
    """Keep M̂ ≻ 0: clamp J1-J3 (:func:`project_inertia`), then move the other parameters by
    their regression on J1-J3 under P (σ_r += P_rI P_II⁻¹ Δσ_I), so the change stays the
    least-squares-consistent one instead of a bare clamp; P is left as it is.
    (cfg[C_PROJ] = 1: the bare clamp; 2: with the shift of the others.)"""
    o0, o1, o2 = sigma[0], sigma[1], sigma[2]
    if not project_inertia(sigma, cfg[C_JMIN], cfg[C_MARGIN]) or cfg[C_PROJ] < 2.0:
        return
    d0, d1, d2 = sigma[0] - o0, sigma[1] - o1, sigma[2] - o2
    # x = P_II⁻¹ d (3x3, Cramer's rule; P_II ≻ 0)
    a, b, c = P[0, 0], P[0, 1], P[0, 2]
    e, f, g = P[1, 1], P[1, 2], P[2, 2]
    det = a * (e * g - f * f) - b * (b * g - f * c) + c * (b * f - e * c)
    if not det > 0.0:
        return
    x0 = ((e * g - f * f) * d0 + (c * f - b * g) * d1 + (b * f - c * e) * d2) / det
    x1 = ((c * f - b * g) * d0 + (a * g - c * c) * d1 + (b * c - a * f) * d2) / det
    x2 = ((b * f - c * e) * d0 + (b * c - a * f) * d1 + (a * e - b * b) * d2) / det
    for r in range(3, 9):
        sigma[r] += P[r, 0] * x0 + P[r, 1] * x1 + P[r, 2] * x2


@njit
def _identify(cfg, Ad, Bd, J_nom, arm_model, sigma, P, W, svf_z, ms, Lam, wk, t, learn=True):
    """Step 5: build Λ and the identified torque, update the RLS; returns fault bits.

    ``svf_z`` rows (one filter F, eight channels): θ1, θ2, τ1, τ2, cos θ1, cos(θ1+θ2),
    sgn θ̇_e1, sgn θ̇_e2. The last four are used with ``filter_columns``: the gravity and
    Coulomb columns of Λ are then F[cos θ_m] and F[sgn θ̇_e] (the column filtered, as τ is)
    instead of cos(F θ_m) and sgn(s F θ_m); their filter states start at zero like τ's, so
    F Λ σ = F τ holds from the first sample (a past at rest with no torque).

    Change detection: ``detect_count`` consecutive a-priori errors ‖Λσ - τ‖ above
    ``detect_threshold`` → P ← p_reset·I (``reset_scope="payload"``: only the rows and
    columns of J1-J3, J8, J9); then ``blanking`` s without updates (the filter's
    memory straddles the jump) and ``refractory`` s more without a new detection.
    """
    flags = 0
    qm, vel, acc = wk[W_QM], wk[W_VEL], wk[W_ACC]
    tau_id = wk[W_TAUID]
    if cfg[C_SIG] == 0.0:
        regressor_into(qm[0], qm[1], vel[0], vel[1], acc[0], acc[1], Lam)
        amax = max(abs(acc[0]), abs(acc[1]))
        for j in range(2):
            tau_id[j] = ms[S_TAU + j] - arm_model[j] * acc[j]
    else:
        u0 = wk[W_SVFU0]
        u1 = wk[W_SVFU1]
        u0[0], u0[1] = qm[0], qm[1]
        u1[0], u1[1] = ms[S_TAU], ms[S_TAU + 1]
        # one filter, channels θ1, θ2, τ1, τ2 (svf_z rows 0-3)
        svf_step(Ad, Bd, svf_z[0:2], u0)
        svf_step(Ad, Bd, svf_z[2:4], u1)
        regressor_into(svf_z[0, 0], svf_z[1, 0], svf_z[0, 1], svf_z[1, 1], svf_z[0, 2], svf_z[1, 2], Lam)
        if cfg[C_COLS] != 0.0:
            u0[0], u0[1] = math.cos(qm[0]), math.cos(qm[0] + qm[1])
            u1[0] = sgn(vel[0])
            u1[1] = sgn(vel[1])
            svf_step(Ad, Bd, svf_z[4:6], u0)
            svf_step(Ad, Bd, svf_z[6:8], u1)
            Lam[0, 7] = svf_z[4, 0]
            Lam[0, 8] = svf_z[5, 0]
            Lam[1, 8] = svf_z[5, 0]
            Lam[0, 4] = svf_z[6, 0]
            Lam[1, 6] = svf_z[7, 0]
        amax = max(abs(svf_z[0, 2]), abs(svf_z[1, 2]))
        for j in range(2):
            tau_id[j] = svf_z[2 + j, 0] - arm_model[j] * svf_z[j, 2]
    if not learn or t < cfg[C_WARM] or (cfg[C_EXC] > 0.0 and amax < cfg[C_EXC]):
        return flags
    det = cfg[C_DET] != 0.0
    since = t - ms[S_TRESET]
    if det and ms[S_NRESET] > 0.0 and since < cfg[C_BLANK]:
        return flags                     # blanking after a detected jump: no update
    e2 = rls_update(cfg[C_LAM], cfg[C_TRMAX], sigma, P, Lam, tau_id, W)
    ms[S_NUPD] += 1.0
    finite = math.isfinite(e2)
    for i in range(9):
        finite = finite and math.isfinite(sigma[i]) and math.isfinite(P[i, i])
    if not finite:       # overflow (e.g. forgetting without excitation): restart at σ0, P0
        for i in range(9):
            sigma[i] = J_nom[i] if cfg[C_S0NOM] != 0.0 else 0.0
            for k in range(9):
                P[i, k] = cfg[C_P0] if i == k else 0.0
        return flags | 256
    if det:
        if math.sqrt(e2) > cfg[C_DETTHR]:
            ms[S_DETCNT] += 1.0
        else:
            ms[S_DETCNT] = 0.0
        armed = ms[S_NRESET] == 0.0 or since >= cfg[C_BLANK] + cfg[C_REFR]
        if ms[S_DETCNT] >= cfg[C_DETN] and armed:
            _reset_covariance(P, cfg[C_PRESET], int(cfg[C_RSCOPE]), cfg)
            ms[S_TRESET] = t
            ms[S_DETCNT] = 0.0
            ms[S_NRESET] += 1.0
            flags |= 32
    if cfg[C_PROJ] != 0.0:
        _project(sigma, P, cfg)
    return flags


@njit
def _feedforward(ff, sigma, q1, q2, ref, out):
    """Identified feedforward from σ̂ (step 7), into out (2,); θ = (q1, q2) is θ_d or θ_m.

    ff = 1 ("gravity"): the gravity part of Λ(θ, θ̇_d, θ̈_d)·σ̂,
    [Ĵ8 cos θ1 + Ĵ9 cos(θ1 + θ2), Ĵ9 cos(θ1 + θ2)];
    ff = 2 ("gravity+friction"): plus Ĵ4 θ̇_d1 + Ĵ5 sgn θ̇_d1, Ĵ6 θ̇_d2 + Ĵ7 sgn θ̇_d2.
    """
    c12 = math.cos(q1 + q2)
    out[0] = sigma[7] * math.cos(q1) + sigma[8] * c12
    out[1] = sigma[8] * c12
    if ff == 2:
        for j in range(2):
            v = ref[1, j]
            out[j] += sigma[3 + 2 * j] * v + sigma[4 + 2 * j] * (sgn(v))


@njit
def controller_step(cp, cs, q_sensor, t, ref, J_true, arm_true, tau_out):
    """One controller sample (see the module docstring). ref (3, 2) = [θ_d, θ̇_d, θ̈_d].

    Writes the torque command into tau_out (2,) and returns the fault bits of this sample.
    """
    cfg, esv_p, esa_p, pid_p, lpf_p, Ad, Bd, J_nom, arm_model, tlim = cp
    esv_x, esa_x, I, lpf_z, sigma, P, W, svf_z, ms, Lam, M, wk, sig_tmp = cs
    flags = 0
    qm = wk[W_QM]
    # 2. input check, on the raw reading first (floor(NaN) or an overflowing q/res is garbage)
    bad = 0
    thr = cfg[C_GLITCH]
    if not (math.isfinite(q_sensor[0]) and math.isfinite(q_sensor[1])):
        bad = 1
        ms[S_NGLITCH] = 0.0
    elif abs(q_sensor[0]) > cfg[C_QLIM] or abs(q_sensor[1]) > cfg[C_QLIM]:
        bad = 2                   # outside the arm's range: a sensor fault, however long it lasts
        ms[S_NGLITCH] = 0.0
    else:
        quantize_into(q_sensor, cfg[C_RES], cfg[C_FLOOR] != 0.0, qm)
        if ms[S_INIT] != 0.0 and (abs(qm[0] - ms[S_QPREV]) > thr or abs(qm[1] - ms[S_QPREV + 1]) > thr):
            # a jump: count it towards a re-sync only while the jumped readings agree with
            # each other (a new level), not for scattered spikes
            if ms[S_NGLITCH] > 0.0 and abs(qm[0] - ms[S_CAND]) <= thr and abs(qm[1] - ms[S_CAND + 1]) <= thr:
                ms[S_NGLITCH] += 1.0
            else:
                ms[S_NGLITCH] = 1.0
            ms[S_CAND], ms[S_CAND + 1] = qm[0], qm[1]
            if ms[S_NGLITCH] >= cfg[C_RESYNC]:
                ms[S_INIT] = 0.0  # persistent jump: accept the new level, restart the ESDS there
                flags |= 128
            else:
                bad = 2
    if bad != 0:
        tau_out[0] = ms[S_TAU]
        tau_out[1] = ms[S_TAU + 1]
        return bad
    ms[S_NGLITCH] = 0.0
    just_started = ms[S_INIT] == 0.0
    if just_started:
        wk[W_E, 0] = 0.0
        wk[W_E, 1] = 0.0
        esds_reset(esv_x, qm, wk[W_E])
        esds_reset(esa_x, wk[W_E], wk[W_E])
        ms[S_INIT] = 1.0
        if cfg[C_SIG] != 0.0:
            svf_reset(svf_z[0:2], qm)
    ms[S_QPREV] = qm[0]
    ms[S_QPREV + 1] = qm[1]
    # 3. ESDS twice
    vel, acc = wk[W_VEL], wk[W_ACC]
    esds_step(esv_p, esv_x, qm, vel)
    esds_step(esa_p, esa_x, vel, acc)
    # 4. errors
    e, de = wk[W_E], wk[W_DE]
    for j in range(2):
        e[j] = ref[0, j] - qm[j]
        de[j] = ref[1, j] - vel[j]
    # 5. identification
    if cfg[C_ID] != 0.0:
        # on the first sample (and after a re-sync) τ(k-1) was never applied: filter, don't learn
        flags |= _identify(cfg, Ad, Bd, J_nom, arm_model, sigma, P, W, svf_z, ms, Lam, wk, t,
                           not just_started)
    # 7. PID (+ feedforward from σ̂)
    u = wk[W_U]
    iold = wk[W_IOLD]
    iold[0], iold[1] = I[0], I[1]
    pid_step(pid_p, I, e, de, u)
    ff = int(cfg[C_FF])
    ffv = wk[W_FF]
    if ff > 0:
        if cfg[C_FFAT] != 0.0:
            _feedforward(ff, sigma, qm[0], qm[1], ref, ffv)
        else:
            _feedforward(ff, sigma, ref[0, 0], ref[0, 1], ref, ffv)
    tau = wk[W_TAU]
    for j in range(2):
        wk[W_SAVE_Z, j] = lpf_z[j]
        wk[W_SAVE_V, j] = ms[S_V + j]
        wk[W_SAVE_D, j] = ms[S_D + j]
    if cfg[C_KIND] == 0.0:
        if ff > 0:
            u[0] += ffv[0]
            u[1] += ffv[1]
        for j in range(2):
            ms[S_V + j] = u[j]
        if cfg[C_LPFPOS] == 1.0:
            lpf_step(lpf_p, lpf_z, u, tau)
        else:
            tau[0], tau[1] = u[0], u[1]
    else:
        # 6. M for the DAC term, 8. Eq. 1 on the feedback part; the feedforward is added
        # outside the DAC memory (τ_applied(k-1) - ff(k-1)), else the memory integrates it
        M[0, 0] = qm[1]
        flags |= _mass(cfg, J_nom, arm_model, J_true, arm_true, sigma, sig_tmp, M)
        m0, m1 = ms[S_TAU], ms[S_TAU + 1]
        if ff > 0:
            ms[S_TAU] -= ms[S_FF]
            ms[S_TAU + 1] -= ms[S_FF + 1]
        dac_compose(int(cfg[C_MEM]), int(cfg[C_LPFPOS]), M, ref[2], acc, u, lpf_p, lpf_z,
                    ms, wk[W_SVFU0:W_SVFU1 + 1], tau)
        ms[S_TAU], ms[S_TAU + 1] = m0, m1
        if ff > 0:
            tau[0] += ffv[0]
            tau[1] += ffv[1]
    # 9. safety: a non-finite torque is not applied, and leaves no trace in the blocks' memory
    if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
        tau[0] = ms[S_TAU]
        tau[1] = ms[S_TAU + 1]
        I[0], I[1] = iold[0], iold[1]
        for j in range(2):
            lpf_z[j] = wk[W_SAVE_Z, j]
            ms[S_V + j] = wk[W_SAVE_V, j]
            ms[S_D + j] = wk[W_SAVE_D, j]
        flags |= 16
    elif ff > 0:
        ms[S_FF], ms[S_FF + 1] = ffv[0], ffv[1]
    for j in range(2):
        if tau[j] > tlim[j] or tau[j] < -tlim[j]:
            tau[j] = tlim[j] if tau[j] > 0.0 else -tlim[j]
            flags |= 8
            if e[j] * tau[j] > 0.0:
                I[j] = iold[j]       # conditional integration: do not wind up into the limit
    for j in range(2):
        ms[S_TAU + j] = tau[j]
        tau_out[j] = tau[j]
    return flags


_F8 = np.dtype(np.float64)


def _flatten(arrays):
    """One float buffer holding every array, the arrays re-made as views into it, and the offsets."""
    sizes = [a.size for a in arrays]
    off = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    buf = np.empty(int(off[-1]))
    views = []
    for a, o in zip(arrays, off[:-1]):
        v = buf[o:o + a.size].reshape(a.shape)
        v[...] = a
        views.append(v)
    return buf, tuple(views), off


@njit
def controller_step_flat(pb, sb, lp, ls, q_sensor, t, ref, J_true, arm_true, tau_out):
    """:func:`controller_step` on parameters and state held in two flat buffers.

    The Python-facing entry: unboxing two buffers instead of 23 arrays saves ~1.3 µs a call.
    lp, ls are the offsets of :func:`_flatten`; the shapes are those of ``pack()``.
    """
    cp = (pb[lp[0]:lp[1]], pb[lp[1]:lp[2]], pb[lp[2]:lp[3]], pb[lp[3]:lp[4]], pb[lp[4]:lp[5]],
          pb[lp[5]:lp[6]].reshape((4, 4)), pb[lp[6]:lp[7]], pb[lp[7]:lp[8]], pb[lp[8]:lp[9]],
          pb[lp[9]:lp[10]])
    cs = (sb[ls[0]:ls[1]], sb[ls[1]:ls[2]], sb[ls[2]:ls[3]], sb[ls[3]:ls[4]], sb[ls[4]:ls[5]],
          sb[ls[5]:ls[6]].reshape((9, 9)), sb[ls[6]:ls[7]].reshape((21, 2)),
          sb[ls[7]:ls[8]].reshape((8, 4)), sb[ls[8]:ls[9]], sb[ls[9]:ls[10]].reshape((2, 9)),
          sb[ls[10]:ls[11]].reshape((2, 2)), sb[ls[11]:ls[12]].reshape((W_NW, 2)), sb[ls[12]:ls[13]])
    return controller_step(cp, cs, q_sensor, t, ref, J_true, arm_true, tau_out)


class Controller:
    """Thin class over :func:`controller_step`: ``reset()``, ``step(q_sensor, t, ref) -> τ``.

    ``step`` calls the compiled kernel's entry point directly (looked up once, so there is no
    per-call type dispatch) on parameters and state kept in two flat buffers
    (:func:`controller_step_flat`); ``cp``, ``cs`` are views into them, the tuples the
    closed-loop runner uses. ``step`` returns a copy of the torque, or writes it into ``out``
    (2,) and returns ``out`` (no allocation: the 2 ms-loop use). ``q_sensor`` (2,) and ``ref``
    (3, 2) as C-contiguous float64 arrays take the fast path; anything else is converted.
    """

    def __init__(self, params: ControllerParams = ControllerParams()):
        self.params = params
        cp, cs = params.pack()
        self._pb, self.cp, self._lp = _flatten(cp)
        self._sb, self.cs, self._ls = _flatten(cs)
        self._tau = np.zeros(2)
        self._Jt = params.model.base_params()
        self._at = np.asarray(params.model_rotor_inertia, float)
        self.flags = 0
        self._fn = compiled_entry(controller_step_flat, (
            self._pb, self._sb, self._lp, self._ls, np.zeros(2), 0.0, np.zeros((3, 2)),
            self._Jt, self._at, self._tau))

    @classmethod
    def from_scenario(cls, scenario) -> "Controller":
        """The controller a scenario describes (name, TOML path or Scenario), reference inside."""
        from ..sim.simulate import build_run
        from ..sim.scenario import Scenario, load_scenario
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        cparams, _cp, _cs, rp, *_ = build_run(sc, 1)
        ctl = cls(cparams)
        ctl._rp = rp
        ctl._ref = np.zeros((3, 2))
        return ctl

    @property
    def n(self) -> int:
        return 2

    @property
    def dt(self) -> float:
        return self.params.dt

    def reset(self) -> None:
        for v, a in zip(self.cs, self.params.fresh_state()):
            v[...] = a
        self.flags = 0

    def set_truth(self, J_true, armature_true) -> None:
        """What the oracle mass-matrix options see (the plant's true J and armature)."""
        self._Jt[:] = J_true
        self._at[:] = armature_true

    @property
    def sigma(self) -> np.ndarray:
        return self.cs[4].copy()

    @property
    def P(self) -> np.ndarray:
        return self.cs[5].copy()

    def step(self, q_sensor, t: float, ref=None, out=None) -> np.ndarray:
        if ref is None:
            from ..blocks.reference import reference_into
            reference_into(self._rp, float(t), self._ref)
            ref = self._ref
        if not (type(q_sensor) is np.ndarray and type(ref) is np.ndarray and q_sensor.dtype is _F8
                and ref.dtype is _F8 and q_sensor.shape == (2,) and ref.shape == (3, 2)
                and q_sensor.flags.c_contiguous and ref.flags.c_contiguous):
            q_sensor = np.ascontiguousarray(np.broadcast_to(np.asarray(q_sensor, float), (2,)))
            ref = np.ascontiguousarray(np.broadcast_to(np.asarray(ref, float), (3, 2)))
        if out is None:
            buf = self._tau
        elif (type(out) is np.ndarray and out.dtype is _F8 and out.shape == (2,)
              and out.flags.c_contiguous and out.flags.writeable):
            buf = out
        else:
            raise ValueError("out must be a writeable, C-contiguous float64 array of shape (2,)")
        self.flags = int(self._fn(self._pb, self._sb, self._lp, self._ls, q_sensor, float(t), ref,
                                  self._Jt, self._at, buf))
        return buf.copy() if out is None else out
