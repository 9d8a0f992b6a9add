"""Conformance: the same identities of the RobotModel protocol over every model.

Models: the paper arm (Eq. 4-9, :class:`pidac.models.paper_arm.ArmParams`), the paper arm from its URDF, the UR5
(with rotor inertia as a parameter), the UR5 with the rotor inertia *not* a parameter, and the
Panda (fingers locked). Identities, on random states:

* Y(q, q̇, q̈) σ == M(q; σ) q̈ + h(q, q̇; σ) for the nominal σ and for a random σ (for a URDF
  model M(q; σ) is then built from Jacobians and spatial inertias, h from the regressor, so the
  identity checks the regressor against a second formula);
* M symmetric, positive definite at the nominal σ;
* g(q) == h(q, 0) (no friction at rest) and static_regressor(q, q̇) σ == g(q) + c_c sign(q̇);
* with_payload(m2).params() - with_payload(m1).params() == (m2 - m1) payload_direction();
* the friction_index columns of Y are q̇_j and sign(q̇_j) on row j.
"""
from __future__ import annotations

import numpy as np
import pytest
from pidac.models.paper_arm import ArmParams

from pidac.models.protocol import RobotModel

RTOL = 1e-12


def _urdf(name, **kw):
    def make():
        from pidac.models.robots import robot
        return robot(name, **kw)
    return make


FACTORIES = {
    "paper-arm": ArmParams.paper,
    "paper-arm-urdf": _urdf("paper"),
    "ur5": _urdf("ur5", payload_mass=0.7, armature=0.05),
    "ur5-armature-known": _urdf("ur5", payload_mass=0.7, armature=0.05, identify_armature=False),
    "panda": _urdf("panda", payload_mass=0.4),
}


@pytest.fixture(scope="module", params=sorted(FACTORIES))
def model(request):
    if request.param != "paper-arm":
        pytest.importorskip("pinocchio")
    return FACTORIES[request.param]()


def states(n, k, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield rng.uniform(-np.pi, np.pi, n), rng.normal(0, 2, n), rng.normal(0, 5, n)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / (np.max(np.abs(b)) + 1e-300))


def test_is_a_robot_model(model):
    assert isinstance(model, RobotModel)
    p = model.params()
    assert p.shape == (len(model.param_names),)
    assert model.armature.shape == (model.n,) and np.all(model.armature >= 0)
    assert model.friction_index.shape == (model.n, 2)


def test_regressor_identity_nominal_and_random_sigma(model):
    rng = np.random.default_rng(5)
    sig0 = model.params()
    worst = 0.0
    for q, dq, ddq in states(model.n, 20):
        Y = model.regressor(q, dq, ddq)
        for sig in (None, sig0 * rng.uniform(0.5, 1.5, sig0.size)):
            s = sig0 if sig is None else sig
            rhs = model.inertia(q, sig) @ ddq + model.bias(q, dq, sig)
            worst = max(worst, rel(Y @ s, rhs))
    assert worst < RTOL, worst


def test_inertia_symmetric_positive_definite(model):
    for q, _, _ in states(model.n, 10, seed=1):
        M = model.inertia(q) + np.diag(model.armature)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0
        assert model.mass_is_pd(model.params(), q)


def test_gravity_is_bias_at_rest_and_static_regressor(model):
    sig = model.params()
    fi = model.friction_index
    for q, dq, _ in states(model.n, 10, seed=2):
        g = model.gravity(q)
        assert rel(model.bias(q, np.zeros(model.n)), g) < RTOL
        assert rel(model.gravity(q, sig), g) < RTOL
        coulomb = sig[fi[:, 1]] * np.sign(dq)
        assert rel(model.static_regressor(q, dq) @ sig, g + coulomb) < RTOL


def test_with_payload_follows_payload_direction(model):
    d = model.payload_direction()
    assert np.any(d != 0)
    a, b = model.with_payload(0.2), model.with_payload(1.7)
    assert rel(b.params() - a.params(), 1.5 * d) < RTOL
    q = np.linspace(-1, 1, model.n)
    # the heavier payload weighs more: g changes by the payload's gravity regressor
    Yg = model.static_regressor(q, np.zeros(model.n))
    assert rel(b.gravity(q) - a.gravity(q), 1.5 * Yg @ d) < 1e-10


def test_friction_index_columns(model):
    fi = model.friction_index
    for q, dq, ddq in states(model.n, 3, seed=3):
        Y = model.regressor(q, dq, ddq)
        for j in range(model.n):
            col_v, col_c = np.zeros(model.n), np.zeros(model.n)
            col_v[j], col_c[j] = dq[j], np.sign(dq[j])
            assert np.array_equal(Y[:, fi[j, 0]], col_v)
            assert np.array_equal(Y[:, fi[j, 1]], col_c)


def test_project_keeps_a_valid_estimate_and_returns_a_copy(model):
    sig = model.params()
    out = model.project(sig)
    assert out is not sig
    assert rel(out, sig) < 1e-9
    assert model.mass_is_pd(out, np.zeros(model.n))
