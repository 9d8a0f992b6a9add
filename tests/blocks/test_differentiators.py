"""Levant, backward difference + low-pass, constant-acceleration Kalman: against naive twins,
exactness on polynomials, and the closed-form transfer function."""
from __future__ import annotations

import math

import numpy as np
import pytest
from reference.naive_diff import bd_naive, kalman_naive, levant_naive

from pidac.blocks.backward_difference import (
    BackwardDifference,
    BackwardDifferenceParams,
)
from pidac.blocks.kalman import KalmanCA, KalmanParams
from pidac.blocks.levant import LAMBDAS, Levant, LevantParams

T = 2e-3
RES = 2 * math.pi / 4000


def _signal(n=1500, seed=4):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    y = 0.4 * np.sin(2.1 * t) + 0.1 * np.sin(9.0 * t + 1.0)
    return RES * np.round((y + 1e-4 * rng.normal(size=n)) / RES)      # quantized: both regimes


@pytest.mark.parametrize("method, substeps", [("explicit", 1), ("explicit", 4), ("implicit", 1)])
@pytest.mark.parametrize("order", [1, 2, 3])
def test_levant_kernel_matches_naive_twin(order, method, substeps):
    y = _signal(600)
    p = LevantParams(order=order, lipschitz=30.0, dt=T, method=method, substeps=substeps)
    d = Levant(p, n=1)
    d.reset(y[0])
    got = []
    for yk in y:
        d.step([yk])
        got.append(d.estimates[0].copy())
    ref = levant_naive(y, order, 30.0, LAMBDAS[order], T, method, substeps)
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("method", ["explicit", "implicit"])
def test_levant_second_order_is_exact_on_a_parabola(method):
    """f = c t²/2 has f''' = 0 ≤ L. Implicit: converges exactly to z2 = c and, being backward
    Euler (z0 = y, z1 = the backward difference), z1 = c(t − T/2); explicit: chatters within a
    few λ0·L·h (Levant's accuracy of sampled differentiation)."""
    c = 1.7
    d = Levant(LevantParams(order=2, lipschitz=5.0, dt=T, method=method), n=1)
    d.reset(0.0)
    for k in range(6000):
        v, a = d.step([0.5 * c * (k * T) ** 2])
    t = 5999 * T
    if method == "implicit":
        assert abs(a[0] - c) < 1e-6
        assert abs(v[0] - c * (t - T / 2)) < 1e-6
    else:
        assert abs(a[0] - c) < 5 * 1.1 * 5.0 * T
        assert abs(v[0] - c * t) < 2 * c * T                 # an O(T) time shift, as implicit


def test_levant_implicit_sticks_without_chattering_on_a_constant():
    d = Levant(LevantParams(order=2, lipschitz=50.0, dt=T, method="implicit"), n=2)
    d.reset([0.3, -0.2])
    for _ in range(200):
        v, a = d.step([0.3, -0.2])
    assert np.all(v == 0.0) and np.all(a == 0.0)


@pytest.mark.parametrize("order", [1, 2])
def test_backward_difference_matches_lfilter(order):
    y = _signal()
    p = BackwardDifferenceParams(order=order, cutoff_hz=25.0, dt=T)
    d = BackwardDifference(p, n=1)
    d.reset(y[0])
    out = np.array([np.concatenate(d.step([yk])) for yk in y])
    v, a = bd_naive(y, order, 25.0, T)
    np.testing.assert_allclose(out[:, 0], v, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(out[:, 1], a, rtol=1e-10, atol=1e-6)


def test_backward_difference_sine_response_is_the_closed_form():
    from scipy import signal
    p = BackwardDifferenceParams(order=2, cutoff_hz=30.0, dt=T)
    b, a = signal.butter(2, 30.0, fs=1 / T)
    f = 5.0
    w = 2 * math.pi * f
    d = BackwardDifference(p, n=1)
    d.reset(0.0)
    n = 4000
    v = np.array([d.step([math.sin(w * k * T)])[0][0] for k in range(n)])
    k = np.arange(n)[2000:]
    A = np.column_stack([np.cos(w * k * T), -np.sin(w * k * T)])
    (re, im), *_ = np.linalg.lstsq(A, v[2000:], rcond=None)
    G = complex(re, im) / (-1j)
    z = np.exp(1j * w * T)
    Gref = np.polyval(b[::-1], 1 / z) / np.polyval(a[::-1], 1 / z) * (1 - 1 / z) / T
    assert abs(G / Gref - 1) < 1e-9


def test_kalman_matches_iterated_riccati_twin_and_is_exact_on_a_parabola():
    y = _signal()
    p = KalmanParams(q=2e3, dt=T)
    d = KalmanCA(p, n=1)
    d.reset(y[0])
    out = np.array([np.concatenate(d.step([yk])) for yk in y])
    ref, K = kalman_naive(y, 2e3, p.r, T)
    np.testing.assert_allclose(p.gain(), K, rtol=1e-8)
    np.testing.assert_allclose(out[:, 0], ref[:, 1], rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(out[:, 1], ref[:, 2], rtol=1e-7, atol=1e-6)
    d.reset(0.0)
    for k in range(8000):
        v, a = d.step([0.5 * 1.3 * (k * T) ** 2])
    assert abs(a[0] - 1.3) < 1e-6 and abs(v[0] - 1.3 * 7999 * T) < 1e-6


@pytest.mark.parametrize("make", [lambda: LevantParams(order=6), lambda: LevantParams(lipschitz=-1.0),
                                  lambda: LevantParams(method="rk4"), lambda: LevantParams(method="implicit", substeps=2),
                                  lambda: LevantParams(lambdas=(1.0,)), lambda: BackwardDifferenceParams(order=3),
                                  lambda: BackwardDifferenceParams(cutoff_hz=300.0), lambda: KalmanParams(q=0.0),
                                  lambda: KalmanParams(r=float("nan"))])
def test_bad_parameters_raise_one_line(make):
    with pytest.raises(ValueError) as e:
        make()
    assert "\n" not in str(e.value)
