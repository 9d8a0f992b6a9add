"""Encoder quantization (Table 1: 2π/4000)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pidac.blocks.encoder import PAPER_RESOLUTION, Encoder, EncoderParams, quantize_into
from reference.naive import quantize

RES = 2 * math.pi / 4000


def test_paper_resolution():
    assert PAPER_RESOLUTION == RES
    assert EncoderParams().resolution == RES and EncoderParams().mode == "round"


@pytest.mark.parametrize("mode", ["round", "floor"])
def test_quantization_levels_and_error_bound(mode):
    rng = np.random.default_rng(60)
    q = rng.uniform(-4 * math.pi, 4 * math.pi, 20000)
    enc = Encoder(EncoderParams(RES, mode))
    out = np.concatenate([enc.read(q[i : i + 2]) for i in range(0, len(q), 2)])
    counts = out / RES
    assert np.max(np.abs(counts - np.round(counts))) < 1e-9           # on the 2π/4000 grid
    err = q - out
    if mode == "round":
        assert np.max(np.abs(err)) <= RES / 2 * (1 + 1e-9)
        assert abs(np.mean(err)) < 0.02 * RES                          # unbiased
    else:
        assert err.min() >= -1e-12 and err.max() < RES * (1 + 1e-9)
        assert np.mean(err) == pytest.approx(RES / 2, rel=0.02)        # truncation bias res/2
    np.testing.assert_allclose(out, quantize(q, RES, mode), rtol=0, atol=1e-12)


def test_round_vs_floor_by_hand():
    q = np.array([0.4 * RES, 0.6 * RES, -0.4 * RES, -0.6 * RES, 3.2 * RES, -3.7 * RES])
    r = Encoder(EncoderParams(RES, "round")).read(q) / RES
    f = Encoder(EncoderParams(RES, "floor")).read(q) / RES
    np.testing.assert_allclose(r, [0, 1, 0, -1, 3, -4], atol=1e-12)
    np.testing.assert_allclose(f, [0, 0, -1, -1, 3, -4], atol=1e-12)


def test_resolution_zero_passes_through():
    rng = np.random.default_rng(61)
    q = rng.normal(size=2)
    np.testing.assert_array_equal(Encoder(EncoderParams(0.0)).read(q), q)
    out = np.empty(2)
    quantize_into(q, 0.0, True, out)
    np.testing.assert_array_equal(out, q)


def test_small_motion_is_invisible():
    """Motions below half a count never show in "round" mode (that is what the ESDS sees)."""
    enc = Encoder()
    for d in np.linspace(-0.49, 0.49, 11) * RES:
        out = enc.read((d, 1.0 + d))
        assert out[0] == 0.0
        assert abs(out[1] - (1.0 + d)) <= RES / 2 * (1 + 1e-9)


@pytest.mark.parametrize("kw", [dict(resolution=-1e-3), dict(resolution=float("nan")),
                                dict(resolution=math.inf), dict(mode="ceil")])
def test_params_rejected(kw):
    with pytest.raises(ValueError):
        EncoderParams(**kw)


def test_nonfinite_readings_pass_through_the_quantizer():
    """NaN/inf stay NaN/inf (the controller's input check must see them, not floor(NaN) garbage)."""
    out = Encoder().read([math.nan, math.inf])
    assert math.isnan(out[0]) and out[1] == math.inf
