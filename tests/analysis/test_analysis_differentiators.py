"""The differentiator comparison's sine fit against the ESDS's exact z-domain response, and the
lag matching of the linear candidates."""
from __future__ import annotations

import math

import numpy as np

from pidac.analysis.differentiators import _sine_gain, candidates
from pidac.analysis.esds_lin import esds_frequency_response
from pidac.blocks.esds import CascadeESDS, ESDSParams

T = 2e-3


def test_sine_fit_equals_the_exact_esds_response():
    make = lambda: CascadeESDS(ESDSParams(1500.0, 160.0, 2.0, T), ESDSParams(1500.0, 150.0, 20.0, T), n=1)
    for f in (1.0, 5.0, 20.0):
        w = 2 * math.pi * f
        exact = esds_frequency_response(1500.0, 160.0, 2.0, T, [f])[0] / (1j * w)
        assert abs(_sine_gain(make, f, amp=1e-3) / exact - 1) < 1e-6     # 1 mrad: inside the layer


def test_linear_candidates_are_matched_to_the_esds_lag_at_5_hz():
    c = candidates()
    target = np.angle(_sine_gain(c["ESDS (Table 2, Euler)"], 5.0))
    for name, make in c.items():
        if name.startswith(("backward", "Kalman")):
            assert abs(np.angle(_sine_gain(make, 5.0)) - target) < 1e-3
