"""A controller design the tuner varies: gains, LPF cut-off and the ESDS parameters.

The ESDS's linear region (paper Eq. 2-3) depends only on K = UR²/φ and S; φ sets the size of
the boundary layer. The tuner chooses K and S of each stage and then the smallest φ that
keeps the stage linear under the design noise, φ = σ_RMS / ``linear_fraction`` (σ_RMS of the
boundary-layer variable σ = S(x1 − y) + x2 from the closed loop), with UR² = K·φ: the
smallest UR², so a spike or jump that does saturate the ESDS moves its output by at most
UR²·T per sample. Units: Kp [N m/rad], Ki [N m/(rad s)] (``integral="time"``), Kd
[N m s/rad], cut-off Hz, K and S [1/s], UR² [rad/s² | rad/s³], φ [rad/s | rad/s²].
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .access import ESDSStage, LoopSpec

__all__ = ["Design", "apply_design", "design_of"]


@dataclass(frozen=True)
class Design:
    """Per-joint gains, LPF cut-off, ESDS K, S, φ per stage (subscripts 1, 2), discretization."""
    kp: tuple
    ki: tuple
    kd: tuple
    lpf_cutoff_hz: float
    esds_k: tuple            # K = UR²/φ of stage 1, 2
    esds_s: tuple
    esds_phi: tuple
    esds_method: str = "euler"

    @property
    def esds_ur2(self) -> tuple:
        """UR² per ESDS stage (rad/s², Eq. 2), from the boundary-layer gain K = UR²/φ: UR² = K·φ."""
        return tuple(float(k * p) for k, p in zip(self.esds_k, self.esds_phi))

    def controller_keys(self) -> dict:
        """The [controller] keys of a scenario (Table 2 subscripts read as stages)."""
        r = lambda v: [float(f"{x:.6g}") for x in v]
        return {"kp": r(self.kp), "ki": r(self.ki), "kd": r(self.kd),
                "lpf_cutoff_hz": float(f"{self.lpf_cutoff_hz:.6g}"), "esds": "stage",
                "esds_ur2": r(self.esds_ur2), "esds_s": r(self.esds_s), "esds_phi": r(self.esds_phi),
                "esds_method": self.esds_method, "esds_substeps": 1}


def _stage(d: Design, i: int, n: int) -> ESDSStage:
    return ESDSStage(ur2=(d.esds_ur2[i],) * n, s=(float(d.esds_s[i]),) * n, phi=(float(d.esds_phi[i]),) * n,
                     method=d.esds_method, substeps=1)


def apply_design(spec: LoopSpec, d: Design) -> LoopSpec:
    """``spec`` with the design's controller values."""
    n = spec.n
    return dataclasses.replace(spec, kp=tuple(map(float, d.kp)), ki=tuple(map(float, d.ki)),
                               kd=tuple(map(float, d.kd)), lpf_cutoff_hz=float(d.lpf_cutoff_hz),
                               esds1=_stage(d, 0, n), esds2=_stage(d, 1, n))


def design_of(spec: LoopSpec) -> Design:
    """The design a spec holds (joint 0's ESDS values for each stage)."""
    e1, e2 = spec.esds1, spec.esds2
    k = (e1.ur2[0] / e1.phi[0], e2.ur2[0] / e2.phi[0])
    return Design(kp=spec.kp, ki=spec.ki, kd=spec.kd, lpf_cutoff_hz=spec.lpf_cutoff_hz, esds_k=k,
                  esds_s=(e1.s[0], e2.s[0]), esds_phi=(e1.phi[0], e2.phi[0]), esds_method=e1.method)


def vector(d: Design) -> np.ndarray:
    """log of the free parameters: kp, ki, kd (per joint), cut-off, K1, S1, K2, S2."""
    return np.log(np.concatenate([d.kp, d.ki, d.kd, [d.lpf_cutoff_hz, d.esds_k[0], d.esds_s[0],
                                                      d.esds_k[1], d.esds_s[1]]]))


def from_vector(x: np.ndarray, n: int, phi, method: str) -> Design:
    v = np.exp(np.asarray(x, float))
    return Design(kp=tuple(v[:n]), ki=tuple(v[n:2 * n]), kd=tuple(v[2 * n:3 * n]), lpf_cutoff_hz=float(v[3 * n]),
                  esds_k=(float(v[3 * n + 1]), float(v[3 * n + 3])),
                  esds_s=(float(v[3 * n + 2]), float(v[3 * n + 4])), esds_phi=tuple(phi), esds_method=method)
