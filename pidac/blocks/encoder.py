"""Incremental encoder: the controller sees angles quantized to a resolution (Table 1: 2π/4000).

    θ_meas = res · round(θ / res)      (mode "round", mid-tread, unbiased; default)
    θ_meas = res · floor(θ / res)      (mode "floor", a counter that truncates)

>>> import numpy as np
>>> from pidac.blocks.encoder import Encoder, EncoderParams
>>> res = 2 * np.pi / 4000
>>> Encoder().read(np.array([0.4 * res, 0.6 * res, -0.6 * res])) / res
array([ 0.,  1., -1.])
>>> Encoder(EncoderParams(mode="floor")).read(np.array([0.6 * res, -0.4 * res])) / res
array([ 0., -1.])
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit

__all__ = ["EncoderParams", "Encoder", "quantize_into", "PAPER_RESOLUTION"]

PAPER_RESOLUTION = 2.0 * math.pi / 4000.0


@njit
def quantize_into(q, res, floor_mode, out):
    """out[j] = res·round(q[j]/res) (or floor); res <= 0 and non-finite q pass through unchanged."""
    for j in range(q.shape[0]):
        if res <= 0.0 or not math.isfinite(q[j]):
            out[j] = q[j]
        elif floor_mode:
            out[j] = res * math.floor(q[j] / res)
        else:
            out[j] = res * math.floor(q[j] / res + 0.5)


@dataclass(frozen=True)
class EncoderParams:
    """resolution [rad] (Table 1: 2π/4000; 0 = ideal sensor) and rounding mode."""
    resolution: float = PAPER_RESOLUTION
    mode: str = "round"

    def __post_init__(self):
        if not (math.isfinite(self.resolution) and self.resolution >= 0):
            raise ValueError(f"encoder resolution must be finite and >= 0, got {self.resolution}")
        if self.mode not in ("round", "floor"):
            raise ValueError(f"encoder mode must be 'round' or 'floor', got {self.mode!r}")


class Encoder:
    """Thin class over :func:`quantize_into`."""

    def __init__(self, params: EncoderParams = EncoderParams()):
        self.params = params
        self._floor = params.mode == "floor"

    def read(self, q) -> np.ndarray:
        """The encoder reading of the true angles q (rad): quantized to the resolution (2π/4000 rad in the
        paper), rounded or floored."""
        q = np.asarray(q, dtype=float)
        out = np.empty_like(q)
        quantize_into(q, self.params.resolution, self._floor, out)
        return out
