"""pidac.fixed_la: fixed-order products and QR against NumPy/SciPy (independent implementations)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from pidac.fixed_la import congruence_sum, matvec, qr_householder, rows_times, solve_upper


def test_products_equal_numpy():
    rng = np.random.default_rng(3)
    A, x = rng.standard_normal((7, 70)), rng.standard_normal(70)
    assert np.allclose(matvec(A, x, np.empty(7)), A @ x, rtol=1e-13, atol=1e-13)
    X, B = rng.standard_normal((5, 10)), rng.standard_normal((10, 36))
    assert np.allclose(rows_times(X, B, np.empty((5, 36))), X @ B, rtol=1e-13, atol=1e-13)
    J, S = rng.standard_normal((4, 6, 7)), rng.standard_normal((4, 6, 6))
    ref = sum(J[b].T @ S[b] @ J[b] for b in range(4))
    assert np.allclose(congruence_sum(J, S, np.empty((7, 7))), ref, rtol=1e-12, atol=1e-12)


def test_pivoted_qr_matches_lapack_and_reconstructs():
    rng = np.random.default_rng(4)
    W = rng.standard_normal((60, 9))
    W[:, 4] = W[:, 1] - 3 * W[:, 2]           # rank 8
    R, piv = qr_householder(W, True, 1e-10)
    _, R2, _ = scipy.linalg.qr(W, mode="economic", pivoting=True)
    assert np.allclose(np.abs(np.diag(R)), np.abs(np.diag(R2)), rtol=1e-12, atol=1e-12)
    assert abs(R[-1, -1]) < 1e-12 * abs(R[0, 0])
    # W Π = Q R: the Gram matrices agree (Q orthogonal)
    assert np.allclose(W[:, piv].T @ W[:, piv], R.T @ R, rtol=1e-12, atol=1e-10)
    # columns tied in norm are taken by index: a copy of column 0 is never chosen before it
    W2 = np.column_stack([W[:, 0], W[:, 3], W[:, 0]])
    _, piv2 = qr_householder(W2, True, 1e-10)
    assert list(piv2).index(0) < list(piv2).index(2)


def test_solve_upper():
    rng = np.random.default_rng(5)
    R = np.triu(rng.standard_normal((6, 6))) + 4 * np.eye(6)
    B = rng.standard_normal((6, 3))
    assert np.allclose(R @ solve_upper(R, B), B, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("pivoting", [True, False])
def test_qr_of_a_full_rank_matrix_matches_numpy(pivoting):
    W = np.random.default_rng(6).standard_normal((40, 6))
    R, piv = qr_householder(W, pivoting, 1e-10)
    R2 = np.linalg.qr(W[:, piv], mode="r")
    assert np.allclose(np.abs(R), np.abs(R2), rtol=1e-12, atol=1e-12)
