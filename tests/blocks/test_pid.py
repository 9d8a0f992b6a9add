"""PID (Eq. 1, last three terms) with integral clamp and conditional-integration anti-windup.

Truth: responses worked out by hand and a plain loop (tests/reference/naive.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pidac.blocks.pid import PID, PIDParams, pid_step
from reference.naive import pid_naive

T = 2e-3


def test_pure_p_i_d_by_hand():
    p = PID(PIDParams(kp=2.0, ki=0.0, kd=0.0, dt=T), n=2)
    np.testing.assert_array_equal(p.step((0.5, -0.25), (100.0, 100.0)), [1.0, -0.5])
    d = PID(PIDParams(kp=0.0, ki=0.0, kd=3.0, dt=T), n=2)
    np.testing.assert_array_equal(d.step((10.0, 10.0), (0.5, -2.0)), [1.5, -6.0])
    i = PID(PIDParams(kp=0.0, ki=4.0, kd=0.0, dt=T), n=2)
    u = [i.step((1.0, -2.0), (0.0, 0.0)) for _ in range(3)]
    # I(k) = k·T·e (rectangle rule, the current sample included)
    np.testing.assert_allclose(u, [[4 * T, -8 * T], [8 * T, -16 * T], [12 * T, -24 * T]], rtol=1e-15)
    np.testing.assert_allclose(i.I, [3 * T, -6 * T], rtol=1e-15)
    i.reset()
    np.testing.assert_array_equal(i.I, [0.0, 0.0])


def test_integral_time_vs_sum():
    rng = np.random.default_rng(40)
    e, de = rng.normal(size=(200, 2)), rng.normal(size=(200, 2))
    for mode, scale in (("time", T), ("sum", 1.0)):
        p = PID(PIDParams(kp=1.5, ki=0.05, kd=1.5, dt=T, integral=mode), n=2)
        u = np.array([p.step(a, b) for a, b in zip(e, de)])
        for j in range(2):
            np.testing.assert_allclose(u[:, j], pid_naive(e[:, j], de[:, j], 1.5, 0.05, 1.5, T, mode),
                                       rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(p.I, scale * e.sum(axis=0), rtol=1e-12)


def test_per_joint_gains():
    p = PID(PIDParams(kp=(1.0, 2.0), ki=(0.0, 10.0), kd=(0.5, 0.0), dt=T, integral="sum"), n=2)
    np.testing.assert_allclose(p.step((1.0, 1.0), (2.0, 2.0)), [1.0 + 1.0, 2.0 + 10.0])


def test_integral_clamp():
    p = PID(PIDParams(kp=0.0, ki=1.0, kd=0.0, dt=T, integral="sum", integral_limit=(0.5, 2.0)), n=2)
    for _ in range(10):
        u = p.step((0.3, -0.3), (0.0, 0.0))
    np.testing.assert_array_equal(p.I, [0.5, -2.0])
    np.testing.assert_array_equal(u, [0.5, -2.0])
    u = p.step((-0.1, 0.1), (0.0, 0.0))        # leaves the clamp at once (no hidden wind-up)
    np.testing.assert_allclose(p.I, [0.4, -1.9], rtol=1e-15)


def test_output_limit_with_conditional_integration():
    prm = PIDParams(kp=1.0, ki=10.0, kd=0.0, dt=T, integral="sum", output_limit=1.0)
    p = PID(prm, n=1)
    # large positive error: saturated high, integrating would push further -> frozen
    for _ in range(50):
        u = p.step((2.0,), (0.0,))
        assert u[0] == 1.0 and p.saturated
        assert p.I[0] == 0.0
    # the error reverses: out of saturation at once (nothing wound up), u = e + 10·e
    u = p.step((-0.05,), (0.0,))
    assert not p.saturated
    assert p.I[0] == -0.05 and u[0] == pytest.approx(-0.55, rel=1e-14)
    # saturated high by a wound-up integral while e < 0: integrating toward less saturation is allowed
    p2 = PID(prm, n=1)
    p2.I[:] = 5.0                                   # wound up high (e.g. from before)
    u = p2.step((-0.3,), (0.0,))                    # u = -0.3 + 10·4.7 = 46.7 -> clipped to 1
    assert u[0] == 1.0 and p2.saturated
    assert p2.I[0] == pytest.approx(4.7)            # integrates against the saturation: unwinds
    # saturated low, error pushes lower -> frozen
    p3 = PID(prm, n=1)
    for _ in range(20):
        u = p3.step((-3.0,), (0.0,))
    assert u[0] == -1.0 and p3.I[0] == 0.0


def test_without_antiwindup_the_integrator_would_grow():
    """The same run without an output limit: the integral grows (the check above is meaningful)."""
    p = PID(PIDParams(kp=1.0, ki=10.0, kd=0.0, dt=T, integral="sum"), n=1)
    for _ in range(50):
        p.step((2.0,), (0.0,))
    assert p.I[0] == pytest.approx(100.0)


def test_class_equals_kernel():
    rng = np.random.default_rng(41)
    prm = PIDParams(kp=(1.5, 0.7), ki=(0.05, 3.0), kd=(1.5, 0.2), dt=T, integral_limit=(0.2, 0.5),
                    output_limit=(0.8, 1.2))
    p = PID(prm, n=2)
    pk, I, out = prm.pack(2), np.zeros(2), np.zeros(2)
    sat_seen = 0
    for _ in range(500):
        e, de = rng.normal(size=2) * 0.5, rng.normal(size=2)
        u = p.step(e, de)
        sat = pid_step(pk, I, e, de, out)
        np.testing.assert_array_equal(u, out)
        np.testing.assert_array_equal(p.I, I)
        assert p.saturated == sat
        sat_seen += sat
        assert np.all(np.abs(u) <= [0.8, 1.2]) and np.all(np.abs(p.I) <= [0.2, 0.5])
    assert 0 < sat_seen < 500


@pytest.mark.parametrize("kw", [dict(dt=0.0), dict(integral="trapezoid"), dict(kp=float("nan")),
                                dict(ki=math.inf), dict(integral_limit=0.0), dict(output_limit=-1.0),
                                dict(kd=-1.0)])
def test_params_rejected(kw):
    with pytest.raises(ValueError):
        PIDParams(**kw).pack(2)
