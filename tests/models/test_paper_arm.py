"""The arm model (Eq. 4-9) against independent truth.

Truth: tests/reference/naive.py builds M and h from the *physical* description (point masses,
Jacobians, Lagrange) without J1..J9, and separately types in Eq. 4 and the J-list.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from dataclasses import FrozenInstanceError

from pidac.models.paper_arm import (ArmParams, bias, energy, forward_dynamics, gravity_torque, inertia,
                                    inertia_is_pd, project_inertia, regressor)
from reference.naive import (eq4_h, eq4_J, eq4_M, physical_energy, physical_h, physical_M,
                             random_physical)

RTOL = 1e-12


def random_state(rng):
    q = rng.uniform(-math.pi, math.pi, 2)
    dq = rng.uniform(-10, 10, 2)
    ddq = rng.uniform(-100, 100, 2)
    return q, dq, ddq


def _scale(*terms):
    return sum(float(np.max(np.abs(t))) for t in terms) + 1e-300


def test_regressor_identity_1000_random_arms_and_states():
    rng = np.random.default_rng(1)
    worst = 0.0
    for k in range(1000):
        arm = ArmParams(**random_physical(rng, "vertical" if k % 2 else "horizontal"))
        J = arm.base_params()
        q, dq, ddq = random_state(rng)
        if k % 10 == 0:          # exercise sign(0) = 0
            dq[k % 20 // 10] = 0.0
        lhs = regressor(q, dq, ddq) @ J
        M, h = inertia(J, q), bias(J, q, dq)
        rhs = M @ ddq + h
        err = np.max(np.abs(lhs - rhs)) / _scale(M @ ddq, h, np.abs(regressor(q, dq, ddq)) @ np.abs(J))
        worst = max(worst, err)
    print(f'regressor identity: worst relative {worst:.2e}')
    assert worst < RTOL, worst


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       q=st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 2),
       dq=st.tuples(*[st.floats(-50, 50, allow_nan=False)] * 2),
       ddq=st.tuples(*[st.floats(-500, 500, allow_nan=False)] * 2))
def test_regressor_identity_property(seed, q, dq, ddq):
    arm = ArmParams(**random_physical(np.random.default_rng(seed)))
    J = arm.base_params()
    Lam = regressor(q, dq, ddq)
    M, h = eq4_M(J, q), eq4_h(J, q, dq)          # the paper's Eq. 4, typed in separately
    rhs = M @ np.asarray(ddq) + h
    scale = _scale(np.abs(Lam) @ np.abs(J))
    assert np.max(np.abs(Lam @ J - rhs)) <= RTOL * scale


def test_inertia_symmetric_positive_definite():
    rng = np.random.default_rng(2)
    for _ in range(500):
        arm = ArmParams(**random_physical(rng))
        J = arm.base_params()
        q = rng.uniform(-math.pi, math.pi, 2)
        M = inertia(J, q)
        assert M[0, 1] == M[1, 0]
        assert np.linalg.eigvalsh(M).min() > 0
    # the worst posture (θ2 = 0, cos = 1) of the paper's arm
    M = inertia(ArmParams.paper().base_params(), (0.0, 0.0))
    assert np.linalg.eigvalsh(M).min() == pytest.approx(1.25e-3, rel=0.02)   # SPEC §6


def test_M_h_energy_against_physical_lagrangian_and_eq4():
    """M, h (no friction, sign friction), energy vs the Jacobian/Lagrange derivation and Eq. 4."""
    rng = np.random.default_rng(3)
    worst = {"M": 0.0, "h": 0.0, "E": 0.0, "eq4": 0.0}
    for k in range(300):
        d = random_physical(rng, "vertical" if k % 3 else "horizontal", rotor=True)
        arm = ArmParams(**d)
        J = arm.base_params()
        np.testing.assert_allclose(J, eq4_J(d), rtol=1e-14, atol=0)
        q, dq, _ = random_state(rng)
        Mp = physical_M(d, q)
        worst["M"] = max(worst["M"], np.max(np.abs(inertia(J, q) - Mp)) / np.max(np.abs(Mp)))
        for fr in ("none", "sign"):
            hp = physical_h(d, q, dq, fr)
            hh = bias(J, q, dq, friction=fr)
            worst["h"] = max(worst["h"], np.max(np.abs(hh - hp)) / _scale(hp, dq * dq * np.max(Mp)))
        hs = bias(J, q, dq)          # default: exact sign, as the paper and the regressor
        worst["eq4"] = max(worst["eq4"], np.max(np.abs(hs - eq4_h(J, q, dq))) / _scale(hs),
                           np.max(np.abs(inertia(J, q) - eq4_M(J, q))) / np.max(np.abs(Mp)))
        Ep = physical_energy(d, q, dq, arm.rotor_inertia)
        E = energy(J, q, dq, arm.rotor_inertia)
        # both measure heights from joint 1 (θ1 from the horizontal)
        worst["E"] = max(worst["E"], abs(E - Ep) / (abs(Ep) + np.max(Mp) * dq @ dq + 1e-300))
    print("physical/Eq.4 reference:", {k: f"{v:.1e}" for k, v in worst.items()})
    assert worst["M"] < 1e-13, worst
    assert worst["h"] < 1e-12, worst
    assert worst["E"] < 1e-12, worst
    assert worst["eq4"] < 1e-14, worst


def test_friction_tanh_and_forward_dynamics_against_physics():
    """(M + diag Ia) θ̈ + h_tanh = τ with M, h from the physical reference."""
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(300):
        d = random_physical(rng, rotor=True)
        arm = ArmParams(**d)
        J = arm.base_params()
        q, dq, _ = random_state(rng)
        dq = dq * rng.choice([1.0, 1e-3, 1e-4])          # also inside the tanh layer
        tau = rng.uniform(-2, 2, 2)
        eps = rng.choice([1e-3, 1e-4])
        ddq = forward_dynamics(J, q, dq, tau, armature=arm.rotor_inertia, friction="tanh", eps=eps)
        res = physical_M(d, q, arm.rotor_inertia) @ ddq + physical_h(d, q, dq, "tanh", eps) - tau
        np.testing.assert_allclose(bias(J, q, dq, "tanh", eps), physical_h(d, q, dq, "tanh", eps),
                                   rtol=1e-11, atol=1e-13)
        worst = max(worst, np.max(np.abs(res)) / (np.max(np.abs(tau)) + 1.0))
    assert worst < 1e-12, worst


def test_gravity_torque_is_gradient_of_potential():
    rng = np.random.default_rng(5)
    for _ in range(50):
        d = random_physical(rng)
        J = ArmParams(**d).base_params()
        q = rng.uniform(-3, 3, 2)
        V = lambda qq: physical_energy(d, qq, (0.0, 0.0))   # noqa: E731
        hstep = 1e-6
        grad = np.array([(V(q + hstep * e) - V(q - hstep * e)) / (2 * hstep) for e in np.eye(2)])
        np.testing.assert_allclose(gravity_torque(J, q), grad, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(gravity_torque(J, q), bias(J, q, (0, 0), friction="none"),
                                   rtol=1e-15, atol=1e-15)


def test_base_params_table1_by_hand():
    J = ArmParams.paper().base_params()
    g = 9.81
    hand = [
        0.112 * 0.0625**2 + (0.15 + 0.41 + 0.1) * 0.14**2 + 5.56e-4,   # J1 = 1.39295e-2
        0.150 * 0.075**2 + 0.1 * 0.15**2 + 2.81e-4,                    # J2 = 3.37475e-3
        2 * 0.15 * 0.14 * 0.075 + 2 * 0.1 * 0.14 * 0.15,               # J3 = 7.35e-3
        1.22e-4, 1.20e-2, 1.22e-4, 1.20e-2,                            # J4..J7
        (0.112 * 0.0625 + 0.41 * 0.14 + 0.15 * 0.14 + 0.1 * 0.14) * g,  # J8 = 0.0994 g
        (0.15 * 0.075 + 0.1 * 0.15) * g,                               # J9 = 0.02625 g
    ]
    np.testing.assert_allclose(J, hand, rtol=1e-14)
    # the same numbers worked out on paper
    np.testing.assert_allclose(J[[0, 1, 2, 7, 8]], [1.39295e-2, 3.37475e-3, 7.35e-3, 0.975114, 0.2575125],
                               rtol=1e-12)
    assert ArmParams.paper().replace(mp=0.25).base_params()[1] == pytest.approx(
        0.150 * 0.075**2 + 0.25 * 0.15**2 + 2.81e-4, rel=1e-14)


def test_horizontal_plane_has_no_gravity():
    arm = ArmParams.paper("horizontal")
    J = arm.base_params()
    assert J[7] == 0.0 and J[8] == 0.0
    np.testing.assert_array_equal(J[:7], ArmParams.paper().base_params()[:7])
    assert np.all(bias(J, (0.3, -1.2), (0.0, 0.0)) == 0.0)
    assert np.all(gravity_torque(J, (0.3, -1.2)) == 0.0)


# ArmParams is a frozen dataclass validated from its declared fields (pidac.params): a bound,
# a non-finite value or a wrong choice is a ParamError (a ValueError) naming the field; a
# centre of mass outside its link a ValueError; an unknown field a TypeError.
@pytest.mark.parametrize("bad, exc, match", [
    (dict(m1=-0.1), ValueError, r"^m1\b"), (dict(mp=-1e-9), ValueError, r"^mp\b"),
    (dict(lg1=0.2), ValueError, r"^lg1\b"),
    (dict(lg2=0.1500001), ValueError, r"^lg2\b"), (dict(l1=0.0), ValueError, r"^l1\b"),
    (dict(m2=float("nan")), ValueError, r"^m2\b"), (dict(ig1=float("inf")), ValueError, r"^ig1\b"),
    (dict(g=float("nan")), ValueError, r"^g\b"), (dict(cv1=-1.0), ValueError, r"^cv1\b"),
    (dict(rotor_inertia=(-1e-4, 0.0)), ValueError, r"^rotor_inertia\b"),
    (dict(rotor_inertia=(float("nan"), 0.0)), ValueError, r"^rotor_inertia\b"),
    (dict(torque_limit=(0.0, 1.0)), ValueError, r"^torque_limit\b"),
    (dict(plane="diagonal"), ValueError, r"^plane\b"),
    (dict(unknown_field=1.0), TypeError, "'unknown_field'"), (dict(mass1=0.1), TypeError, "'mass1'"),
])
def test_armparams_rejects(bad, exc, match):
    with pytest.raises(exc, match=match):
        ArmParams(**bad)


def test_armparams_frozen_and_replace_validates():
    arm = ArmParams.paper()
    with pytest.raises(FrozenInstanceError):
        arm.m1 = 1.0
    with pytest.raises(ValueError, match=r"^lg2\b"):
        arm.replace(lg2=1.0)
    assert arm.replace(lg1=0.14).lg1 == 0.14     # lg on the joint: allowed (within the link)


def test_J_shape_checked():
    with pytest.raises(ValueError):
        inertia(np.zeros(8), (0.0, 0.0))


def test_lambda_min_matches_eigvalsh_over_theta2():
    for arm in (ArmParams.paper(), ArmParams.paper(mp=0.25, rotor_inertia=(5e-4, 2e-4))):
        J, Ia = arm.base_params(), np.diag(arm.armature)
        ref = min(np.linalg.eigvalsh(inertia(J, [0.0, q2]) + Ia)[0] for q2 in np.linspace(-np.pi, np.pi, 721))
        assert arm.lambda_min() == pytest.approx(ref, rel=1e-9)


# ----------------------------------------------------------------------------- M̂ positive definite
# (inertia_is_pd and project_inertia moved from pidac.blocks.rls to the model)

J_TABLE1 = ArmParams.paper().base_params()


def pd_on_grid(sigma, n=721):
    """Eigenvalues of M(θ2) (Eq. 6, built here with NumPy) > 0 on a grid incl. θ2 = 0, ±π."""
    c = np.cos(np.linspace(-math.pi, math.pi, n))
    J1, J2, J3 = sigma[:3]
    M = np.empty((n, 2, 2))
    M[:, 0, 0] = J1 + J2 + J3 * c
    M[:, 0, 1] = M[:, 1, 0] = J2 + 0.5 * J3 * c
    M[:, 1, 1] = J2
    return bool(np.linalg.eigvalsh(M).min() > 0)


def test_inertia_is_pd_agrees_with_eigenvalues():
    rng = np.random.default_rng(57)
    agree = {True: 0, False: 0}
    for _ in range(400):
        s = np.concatenate([rng.normal(size=3) * [0.01, 0.004, 0.008] + [0.005, 0.002, 0.0], rng.normal(size=6)])
        margin = 4 * s[0] * s[1] - s[2] ** 2
        if abs(margin) < 1e-9 * (s[:3] ** 2).sum():
            continue                                       # skip the boundary itself
        v = bool(inertia_is_pd(s))
        assert v == pd_on_grid(s), s[:3]
        agree[v] += 1
    assert agree[True] > 50 and agree[False] > 50
    assert inertia_is_pd(J_TABLE1)


@pytest.mark.parametrize("margin", [0.05, 0.01, 0.0])
def test_project_inertia_makes_pd_and_leaves_rest(margin):
    rng = np.random.default_rng(58)
    changed_count = 0
    for _ in range(400):
        s = np.concatenate([rng.normal(size=3) * 0.01, rng.normal(size=6)])
        before = s.copy()
        changed = project_inertia(s, 1e-5, margin)
        assert inertia_is_pd(s)
        if margin > 0:      # margin 0: strictly inside by a few ulps only; eigvalsh cannot resolve it
            assert pd_on_grid(s)
        np.testing.assert_array_equal(s[3:], before[3:])
        assert changed == (not np.array_equal(s, before))
        changed_count += changed
        # after projection the margin holds: J3² ≤ 4(1 - margin) J1 J2
        assert s[2] ** 2 <= 4 * (1 - margin) * s[0] * s[1] * (1 + 1e-12)
        assert s[0] >= 1e-5 and s[1] >= 1e-5
    assert changed_count > 100
    J = J_TABLE1.copy()
    assert not project_inertia(J, 1e-5, margin)           # the true model is left alone
    np.testing.assert_array_equal(J, J_TABLE1)
