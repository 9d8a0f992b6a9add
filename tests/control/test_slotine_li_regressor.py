"""The Slotine-Li regressor of the paper arm against independent truth: the physical arm
(point masses, Jacobians; reference.naive) with C from the Christoffel symbols of its M by
central differences (reference.baselines_naive), plus the identities it must satisfy."""
from __future__ import annotations

import math

import numpy as np
from reference.baselines_naive import christoffel_C, mdot, slotine_li_torque
from reference.naive import random_physical

from pidac.models.paper_arm import ArmParams, bias, inertia, regressor
from pidac.models.slotine_li_regressor import coriolis_matrix, slotine_li_regressor


def _state(rng):
    return (rng.uniform(-math.pi, math.pi, 2), rng.uniform(-10, 10, 2), rng.uniform(-10, 10, 2),
            rng.uniform(-100, 100, 2))


def test_y_sigma_equals_independent_torque_on_random_arms():
    rng = np.random.default_rng(7)
    worst = 0.0
    for k in range(300):
        p = random_physical(rng, "vertical" if k % 2 else "horizontal")
        J = ArmParams(**p).base_params()
        q, dq, dq_r, ddq_r = _state(rng)
        lhs = slotine_li_regressor(q, dq, dq_r, ddq_r) @ J
        rhs = slotine_li_torque(p, q, dq, dq_r, ddq_r)
        worst = max(worst, float(np.max(np.abs(lhs - rhs)) / (1.0 + np.max(np.abs(rhs)))))
    # the truth's C comes from central differences (h = 1e-6): agreement to ~1e-9
    assert worst < 1e-7, worst


def test_reduces_to_eq9_regressor_when_reference_is_actual():
    rng = np.random.default_rng(8)
    for _ in range(200):
        q, dq, _, ddq = _state(rng)
        np.testing.assert_allclose(slotine_li_regressor(q, dq, dq, ddq), regressor(q, dq, ddq),
                                   rtol=1e-13, atol=1e-13)


def test_c_is_the_christoffel_form_and_mdot_minus_2c_is_skew():
    rng = np.random.default_rng(9)
    for _ in range(100):
        p = random_physical(rng)
        J = ArmParams(**p).base_params()
        q, dq, _, _ = _state(rng)
        C = coriolis_matrix(J, q, dq)
        np.testing.assert_allclose(C, christoffel_C(p, q, dq), rtol=1e-6, atol=1e-9)
        S = mdot(p, q, dq) - 2 * C
        np.testing.assert_allclose(S, -S.T, atol=1e-8 * (1 + np.abs(C).max()))
        # C θ̇ + g + friction is Eq. 4's h (exact sign)
        g_fr = bias(J, q, np.zeros(2))
        fr = np.array([J[3] * dq[0] + J[4] * np.sign(dq[0]), J[5] * dq[1] + J[6] * np.sign(dq[1])])
        np.testing.assert_allclose(C @ dq + g_fr + fr, bias(J, q, dq), rtol=1e-12, atol=1e-12)


def test_affine_in_dq_r_and_ddq_r_except_coulomb():
    rng = np.random.default_rng(10)
    J = ArmParams.paper().base_params()
    Jnc = J.copy()
    Jnc[[4, 6]] = 0.0                       # without Coulomb, Yσ - g is linear in (θ̇_r, θ̈_r)
    q, dq, r1, a1 = _state(rng)
    _, _, r2, a2 = _state(rng)
    z = np.zeros(2)
    f = lambda r, a: slotine_li_regressor(q, dq, r, a) @ Jnc - slotine_li_regressor(q, dq, z, z) @ Jnc
    np.testing.assert_allclose(f(r1 + r2, a1 + a2), f(r1, a1) + f(r2, a2), rtol=1e-12, atol=1e-13)
    M = inertia(J, q)
    np.testing.assert_allclose(f(z, a1), M @ a1, rtol=1e-12)
