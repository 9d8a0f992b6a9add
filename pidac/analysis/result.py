"""Named, frozen results of the analysis (python-control style: fields, not tuples).

Units: pole moduli per sample; frequencies Hz; gain margin dB; phase margin degrees; delay
margin samples of T; noise gain N m RMS of torque per rad RMS of white encoder noise; σ/φ
RMS of the ESDS boundary-layer variable per unit φ (≤ 1/3: the ESDS stays linear ~99.7 %
of the samples).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["JSON_KEYS", "AnalysisResult", "ConfigResult"]

JSON_KEYS = ("stable", "max_pole_modulus", "gain_margin_db", "phase_margin_deg", "delay_margin_samples",
             "noise_gain")


def _num(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


@dataclass(frozen=True)
class ConfigResult:
    """The loop frozen at one point of the reference (time t, angles q)."""
    t: float
    q: tuple
    lambda_min: float
    stable: bool
    max_pole_modulus: float
    critical_pole_hz: float
    critical_pole_modulus: float
    critical_damping: float
    gain_margin_db: float
    gain_reduction_margin_db: float
    phase_margin_deg: float
    delay_margin_samples: float
    noise_gain: float
    esds_sigma_rms: tuple          # σ/φ RMS under quantization: stage 1 per joint, then stage 2


@dataclass(frozen=True)
class AnalysisResult:
    """The scenario's sampled loop over its configurations, worst case first.

    ``stable``: the predicted verdict: stable at every configuration, or unstable only on a
    stretch of the reference whose growth factor ``pass_growth`` stays below
    ``growth_limit`` (the frozen-time growth over the longest unstable stretch);
    ``frozen_stable``: stable at every configuration. The margins are the worst over the
    configurations; ``critical_*`` are the least-damped pole pair at the configuration with
    the largest pole modulus. ``quasi_linear``: the same loop with each ESDS replaced by its
    random-input describing function under the quantization noise (dict, or None).
    """
    scenario: str
    delay: int
    stable: bool
    frozen_stable: bool
    max_pole_modulus: float
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_samples: float
    noise_gain: float
    critical_pole_hz: float
    critical_pole_modulus: float
    pass_growth: float
    growth_limit: float
    quantization_rms: float
    esds_linear: bool
    worst: ConfigResult
    configs: tuple
    quasi_linear: dict | None = None

    def to_dict(self) -> dict:
        """JSON-friendly dict (the JSON_KEYS first; ±inf as strings, NaN as null)."""
        d = {k: getattr(self, k) for k in JSON_KEYS}
        rest = asdict(self)
        for k in JSON_KEYS:
            rest.pop(k)
        d.update(rest)
        return _clean(d)


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        v = v.item()
    if isinstance(v, bool):
        return v
    if isinstance(v, float):
        return _num(v)
    return v
