"""The controller's options, declared once (``[controller]`` and ``[controller.identification]``).

These frozen dataclasses are the single declaration of every controller option: the scenario
schema (``pidac.sim.schema``) is derived from them, and the blocks' parameter objects
(:class:`~pidac.blocks.pid.PIDParams`, :class:`~pidac.blocks.esds.ESDSParams` ...) are derived
from them by the methods below. Per-joint values are tuples of n (one per joint); the paper's
defaults are for its 2-link arm. Defaults are the paper's (Table 2, Eq. 1) unless the field's
doc says "not in the paper".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..blocks.backward_difference import BackwardDifferenceParams
from ..blocks.dac import LPF_POSITIONS, MEMORIES
from ..blocks.encoder import PAPER_RESOLUTION, EncoderParams
from ..blocks.esds import ESDSParams
from ..blocks.kalman import KalmanParams
from ..blocks.levant import LevantParams
from ..blocks.filters import LowPassParams
from ..blocks.online_id import IdentificationConfig
from ..blocks.pid import PIDParams
from ..params import check, param
from .law_config import LAW_KINDS, LawConfig

__all__ = ["FALLBACKS", "FEEDFORWARDS", "KINDS", "MASS_SOURCES", "ControllerConfig", "IdentificationConfig"]

KINDS = ("pid", "pidac") + LAW_KINDS      # the baselines: pidac.control.law_controller
DIFFERENTIATORS = ("esds", "levant", "backward-difference", "kalman")
MASS_SOURCES = ("nominal", "estimate", "oracle", "zero", "scaled-true")
FALLBACKS = ("none", "projection", "nominal")
FEEDFORWARDS = ("none", "gravity", "gravity+friction")
_T2 = "Table 2"


@dataclass(frozen=True)
class ControllerConfig:
    """PID, PID-DAC (Eq. 1) or PID-DAC with online identification (Fig. 4), and the input checks.

    Per-joint tuples must have one value per joint of the arm (checked when the controller is
    built on a model). The Table 2 ESDS values are subscripted 1, 2: read as the ESDS stage
    (``esds = "stage"``, 1 = angle → velocity, 2 = velocity → acceleration, the same for every
    joint) or as the joint (``"joint"``, 2-joint arms only).
    """
    kind: str = param("pidac", doc="the control law", choices=KINDS, source="Fig. 2")
    mass_matrix: str = param("nominal", doc="M for the DAC term: the model's, the estimate M̂(σ̂), the "
                             "true one (study), 0, or s·M_true (study)",
                             choices=MASS_SOURCES, source="Eq. 1")
    mass_scale: float = param(1.0, doc="s in s·M_true for mass_matrix = 'scaled-true'", ge=0, le=10)
    mhat_fallback: str = param("projection", doc="when M̂ is not positive definite: use it, project it, "
                               "or use the nominal M", choices=FALLBACKS)
    memory: str = param("applied", doc="Eq. 1's τ(kT⁻): the applied torque, the filter's input, or the "
                        "DAC part only", choices=MEMORIES, source="Eq. 1")
    lpf_position: str = param("dac-path", doc="where the low-pass acts: on the DAC path, the whole "
                              "torque, or nowhere", choices=LPF_POSITIONS, source="Sec. 4")
    lpf_cutoff_hz: float = param(4.0, doc="first-order Butterworth cut-off", unit="Hz", gt=0, le=249,
                                 source="Sec. 4")
    kp: tuple[float, ...] = param((1.5, 1.5), doc="proportional gain per joint", unit="N m/rad", ge=0,
                                  le=1e4, source=_T2)
    ki: tuple[float, ...] = param((0.05, 0.05), doc="integral gain per joint", unit="N m/(rad s)", ge=0,
                                  le=1e4, source=_T2)
    kd: tuple[float, ...] = param((1.5, 1.5), doc="derivative gain per joint", unit="N m s/rad", ge=0,
                                  le=1e4, source=_T2)
    integral: str = param("time", doc="∫e dt, or Σe over samples", choices=("time", "sum"))
    integral_limit: float | None = param(None, doc="clamp on |∫e|; None = none", gt=0)
    esds: str = param("stage", doc="Table 2's subscripts 1, 2 read as the ESDS stage or as the joint",
                      choices=("stage", "joint"), source=_T2)
    esds_ur2: tuple[float, ...] = param((1500.0, 1500.0), doc="ESDS UR², subscripts 1, 2",
                                        unit="rad/s² (stage 2: rad/s³)", gt=0, le=1e9, source=_T2)
    esds_s: tuple[float, ...] = param((160.0, 150.0), doc="ESDS S, subscripts 1, 2", unit="1/s", gt=0,
                                      le=1e9, source=_T2)
    esds_phi: tuple[float, ...] = param((2.0, 20.0), doc="ESDS boundary layer φ, subscripts 1, 2",
                                        unit="rad/s (stage 2: rad/s²)", gt=0, le=1e9, source=_T2)
    esds_method: str = param("euler", doc="ESDS discretization", choices=("euler", "semi-implicit"))
    esds_substeps: int = param(1, doc="ESDS sub-steps per sample", ge=1, le=1000)
    differentiator: str = param("esds", doc="velocity and acceleration from the encoder: the ESDS twice "
                                "(the paper), Levant's robust exact differentiator, a backward difference "
                                "with a low-pass, or a constant-acceleration Kalman filter (not in the paper)",
                                choices=DIFFERENTIATORS, source="Eq. 2-3 (ESDS)")
    levant_order: int = param(2, doc="Levant: differentiator order", ge=2, le=5, source="Levant 2003")
    levant_lipschitz: float = param(1e3, doc="Levant: Lipschitz bound L of the order-th derivative",
                                    unit="rad/s^(order+1)", gt=0, le=1e12)
    levant_method: str = param("implicit", doc="Levant: discretization", choices=("explicit", "implicit"))
    bd_order: int = param(2, doc="backward difference: order of its Butterworth low-pass", ge=1, le=2)
    bd_cutoff_hz: float = param(89.7, doc="backward difference: low-pass cut-off (default: the ESDS's "
                                "phase at 5 Hz matched)", unit="Hz", gt=0, le=249)
    kalman_q: float = param(3.53e-4, doc="Kalman: jerk spectral density (default r·31⁶: the ESDS's phase "
                            "at 5 Hz matched)", unit="rad²/s⁵", gt=0, le=1e12)
    kalman_r: float | None = param(None, doc="Kalman: measurement variance; None = the encoder's "
                                   "quantization res²/12", unit="rad²", gt=0)
    model_payload: float | None = param(None, doc="payload the controller's model assumes; None: the "
                                        "initial one", unit="kg", ge=0, le=100)
    model_rotor_inertia: str | tuple[float, ...] = param(
        "plant", doc="rotor inertia the controller knows: the plant's, none, or values per joint",
        unit="kg m²", choices=("plant", "none"), ge=0, le=1.0)
    feedforward: str = param("none", doc="identified feedforward from σ̂ (not in the paper)",
                             choices=FEEDFORWARDS)
    feedforward_source: str = param("identified", doc="σ of the feedforward: the identifier's σ̂, or the "
                                    "model's nominal σ (a URDF's inertias and <dynamics> friction) with the "
                                    "identification disabled (not in the paper)",
                                    choices=("identified", "nominal"), source="issue 21")
    torque_limit: str | tuple[float, ...] | None = param(
        None, doc="controller-side saturation per joint, with anti-windup: none, the actuator's limits "
        "('effort': the URDF's <limit effort>, the paper arm's arm.torque_limit), or values",
        unit="N m", choices=("effort",), gt=0)
    glitch_threshold: float = param(0.2, doc="a larger jump in one sample is a glitch", unit="rad", gt=0,
                                    le=10)
    glitch_resync: int = param(5, doc="consecutive agreeing jumps accepted as the new level", ge=1)
    angle_limit: float = param(2 * math.pi, doc="|θ_m| beyond it is a sensor fault", unit="rad", gt=0,
                               le=100)
    encoder_resolution: float = param(PAPER_RESOLUTION, doc="encoder step (0 = ideal)", unit="rad", ge=0,
                                      le=0.1, source="Table 1 (2π/4000)")
    encoder_rounding: str = param("round", doc="mid-tread rounding or a truncating counter",
                                  choices=("round", "floor"))
    stale_detect: bool = param(True, doc="flag a reading that has not changed on any joint for longer "
                               "than the motion allows (STALE), predict the angle θ_d - e0 meanwhile and "
                               "pause the identifier (not in the paper; pidac.control.phases)")
    stale_counts: float = param(5.0, doc="stale once a joint should have moved this many encoder counts "
                                "(at min(its count rate at its last change, |θ̇_d|), see stale_follow) since "
                                "its reading last changed; 5: with 2 mrad of noise (1.3 counts) 3 counts flagged noisy readings "
                                "(not in the paper)", unit="counts", gt=0, le=1e6)
    stale_follow: float = param(0.5, doc="a joint counts towards stale_counts only while it follows the "
                                "command: its count rate of the sign of θ̇_d and at least this fraction of "
                                "|θ̇_d| (not in the paper)", ge=0, le=1)
    stale_error: float = param(0.01, doc="... and only while its tracking error is within this (6 counts of "
                               "2π/4000): an arm further off its reference may be stalled or correcting, which "
                               "a frozen encoder cannot be told from (not in the paper)", unit="rad", gt=0, le=10)
    stale_limit: float = param(0.3, doc="stale for longer than this: the safe output stale_action, flag "
                               "STALE_LIMIT (not in the paper)", unit="s", gt=0, le=1e6)
    stale_action: str = param("brake", doc="the safe output past stale_limit: hold the last torque, command "
                              "zero, or zero and the brake (in pidac.simulate the brake locks the arm where "
                              "it is, as the plant server does; the real-time client: SafeStopPolicy.on_stale) "
                              "(not in the paper)", choices=("hold", "zero", "brake"))
    stale_resume: str = param("latch", doc="after the safe output: latch keeps it, flag STALE_LIMIT up, until "
                              "reset() (an encoder frozen past stale_limit is a fault to inspect, as a drive "
                              "latches an encoder fault; the real-time client: SafeStopPolicy.stale_latch); "
                              "thaw restarts the controller at the next changed reading, which may be far "
                              "off the reference (both Panda designs diverged after a 1 s freeze at 9.83 s) "
                              "(not in the paper)", choices=("latch", "thaw"))
    identification: IdentificationConfig = IdentificationConfig()
    law: LawConfig = LawConfig()

    def __post_init__(self):
        for name in ("kp", "ki", "kd", "esds_ur2", "esds_s", "esds_phi", "torque_limit"):
            v = getattr(self, name)
            if isinstance(v, (list, tuple)):
                object.__setattr__(self, name, tuple(float(x) for x in v))
        if isinstance(self.model_rotor_inertia, (list, tuple)):
            object.__setattr__(self, "model_rotor_inertia", tuple(float(x) for x in self.model_rotor_inertia))
        check(self)
        for name in ("esds_ur2", "esds_s", "esds_phi"):
            if len(getattr(self, name)) != 2:
                raise ValueError(f"{name} needs the two Table 2 values (subscripts 1, 2), got "
                                 f"{list(getattr(self, name))}")
        i = self.identification
        if self.feedforward_source == "nominal" and (i.enabled or self.feedforward == "none"):
            raise ValueError("feedforward_source = 'nominal' is the model's fixed σ: it needs a feedforward "
                             "and [controller.identification] enabled = false")
        if (self.mass_matrix == "estimate" and not i.enabled) or (
                self.feedforward != "none" and not i.enabled and self.feedforward_source == "identified"):
            raise ValueError(f"mass_matrix = '{self.mass_matrix}' / feedforward = '{self.feedforward}' "
                             "need [controller.identification] enabled = true")
        if self.kind in LAW_KINDS:
            self._check_law()

    def _check_law(self) -> None:
        """The combinations the baseline laws do not have (one-line errors)."""
        if self.kind in ("ctc", "pd-gravity") and self.mass_matrix == "zero":
            raise ValueError(f"kind = '{self.kind}' needs a model: mass_matrix = 'zero' has none")
        if self.kind == "pd-gravity" and self.mass_matrix == "scaled-true":
            raise ValueError("kind = 'pd-gravity' uses ĝ only: mass_matrix 'scaled-true' does not apply")
        if self.kind == "slotine-li" and self.identification.enabled:
            raise ValueError("kind = 'slotine-li' adapts its own σ̂: [controller.identification] must be disabled")
        if self.feedforward != "none":
            raise ValueError(f"kind = '{self.kind}': controller.feedforward is for pid and pidac only")

    def per_joint(self) -> dict[str, tuple]:
        """The per-joint tuples (name → value), to check against the model's n."""
        out = {k: getattr(self, k) for k in ("kp", "ki", "kd")}
        if isinstance(self.torque_limit, tuple):
            out["torque_limit"] = self.torque_limit
        if isinstance(self.model_rotor_inertia, tuple):
            out["model_rotor_inertia"] = self.model_rotor_inertia
        return out

    def check_joints(self, n: int) -> None:
        """Raise ValueError unless every per-joint tuple has n values (and the ESDS reading fits)."""
        for name, v in self.per_joint().items():
            if len(v) != n:
                raise ValueError(f"controller.{name} needs one value per joint ({n}), got {list(v)}")
        if self.esds == "joint" and n != 2:
            raise ValueError(f"controller.esds = 'joint' reads Table 2's subscripts as joints 1, 2; "
                             f"the arm has {n} joints")

    # ---- the blocks' parameter objects, derived
    def pid_params(self, dt: float) -> PIDParams:
        """The PID block's parameters (Kp, Ki, Kd per joint, integral mode and clamp) for sample time dt (s)."""
        lim = math.inf if self.integral_limit is None else self.integral_limit
        return PIDParams(kp=self.kp, ki=self.ki, kd=self.kd, dt=dt, integral=self.integral,
                         integral_limit=lim)

    def esds_params(self, stage: int, dt: float) -> ESDSParams:
        """ESDS of ``stage`` (1: angle → velocity, 2: velocity → acceleration) from Table 2's values."""
        tab = (self.esds_ur2, self.esds_s, self.esds_phi)
        if self.esds == "stage":
            ur2, s, phi = (v[stage - 1] for v in tab)
        else:
            ur2, s, phi = (tuple(v) for v in tab)
        return ESDSParams(ur2=ur2, s=s, phi=phi, dt=dt, substeps=self.esds_substeps,
                          method=self.esds_method)

    def differentiator_pack(self, dt: float) -> np.ndarray:
        """The pack of the chosen non-ESDS differentiator (empty for the ESDS)."""
        if self.differentiator == "levant":
            return LevantParams(self.levant_order, self.levant_lipschitz, dt, self.levant_method).pack()
        if self.differentiator == "backward-difference":
            return BackwardDifferenceParams(self.bd_order, self.bd_cutoff_hz, dt).pack()
        if self.differentiator == "kalman":
            r = self.kalman_r if self.kalman_r is not None else max(self.encoder_resolution, 1e-9) ** 2 / 12
            return KalmanParams(q=self.kalman_q, r=r, dt=dt).pack()
        return np.zeros(0)

    def lpf_params(self, dt: float) -> LowPassParams:
        """The DAC path's low-pass filter parameters (``lpf_cutoff_hz`` Hz, Fig. 2) for sample time dt (s)."""
        return LowPassParams(self.lpf_cutoff_hz, dt)

    def encoder_params(self) -> EncoderParams:
        """The encoder's parameters (resolution in rad, rounding)."""
        return EncoderParams(self.encoder_resolution, self.encoder_rounding)

    def label(self) -> str:
        """A short name: pid, pid+ff, pidac, pidac-si, pidac-oracle, ctc-oracle, tdc ..."""
        if self.kind == "ctc":
            return f"ctc-{self.mass_matrix}"
        if self.kind == "pd-gravity":
            return self.kind + ("" if self.mass_matrix == "nominal" else f"-{self.mass_matrix}")
        if self.kind in LAW_KINDS:
            return self.kind
        if self.kind == "pid":
            return "pid" + ("+ff" if self.feedforward != "none" else "")
        if self.mass_matrix == "estimate":
            return "pidac-si"
        return "pidac" if self.mass_matrix == "nominal" else f"pidac-{self.mass_matrix}"
