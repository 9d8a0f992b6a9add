"""The noise gain's Gramian (A W Aᵀ − W + Q = 0) where SciPy warns about an eigenvalue pair
(issue 20): no warning leaks, and the result is checked against the closed form of a
diagonalizable A, W = T [(T⁻¹ Q T⁻ᵀ)_ij / (1 − λ_i λ_j)] Tᵀ."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg

from pidac.analysis.loop import h2_rows, smith_gramian, stein_gramian, stein_residual


def _case(eig, n=12, seed=0):
    rng = np.random.default_rng(seed)
    T = rng.normal(size=(n, n))
    lam = np.r_[eig, rng.uniform(-0.5, 0.5, n - len(eig))]
    A = T @ np.diag(lam) @ np.linalg.inv(T)
    B = rng.normal(size=(n, 2))
    Q = B @ B.T
    Ti = np.linalg.inv(T)
    G = Ti @ Q @ Ti.T
    W = T @ (G / (1.0 - np.outer(lam, lam))) @ T.T
    return A, B, Q, W


def test_scipy_warns_on_this_case_and_stein_gramian_does_not():
    A, _, Q, W_true = _case([-1 + 1e-10, 1 - 1e-8], seed=1)   # a mode near z = -1 beside one near z = 1
    with pytest.warns(RuntimeWarning, match="eigenvalue pair"):
        W0 = scipy.linalg.solve_discrete_lyapunov(A, Q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # any warning fails the test
        W = stein_gramian(A, Q)
    err0 = np.max(np.abs(W0 - W_true)) / np.max(np.abs(W_true))
    err = np.max(np.abs(W - W_true)) / np.max(np.abs(W_true))
    assert stein_residual(A, W, Q) < 1e-6 < stein_residual(A, W0, Q) and err < 1e-3 and err < err0 / 100


def test_a_well_posed_case_is_scipys_answer_to_rounding():
    A, B, Q, W_true = _case([0.9, -0.8])
    W = stein_gramian(A, Q)
    np.testing.assert_allclose(W, W_true, rtol=1e-10, atol=1e-10 * np.abs(W_true).max())
    np.testing.assert_allclose(smith_gramian(A, Q), W_true, rtol=1e-10, atol=1e-10 * np.abs(W_true).max())
    C, D = np.eye(12)[:3], np.zeros((3, 2))
    np.testing.assert_allclose(h2_rows(A, B, C, D), np.sqrt(np.diag(W_true)[:3]), rtol=1e-10)


def test_unstable_loop_has_infinite_noise_gain():
    A, B, _, _ = _case([1.01])
    assert np.all(np.isinf(h2_rows(A, B, np.eye(12)[:2], np.zeros((2, 2)))))
