"""Torque low-pass (first-order Butterworth) and the 4th-order state-variable filter.

Truth: the bilinear-transform coefficients worked out by hand, scipy.signal.freqz / lfilter,
the transfer function ω⁴/(s+ω)⁴ (and s·F, s²·F) discretized by scipy from its *polynomial*
form (not from the package's state-space matrices), and finite differences of state 0.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from pidac.blocks.filters import LowPass, LowPassParams, SVF, SVFParams, lpf_reset, lpf_step, svf_step

T = 2e-3


# ----------------------------------------------------------------------------- low-pass

def test_lpf_coefficients_by_hand():
    """H(s) = ωc/(s+ωc) with s = (2/T)(z-1)/(z+1), pre-warped: K = tan(π fc T)."""
    K = math.tan(math.pi * 4.0 * T)
    b0, b1, a1 = LowPassParams(4.0, T).pack()
    assert b0 == pytest.approx(K / (1 + K), rel=1e-13)
    assert b1 == pytest.approx(K / (1 + K), rel=1e-13)
    assert a1 == pytest.approx((K - 1) / (K + 1), rel=1e-13)


@pytest.mark.parametrize("fc", [4.0, 1.0, 40.0])
def test_lpf_dc_gain_and_minus_3db_at_cutoff(fc):
    b, a = LowPassParams(fc, T).coefficients()
    _, H = signal.freqz(b, a, worN=[0.0, fc, 2 * fc], fs=1 / T)
    assert abs(abs(H[0]) - 1.0) < 1e-12
    assert abs(abs(H[1]) - 1 / math.sqrt(2)) < 1e-9
    assert abs(H[2]) < abs(H[1])


def test_lpf_step_response_and_reset():
    f = LowPass(LowPassParams(4.0, T), n=2)
    ys = np.array([f.step((1.0, -2.0)) for _ in range(1500)])
    np.testing.assert_allclose(ys[-1], [1.0, -2.0], rtol=1e-12)
    assert np.all(np.diff(ys[:, 0]) >= 0)                          # monotone, no overshoot
    # time constant of the analog prototype: 63 % after about 1/(2π fc) = 39.8 ms
    k63 = np.argmax(ys[:, 0] >= 1 - math.exp(-1))
    assert abs(k63 * T - 1 / (2 * math.pi * 4.0)) < 2 * T
    f.reset((0.3, -0.7))
    for _ in range(20):
        np.testing.assert_allclose(f.step((0.3, -0.7)), [0.3, -0.7], rtol=1e-14)


def test_lpf_class_equals_lfilter():
    rng = np.random.default_rng(30)
    u = rng.normal(size=(3000, 2))
    b, a = LowPassParams(4.0, T).coefficients()
    f = LowPass(LowPassParams(4.0, T), n=2)
    y = np.array([f.step(uk) for uk in u])
    ref = signal.lfilter(b, a, u, axis=0)
    assert np.max(np.abs(y - ref)) < 1e-12
    # with an initial steady state
    f.reset((1.5, -1.0))
    y = np.array([f.step(uk) for uk in u])
    zi = signal.lfilter_zi(b, a)
    ref = np.column_stack([signal.lfilter(b, a, u[:, j], zi=zi * u0)[0] for j, u0 in enumerate((1.5, -1.0))])
    assert np.max(np.abs(y - ref)) < 1e-12
    # the kernels directly
    p, z, out = LowPassParams(4.0, T).pack(), np.zeros(1), np.zeros(1)
    lpf_reset(p, z, np.array([2.0]))
    lpf_step(p, z, np.array([2.0]), out)
    assert out[0] == pytest.approx(2.0, rel=1e-15)


def test_lpf_passthrough_and_validation():
    f = LowPass(LowPassParams(math.inf, T), n=2)
    np.testing.assert_array_equal(f.step((0.25, -3.0)), [0.25, -3.0])
    np.testing.assert_array_equal(f.step((1.0, 2.0)), [1.0, 2.0])
    for bad in (dict(cutoff_hz=0.0), dict(cutoff_hz=250.0), dict(cutoff_hz=-1.0), dict(dt=0.0),
                dict(cutoff_hz=float("nan"))):
        with pytest.raises(ValueError):
            LowPassParams(**bad)


# ----------------------------------------------------------------------------- state-variable filter

def svf_tf_zoh(cutoff, order_s, dt=T):
    """ZOH discretization of s^order_s · ω⁴/(s+ω)⁴ from the polynomial form."""
    w = 2 * math.pi * cutoff
    num = np.zeros(order_s + 1)
    num[0] = w ** 4                            # w⁴ s^order
    den = np.poly([-w] * 4)
    bd, ad, _ = signal.cont2discrete((num, den), dt, method="zoh")
    return bd.ravel(), ad, num, den


def run_svf(u, prm=SVFParams(8.0, T)):
    f = SVF(prm, n=1)
    return np.array([f.step((uk,))[0] for uk in u])       # (N, 4): z after step k, at (k+1)T


def test_svf_dc_gain_and_reset_steady_state():
    f = SVF(SVFParams(8.0, T), n=2)
    for _ in range(2000):
        z = f.step((1.0, -0.5))
    np.testing.assert_allclose(z[:, 0], [1.0, -0.5], rtol=1e-12)
    np.testing.assert_allclose(z[:, 1:], 0.0, atol=1e-10)
    f.reset((0.8, 0.1))
    for _ in range(10):
        z = f.step((0.8, 0.1))
        np.testing.assert_allclose(z, [[0.8, 0, 0, 0], [0.1, 0, 0, 0]], rtol=1e-12, atol=1e-9)  # z3 ~ w⁴ scale


def test_svf_derivative_states_are_derivatives_of_state0():
    """z1 = d z0/dt, z2 = d² z0/dt² (central differences, O(T²)); z3 = d z2/dt only roughly:
    under the held input ż3 jumps at every sample, so the difference quotient is O(T) there."""
    t = np.arange(4000) * T
    u = np.sin(2 * math.pi * 2.0 * t) + 0.5 * np.cos(2 * math.pi * 0.7 * t + 0.3)
    z = run_svf(u)[1000:]
    d1 = (z[2:, 0] - z[:-2, 0]) / (2 * T)
    d2 = (z[2:, 0] - 2 * z[1:-1, 0] + z[:-2, 0]) / T**2
    d3 = (z[2:, 2] - z[:-2, 2]) / (2 * T)
    for num, state, tol in ((d1, 1, 2e-4), (d2, 2, 3e-4), (d3, 3, 3e-2)):
        ref = z[1:-1, state]
        err = np.max(np.abs(num - ref)) / np.max(np.abs(ref))
        print(f"SVF state {state} vs difference quotient: {err:.1e}")
        assert err < tol, (state, err)


@pytest.mark.parametrize("cutoff", [8.0, 3.0])
def test_svf_frequency_response_matches_zoh_tf(cutoff):
    prm = SVFParams(cutoff, T)
    for f_hz in (0.5, 2.0, 8.0, 30.0):
        w = 2 * math.pi * f_hz
        n = 6000
        k = np.arange(n)
        z = run_svf(np.sin(w * k * T), prm)
        A = np.column_stack([np.cos(w * k * T), -np.sin(w * k * T)])[3000:]
        zz = np.exp(1j * w * T)
        for state in range(3):
            (re, im), *_ = np.linalg.lstsq(A, z[3000:, state], rcond=None)
            G = complex(re, im) / (-1j)                        # input phasor of sin is -j
            bd, ad, num, den = svf_tf_zoh(cutoff, state)
            G_ref = zz * np.polyval(bd, zz) / np.polyval(ad, zz)   # output is one sample later
            assert abs(G - G_ref) <= 1e-9 * abs(G_ref) + 1e-12, (f_hz, state, G, G_ref)
            if f_hz <= 2.0:     # low frequency: ZOH ≈ half-sample delay of the continuous TF
                Hc = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
                assert abs(G - Hc * np.exp(1j * w * T / 2)) < 2e-3 * abs(Hc) + 1e-12


def test_svf_kernel_multichannel_independent():
    prm = SVFParams(8.0, T)
    Ad, Bd = prm.matrices()
    rng = np.random.default_rng(31)
    u = rng.normal(size=(300, 3))
    z = np.zeros((3, 4))
    singles = [np.zeros((1, 4)) for _ in range(3)]
    for uk in u:
        svf_step(Ad, Bd, z, uk)
        for c in range(3):
            svf_step(Ad, Bd, singles[c], uk[c : c + 1])
    for c in range(3):
        np.testing.assert_array_equal(z[c], singles[c][0])
    # against the plain matrix recursion
    zr = np.zeros(4)
    for uk in u[:, 0]:
        zr = Ad @ zr + Bd * uk
    np.testing.assert_allclose(z[0], zr, rtol=1e-12, atol=1e-12)


def test_svf_validation():
    for bad in (dict(cutoff_hz=0.0), dict(cutoff_hz=math.inf), dict(dt=-1.0)):
        with pytest.raises(ValueError):
            SVFParams(**bad)


def test_svf_channel_at_rest_decays_to_exact_zero_not_subnormal():
    """A channel back at 0 after a transient decays geometrically; below 1e-200 the state is
    flushed to 0 (subnormal numbers cost ~100x per operation in the RLS that reads them)."""
    Ad, Bd = SVFParams(8.0, 2e-3).matrices()
    z = np.zeros((2, 4))
    u = np.array([1.0, 0.0])
    svf_step(Ad, Bd, z, u)
    u[0] = 0.0
    tiny = []
    for _ in range(20000):
        svf_step(Ad, Bd, z, u)
        tiny.append(np.any((z != 0.0) & (np.abs(z) < 1e-200)))
    assert not any(tiny)
    np.testing.assert_array_equal(z, 0.0)
    # the flush does not touch the normal range: one step equals A z + B u
    z = np.array([[0.3, -1.0, 2.0, 5.0]])
    expect = [Ad[i, 0] * 0.3 + Ad[i, 1] * -1.0 + Ad[i, 2] * 2.0 + Ad[i, 3] * 5.0 + Bd[i] * 0.7 for i in range(4)]
    svf_step(Ad, Bd, z, np.array([0.7]))
    np.testing.assert_array_equal(z[0], expect)


# --- exact ZOH with machine-independent bits (pidac.blocks.zoh) ---

def test_zoh_of_a_double_integrator_is_exact():
    from pidac.blocks.zoh import zoh
    T = 2e-3
    Ad, Bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0]), T)
    assert np.allclose(Ad, [[1.0, T], [0.0, 1.0]], rtol=0, atol=1e-18)
    assert np.allclose(Bd[:, 0], [T * T / 2, T], rtol=1e-15, atol=0)


@pytest.mark.parametrize("cutoff", [0.5, 8.0, 40.0, 200.0])
def test_zoh_agrees_with_scipy_cont2discrete(cutoff):
    from scipy import signal

    from pidac.blocks.zoh import zoh
    w, T = 2 * np.pi * cutoff, 2e-3
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = A[2, 3] = 1.0
    A[3] = [-w**4, -4 * w**3, -6 * w**2, -4 * w]
    B = np.array([[0.0], [0.0], [0.0], [w**4]])
    Ad_ref, Bd_ref, *_ = signal.cont2discrete((A, B, np.eye(4), np.zeros((4, 1))), T, method="zoh")
    Ad, Bd = zoh(A, B, T)
    # scipy's own error grows with the companion matrix's scaling (1e-13 at 200 Hz)
    assert np.max(np.abs(Ad - Ad_ref) / np.maximum(np.abs(Ad_ref), 1e-300)) < 2e-13
    assert np.max(np.abs(Bd - Bd_ref) / np.abs(Bd_ref).max()) < 2e-13
    # a scalar pole: exp(-wT) and (1 - exp(-wT))/w
    ad, bd = zoh(np.array([[-w]]), np.array([1.0]), T)
    assert abs(ad[0, 0] - np.exp(-w * T)) < 4e-16 and abs(bd[0, 0] - (-np.expm1(-w * T) / w)) < 1e-15 / w


def test_zoh_refuses_a_non_finite_matrix():
    from pidac.blocks.zoh import zoh
    with pytest.raises(ValueError, match="finite"):
        zoh(np.array([[np.nan]]), np.array([1.0]), 1e-3)
