"""Base parameters: a regressor with known dependencies, and invariance of the identifiable
subspace for the arms (the base set depends on the pivoting, the row space of K does not).

Counts (measured in DESIGN.md, "Numbers measured for the next steps"): UR5 36 of 60 inertial
parameters, Panda (7 joints) 43 of 70.
"""
from __future__ import annotations

import numpy as np
import pytest

from pidac.models.base_params import numerical_base, sample_states


def test_known_dependencies():
    """Columns (a, b, a + 2b, 0, c, -3c) of three free signals a, b, c: rank 3, and the
    identifiable combinations span {σ0 + σ2, σ1 + 2σ2, σ4 - 3σ5} whatever the pivoting."""
    def reg(q, dq, ddq):
        a, b, c = q[0] * dq[1] + dq, np.sin(q) - ddq, ddq * q[1]     # (2,) each: two rows
        return np.stack([a, b, a + 2 * b, 0 * a, c, -3 * c], 1)

    bp = numerical_base(reg, [f"s{i}" for i in range(6)], sample_states(2, 40, seed=1))
    assert bp.rank == 3
    assert 3 in bp.dependent                     # the zero column is never a base column
    truth = np.array([[1, 0, 1, 0, 0, 0], [0, 1, 2, 0, 0, 0], [0, 0, 0, 0, 1, -3]], float)
    X, *_ = np.linalg.lstsq(truth.T, bp.K.T, rcond=None)
    np.testing.assert_allclose(truth.T @ X, bp.K.T, atol=1e-12)
    sig = np.random.default_rng(0).normal(size=6)
    for q, dq, ddq in zip(*sample_states(2, 5, seed=2)):
        Y = reg(q, dq, ddq)
        np.testing.assert_allclose(Y[:, bp.independent] @ bp.to_base(sig), Y @ sig, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(bp.to_base(bp.lift(bp.to_base(sig))), bp.to_base(sig))


def test_sample_states_in_limits():
    q, dq, ddq = sample_states(3, 500, prismatic=[False, True, True],
                               limits=[[-1, 1], [0.0, 0.04], [-np.inf, np.inf]], seed=3)
    assert np.all(np.abs(q[:, 0]) <= np.pi)
    assert q[:, 1].min() >= 0.0 and q[:, 1].max() <= 0.04
    assert q[:, 2].min() >= -1 and q[:, 2].max() <= 1
    assert dq.shape == ddq.shape == (500, 3)


@pytest.mark.parametrize("name,inertial,total", [("ur5", 36, 52), ("panda", 43, 62), ("paper", 6, 11)])
def test_counts_and_subspace_invariance(name, inertial, total):
    pytest.importorskip("pinocchio")
    from pidac.models.robots import robot
    a = robot(name)
    b = robot(name, seed=12345, n_samples=300)
    assert a.base.group_ranks["inertial"] == inertial
    assert a.base.rank == b.base.rank == total
    # same identifiable subspace: rows of K_b are combinations of rows of K_a
    X, *_ = np.linalg.lstsq(a.base.K.T, b.base.K.T, rcond=None)
    assert np.max(np.abs(a.base.K.T @ X - b.base.K.T)) < 1e-9
    print(f"{name}: {a.base.rank} base parameters, {inertial} inertial of {10 * a.n}, "
          f"condition number {a.base.condition_number:.1f}")
    assert a.base.condition_number < 100
