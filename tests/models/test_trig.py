"""``pidac.models.trig.sincos`` gives math.sin and math.cos bit for bit (compiled), over the
plant's range and far outside it (large arguments take libm's slow reduction path)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pidac._jit import njit
from pidac.models.trig import sincos


@njit(cache=False)
def _both(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])
    return s, c


def test_sincos_equals_sin_and_cos_bit_for_bit():
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-7, 7, 20000), rng.uniform(-1e6, 1e6, 2000), 10.0 ** rng.uniform(-300, 300, 2000),
                        [0.0, -0.0, math.pi, -math.pi / 2, 1e-310, 1e22, math.inf, math.nan]])
    s, c = _both(x)
    want_s = np.array([math.sin(v) if math.isfinite(v) else math.nan for v in x])
    want_c = np.array([math.cos(v) if math.isfinite(v) else math.nan for v in x])
    assert np.array_equal(s.view(np.int64)[np.isfinite(x)], want_s.view(np.int64)[np.isfinite(x)])
    assert np.array_equal(c.view(np.int64)[np.isfinite(x)], want_c.view(np.int64)[np.isfinite(x)])
    assert np.all(np.isnan(s[~np.isfinite(x)])) and np.all(np.isnan(c[~np.isfinite(x)]))


def test_the_single_call_is_used_where_libc_has_sincos():
    import ctypes
    import sys

    from pidac._jit import JIT_DISABLED
    from pidac.models import trig
    if JIT_DISABLED or not sys.platform.startswith("linux"):
        pytest.skip("the compiled call on Linux only")
    assert hasattr(ctypes.CDLL(None), "sincos")      # glibc and musl have it
    assert trig.sincos is not trig._two_calls
