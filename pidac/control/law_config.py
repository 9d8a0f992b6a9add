"""The baseline laws' options (``[controller.law]`` of a scenario), declared once.

Used by the controller kinds ``ctc``, ``pd-gravity``, ``tdc``, ``indi`` and ``slotine-li``
(:mod:`pidac.control.law_controller`); PID and PID-DAC ignore them. Where the model of a law
comes from (CTC's M̂, ĥ; PD + gravity's ĝ) is ``[controller] mass_matrix`` ("nominal",
"estimate" = the online identifier's σ̂, "oracle" = the true model, "scaled-true" = s·M_true
with the true ĥ), as for the DAC term.

Gains: ``gains = "rule"`` (default) takes every gain from the one rule of
:mod:`pidac.control.laws.gains` (the same error poles for every law, one bandwidth, one margin);
``"explicit"`` takes ``kp``, ``kd``, ``ki`` per joint, in the units each law uses:

| kind | kp | kd | ki |
|---|---|---|---|
| ctc | 1/s² | 1/s | 1/s³ |
| tdc, indi | 1/s² | 1/s | (unused) |
| pd-gravity | N m/rad | N m s/rad | (unused) |
| slotine-li | Λ [1/s] | K_D [N m s/rad] | (unused) |

The remaining fields refine one law each; ``None`` means "the rule's value".
"""
from __future__ import annotations

from dataclasses import dataclass

from ..params import check, param

__all__ = ["LAW_KINDS", "LawConfig"]

#: controller kinds built by :class:`pidac.control.law_controller.LawController`
LAW_KINDS = ("ctc", "pd-gravity", "tdc", "indi", "slotine-li")
_G = "pidac.control.laws.gains"


@dataclass(frozen=True)
class LawConfig:
    """Options of the baseline laws (module docstring)."""
    gains: str = param("rule", doc="every gain from the one gain rule, or kp/kd/ki given here",
                       choices=("rule", "explicit"), source=_G)
    kp: tuple[float, ...] | None = param(None, doc="explicit proportional gain per joint (units: module "
                                         "docstring)", ge=0, le=1e7)
    kd: tuple[float, ...] | None = param(None, doc="explicit derivative gain per joint", ge=0, le=1e5)
    ki: tuple[float, ...] | None = param(None, doc="explicit integral gain per joint (ctc)", ge=0, le=1e9)
    tdc_mbar_scale: float | None = param(None, doc="TDC: c of M̄ = c·M̂(θ0); None: the rule's (centre of "
                                         "the stable interval)", gt=0, le=10, source=_G)
    tdc_accel_delay: int = param(0, doc="TDC: θ̈(k-1) = the newest ESDS estimate (0) or the one before (1)",
                                 ge=0, le=1, source="Hsia and Gao 1990")
    indi_adaptive: bool = param(True, doc="INDI: estimate the control effectiveness Ĝ online",
                                source="Smeur et al. 2016")
    indi_estimate: str = param("elements", doc="INDI: LMS on every entry of Ĝ (Paparazzi) or one scale per "
                               "actuator", choices=("elements", "columns"))
    indi_cutoff_hz: float | None = param(None, doc="INDI: the one filter's cut-off; None: the rule's ω/2π",
                                         unit="Hz", gt=0, le=249)
    indi_g_factor: float = param(2.0, doc="INDI: Ĝ clamped within this factor of G0 = M̂(θ0)⁻¹",
                                 gt=1, le=100, source="Paparazzi INDI_ALLOWED_G_FACTOR")
    indi_mu: float | None = param(None, doc="INDI: NLMS step per sample; None: the rule's ω_i·T", ge=0, lt=2)
    slotine_gamma_scale: float = param(1.0, doc="Slotine-Li: Γ = this times the rule's Γ", ge=0, le=1e6,
                                       source=_G)
    slotine_box_factor: float = param(3.0, doc="Slotine-Li: projection box σ0/f .. σ0·f per parameter "
                                      "(sign-aware)", gt=1, le=1e6, source=_G)
    slotine_projection: bool = param(True, doc="Slotine-Li: project σ̂ onto the box (off: an unbounded box)")

    def __post_init__(self):
        for name in ("kp", "kd", "ki"):
            v = getattr(self, name)
            if isinstance(v, (list, tuple)):
                object.__setattr__(self, name, tuple(float(x) for x in v))
        check(self, "law.")

    def explicit(self, name: str, n: int, default: float | None = None) -> tuple:
        """The explicit gain ``name`` as n values; ValueError (one line) if missing or of the wrong length."""
        v = getattr(self, name)
        if v is None:
            if default is not None:
                return (float(default),) * n
            raise ValueError(f"controller.law.gains = 'explicit' needs controller.law.{name} (one value per joint)")
        if len(v) == 1:
            return tuple(v) * n
        if len(v) != n:
            raise ValueError(f"controller.law.{name} needs one value per joint ({n}), got {list(v)}")
        return tuple(v)
