"""NativePlant / rk4_advance: conservation, dissipation, ZOH stepping, RK4 order, friction smoothing.

Independent truth: energy of the physical model, scipy's solve_ivp (DOP853, rtol 1e-13) and a
textbook NumPy RK4 over M, h built from the physical description (tests/reference/naive.py).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pidac.models.paper_arm import ArmParams, accel, energy
from pidac.plants.native import NativePlant, clip_torque, rk4_advance
from reference.naive import physical_energy, physical_h, physical_M, random_physical, rk4

T = 2e-3


def conservative(rotor):
    return ArmParams.paper(cv1=0.0, cv2=0.0, cc1=0.0, cc2=0.0, rotor_inertia=rotor)


@pytest.mark.parametrize("rotor", [(0.0, 0.0), (5e-4, 2e-4)])
def test_energy_conserved_without_friction(rotor):
    rng = np.random.default_rng(10)
    arm = conservative(rotor)
    worst = 0.0
    for _ in range(3):
        p = NativePlant(arm, friction="none")
        p.reset(rng.uniform(-math.pi, math.pi, 2), rng.uniform(-5, 5, 2))
        d = dataclasses.asdict(arm)
        E0 = physical_energy(d, p.q, p.dq, rotor)
        assert energy(p.J, p.q, p.dq, p.armature) == pytest.approx(E0, abs=1e-14)
        for _ in range(1000):                                       # 2 s
            p.step((0.0, 0.0))
            worst = max(worst, abs(physical_energy(d, p.q, p.dq, rotor) - E0))
    print(f"energy drift over 2 s, rotor {rotor}: {worst:.1e} J")
    assert worst < 1e-8


@pytest.mark.parametrize("start", ["swing", "near_rest"])
def test_energy_non_increasing_with_friction(start):
    rng = np.random.default_rng(11)
    arm = ArmParams.paper(rotor_inertia=(2e-4, 2e-4))
    p = NativePlant(arm)            # tanh friction, eps = 1e-3
    if start == "swing":
        p.reset(rng.uniform(-math.pi, math.pi, 2), rng.uniform(-5, 5, 2))
    else:                           # hanging, tiny velocity: lives inside the tanh layer
        p.reset((-math.pi / 2 + 1e-4, 0.0), (2e-3, -1e-3))
    E = [energy(p.J, p.q, p.dq, p.armature)]
    for _ in range(1000):
        p.step((0.0, 0.0))
        E.append(energy(p.J, p.q, p.dq, p.armature))
    dE = np.diff(E)
    assert dE.max() < 1e-9, dE.max()
    assert E[-1] < E[0]


@pytest.mark.parametrize("angle_sum", ["identity", "libm"])
def test_plant_step_equals_textbook_rk4_on_physical_model(angle_sum):
    """One ZOH sample = 20 RK4 steps of 0.1 ms under the held torque, on physics-built M, h."""
    rng = np.random.default_rng(12)
    for _ in range(5):
        d = random_physical(rng, rotor=True)
        arm = ArmParams(**d)
        p = NativePlant(arm, friction="tanh", friction_eps=1e-3, angle_sum=angle_sum)
        x = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)])
        p.reset(x[:2], x[2:])
        for k in range(25):
            tau = rng.uniform(-1, 1, 2)

            def f(s, tau=tau):
                M = physical_M(d, s[:2], arm.rotor_inertia)
                return np.concatenate([s[2:], np.linalg.solve(M, tau - physical_h(d, s[:2], s[2:], "tanh"))])

            x = rk4(f, x, T / 20, 20)
            applied = p.step(tau)
            np.testing.assert_array_equal(applied, tau)
        np.testing.assert_allclose(np.concatenate([p.q, p.dq]), x, rtol=1e-11, atol=1e-11)
        assert p.t == pytest.approx(25 * T, rel=1e-12)


@pytest.mark.parametrize("angle_sum", [0, 1])
def test_rk4_order_four_against_solve_ivp(angle_sum):
    arm = ArmParams.paper()
    J, a = arm.base_params(), np.zeros(2)
    x0 = np.array([0.3, -0.5, 2.0, -3.0])
    tau, t_end = (0.1, -0.05), 0.5

    def f(t, x):
        a1, a2 = accel(J, a, 0, 1e-3, x[0], x[1], x[2], x[3], *tau)
        return [x[2], x[3], a1, a2]

    ref = solve_ivp(f, (0, t_end), x0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    errs = []
    for n in (50, 100, 200, 400):
        x = x0.copy()
        rk4_advance(J, a, 0, 1e-3, x, tau[0], tau[1], t_end / n, n, angle_sum)
        errs.append(np.max(np.abs(x - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("RK4 errors", ["%.2e" % e for e in errs], "observed orders", np.round(orders, 2))
    assert np.all((orders > 3.7) & (orders < 4.3)), orders
    assert errs[-1] > 1e-10       # well above the reference's own error


def test_angle_sum_identity_differs_from_libm_by_rounding_only():
    """cos(θ1+θ2) = c1·c2 − s1·s2 (default) against its own libm call (the old arithmetic): the
    accelerations agree to rounding over random states, and 'libm' is the old formula."""
    rng = np.random.default_rng(14)
    arm = ArmParams.paper(rotor_inertia=(5e-4, 5e-4))
    J, a = arm.base_params(), np.asarray(arm.rotor_inertia, float)
    worst = 0.0
    for _ in range(2000):
        q1, q2 = rng.uniform(-4, 4, 2)
        v1, v2 = rng.uniform(-5, 5, 2)
        t1, t2 = rng.uniform(-0.5, 0.5, 2)
        new = np.array(accel(J, a, 1, 1e-3, q1, q2, v1, v2, t1, t2, 0))
        old = np.array(accel(J, a, 1, 1e-3, q1, q2, v1, v2, t1, t2, 1))
        # the old formula, written out (Eq. 5-6 with rotor inertia)
        c2, s2, c12 = math.cos(q2), math.sin(q2), math.cos(q1 + q2)
        m11, m12, m22 = J[0] + J[1] + J[2] * c2 + a[0], J[1] + 0.5 * J[2] * c2, J[1] + a[1]
        h1 = (-0.5 * J[2] * v2 * (2 * v1 + v2) * s2 + J[3] * v1 + J[4] * math.tanh(v1 / 1e-3)
              + J[7] * math.cos(q1) + J[8] * c12)
        h2 = 0.5 * J[2] * v1 * v1 * s2 + J[5] * v2 + J[6] * math.tanh(v2 / 1e-3) + J[8] * c12
        det = m11 * m22 - m12 * m12
        twin = np.array([(m22 * (t1 - h1) - m12 * (t2 - h2)) / det, (m11 * (t2 - h2) - m12 * (t1 - h1)) / det])
        scale = np.max(np.abs(old)) + 1.0
        np.testing.assert_allclose(old, twin, rtol=0, atol=1e-13 * scale)
        worst = max(worst, float(np.max(np.abs(new - old)) / scale))
    print(f"identity vs libm, worst |Δθ̈| / (|θ̈| + 1): {worst:.1e}")
    assert 0.0 < worst < 1e-12          # different roundings, nothing more


def _run(arm, eps, substeps, q0, dq0, tau, n=500):
    p = NativePlant(arm, friction="tanh", friction_eps=eps, substeps=substeps)
    p.reset(q0, dq0)
    out = []
    for k in range(n):
        p.step(tau(k * T))
        out.append(p.q)
    return np.array(out)


def test_coulomb_smoothing_effect_is_small():
    """tanh(θ̇/ε): ε = 1e-3 (20 substeps) vs ε = 1e-4 (200 substeps, stiffer) over 1 s.

    Observed: free swing from rest 2.0e-4 rad, small forced motion 7.9e-5 rad (max over joints
    and time). Bounds asserted: 5e-4 and 2e-4 rad.
    """
    arm = ArmParams.paper()
    swing = dict(q0=(-math.pi / 2 + 0.3, 0.2), dq0=(0.0, 0.0), tau=lambda t: (0.0, 0.0))
    forced = dict(q0=(0.2, -0.4), dq0=(1.0, -2.0),
                  tau=lambda t: (0.05 * math.sin(2 * math.pi * t), 0.02 * math.cos(3 * t)))
    for case, bound in ((swing, 5e-4), (forced, 2e-4)):
        d = np.max(np.abs(_run(arm, 1e-3, 20, **case) - _run(arm, 1e-4, 200, **case)))
        print(f"tanh eps 1e-3 vs 1e-4: {d:.2e} rad")
        assert d < bound


def test_coulomb_smoothing_creep_below_breakaway():
    """Below the breakaway torque a true Coulomb joint sticks; tanh creeps at ε·atanh(τ/Cc).

    Horizontal plane, τ1 = Cc1/2 from rest for 1 s: θ1 creeps by ≈ ε·atanh(0.5)·1 s
    (0.55 mrad at ε = 1e-3, 55 µrad at ε = 1e-4), joint 2 stays put.
    """
    arm = ArmParams.paper("horizontal")
    for eps, sub in ((1e-3, 20), (1e-4, 200)):
        q = _run(arm, eps, sub, (0.0, 0.0), (0.0, 0.0), lambda t: (0.5 * arm.cc1, 0.0))
        v = eps * math.atanh(0.5)            # cv·v is negligible beside Cc
        assert q[-1, 0] == pytest.approx(v * 1.0, rel=0.01)
        assert abs(q[-1, 1]) < 1e-3 * abs(q[-1, 0])


def test_torque_limit_and_clip():
    tau = np.array([3.0, -5.0])
    assert clip_torque(tau, np.array([1.0, 2.0]))
    np.testing.assert_array_equal(tau, [1.0, -2.0])
    tau = np.array([0.5, -0.5])
    assert not clip_torque(tau, np.array([np.inf, np.inf]))
    np.testing.assert_array_equal(tau, [0.5, -0.5])
    arm = ArmParams.paper(torque_limit=(0.3, 0.2))
    p, free = NativePlant(arm), NativePlant(ArmParams.paper())
    np.testing.assert_array_equal(p.step((1.0, -1.0)), [0.3, -0.2])
    free.step((0.3, -0.2))
    np.testing.assert_array_equal(p.x, free.x)


def test_set_arm_changes_payload_from_now_on():
    a, b = ArmParams.paper(), ArmParams.paper(mp=0.25)
    p1, p2, p3 = NativePlant(a), NativePlant(a), NativePlant(b)
    for p in (p1, p2, p3):
        p.reset((0.1, 0.2))
    for _ in range(10):
        p1.step((0.1, 0.1))
        p2.step((0.1, 0.1))
    p2.set_arm(b)
    p3.reset(p1.q, p1.dq)
    for _ in range(10):
        p2.step((0.1, 0.1))
        p3.step((0.1, 0.1))
    np.testing.assert_array_equal(p2.x, p3.x)


@pytest.mark.parametrize("kw", [dict(dt=0.0), dict(dt=float("nan")), dict(substeps=0),
                                dict(friction="coulomb"), dict(friction_eps=0.0)])
def test_plant_rejects_bad_options(kw):
    with pytest.raises(ValueError):
        NativePlant(ArmParams.paper(), **kw)
