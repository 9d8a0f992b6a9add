"""M̂ from estimates: physical consistency and the projection to the nearest consistent set.

Truth: a rigid body built from point masses has a positive semi-definite pseudo-inertia, and
an inertia that breaks the triangle inequality has none (Wensing et al. 2018, Thm. 1); the
projection's optimality is checked by convexity (no feasible direction lowers the objective).
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from pidac.models.consistent import is_consistent, objective, pseudo_inertia  # noqa: E402


def phi_of_points(masses, points):
    """Pinocchio's dynamic parameters of point masses: (m, Σ m p, Σ m (|p|² 1 - p pᵀ))."""
    m = masses.sum()
    h = (masses[:, None] * points).sum(0)
    I = sum(mi * (p @ p * np.eye(3) - np.outer(p, p)) for mi, p in zip(masses, points))
    return np.array([m, *h, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def test_pseudo_inertia_of_point_masses_is_their_second_moment():
    rng = np.random.default_rng(0)
    for _ in range(20):
        ms, ps = rng.uniform(0.1, 2, 5), rng.normal(size=(5, 3))
        J = pseudo_inertia(phi_of_points(ms, ps))
        P = np.column_stack([ps, np.ones(5)])
        np.testing.assert_allclose(J, (P.T * ms) @ P, atol=1e-12)     # Σ m [p;1][p;1]ᵀ
        assert is_consistent(phi_of_points(ms, ps))


def test_triangle_inequality_violation_is_inconsistent():
    phi = np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 2.5])   # I_zz > I_xx + I_yy
    assert not is_consistent(phi)
    assert not is_consistent(np.array([-1.0, 0, 0, 0, 1, 0, 1, 0, 0, 1]))  # negative mass
    assert is_consistent(np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 2.0]))  # on the boundary


def test_nominal_estimate_is_returned_unchanged(ur5):
    np.testing.assert_array_equal(ur5.project_standard(ur5.params()), ur5.standard_params())


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_reachable_estimate_is_reproduced(name, request):
    """A heavier payload is another physical arm: the projection reproduces its σ_b."""
    m = request.getfixturevalue(name)
    target = m.with_payload(3.0).params()
    sig_s = m.project_standard(target)
    out = m.base.to_base(sig_s)
    err = np.max(np.abs(out - target)) / np.max(np.abs(target))
    print(f"{name}: reproduction error {err:.1e} relative, {m.last_projection}")
    assert err < 1e-5
    assert is_consistent(sig_s[:10 * m.n])


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_unreachable_estimate_gives_a_positive_definite_optimum(name, request):
    m = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    qs = rng.uniform(-np.pi, np.pi, (100, m.n))
    for _ in range(20):                       # a random 40 % error whose M̂ is indefinite somewhere
        bad = m.params() * (1 + 0.4 * rng.standard_normal(m.base.rank))
        if not m.mass_is_pd(bad, qs):
            break
    assert not m.mass_is_pd(bad, qs)          # the estimate itself is indefinite somewhere
    sig_s = m.project_standard(bad)
    out = m.base.to_base(sig_s)
    assert is_consistent(sig_s[:10 * m.n]) and np.all(sig_s[10 * m.n:] >= 0)
    assert m.mass_is_pd(out, qs)
    for q in qs:                              # checked, not taken from the cache
        assert np.linalg.eigvalsh(m._inertia_general(q, out) + np.diag(m.armature))[0] > 0
    for q in qs[:5]:                          # M̂ from the cached consistent model == from σ_b
        M_fast = m.inertia(q, out)
        M_gen = m._inertia_general(q, out)
        assert np.max(np.abs(M_fast - M_gen)) < 1e-10 * np.max(np.abs(M_gen))
    # optimality by convexity: moving toward consistent points does not lower the objective
    f0 = objective(m, sig_s, bad)
    for other in (m.standard_params(), m.with_payload(2.0).standard_params(),
                  m.project_standard(m.params() * 1.1)):
        for s in (1e-3, 1e-2):
            assert objective(m, sig_s + s * (other - sig_s), bad) >= f0 * (1 - 1e-6)


def test_covariance_weights_the_correction(panda):
    """Base parameters declared certain (small P) move less than without P."""
    rng = np.random.default_rng(4)
    bad = panda.params() * (1 + 0.4 * rng.standard_normal(panda.base.rank))
    free = panda.base.to_base(panda.project_standard(bad))
    sure = np.arange(0, panda.base.rank, 2)
    P = np.eye(panda.base.rank)
    P[sure, sure] = 1e-6
    held = panda.base.to_base(panda.project_standard(bad, P))
    assert np.linalg.norm(held[sure] - bad[sure]) < 0.5 * np.linalg.norm(free[sure] - bad[sure])
    assert is_consistent(panda.project_standard(bad, P)[:70])
