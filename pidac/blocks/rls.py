"""Online identification: recursive least squares (paper Eq. 10-11) and its batch twin.

RLS with forgetting factor λ (λ = 1 is the paper), for a regressor Λ (m × n), output τ (m):

    S   = λ·I + Λ P Λᵀ
    K   = P Λᵀ S⁻¹                        (= P_N Λᵀ, so Eq. 10 is σ_N = σ_{N-1} - K (Λ σ_{N-1} - τ))
    P_N = (P - K Λ P) / λ                  (Eq. 11 for λ = 1)
    σ_N = σ_{N-1} - K (Λ σ_{N-1} - τ)      (Eq. 10)

The core order symmetrizes P after every update (½(P + Pᵀ)) so rounding cannot make it
indefinite; the wide order for many parameters forms P_N = (P - G Gᵀ)/λ, G = PΛᵀ L⁻ᵀ, S = L Lᵀ,
from P's lower triangle and mirrors it (symmetric by construction, :func:`_rls_wide`); an
optional bound on trace(P) rescales P when forgetting with poor excitation would blow it up.
After N updates σ_N is exactly the minimizer of

    Σ_i λ^{N-i} ‖Λ_i σ - τ_i‖² + λ^N (σ - σ0)ᵀ P0⁻¹ (σ - σ0)

(:func:`batch_least_squares`), which the tests check.

The regressor is any model's (m outputs = joints, n parameters); keeping M̂ positive definite
is the model's own projection (``RobotModel.project``; the paper arm's in
:mod:`pidac.models.paper_arm`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import compiled_entry, njit

__all__ = ["RLS", "RLSParams", "rls_update", "rls_update_packed", "batch_least_squares",
           "offline_least_squares", "workspace_rows", "WIDE"]

#: from this many parameters on, :func:`rls_update` takes the wide loop order (:func:`_rls_wide`)
WIDE = 24


@njit
def workspace_rows(n, m):
    """Rows of the (rows, m) RLS workspace W for n parameters and m outputs (see :func:`rls_update`)."""
    return 2 * n + m + 1 + -(-n // max(m, 1))


@njit
def rls_update(lam, trace_max, sigma, P, Lam, tau, W):
    """One RLS update (Eq. 10-11) in place on sigma (n,), P (n, n).

    W is the (:func:`workspace_rows` (n, m), m) workspace: in the core order rows [0, n) PΛᵀ,
    [n, 2n) K, [2n, 2n+m) chol(S), row 2n+m the a-priori error Λσ - τ; the wide order reads it
    flat (:func:`_rls_wide`). Returns ‖Λσ_{N-1} - τ‖².

    The arithmetic is :func:`_rls_core`; for the arm's regressor (m = 2 outputs, n = 9
    parameters) it is compiled with those sizes as constants, so the compiler unrolls the
    short loops over the outputs (about 1.5x faster, the same operations in the same order:
    bit-identical to the general path). From :data:`WIDE` parameters on (a URDF arm's base
    parameters) it is :func:`_rls_wide`: the same equations with the long loops innermost, so
    they run on vector instructions (the tests hold it equal to :func:`_rls_core` to 1e-12).
    """
    m, n = Lam.shape
    if m == 2 and n == 9:
        return _rls_core(lam, trace_max, sigma, P, Lam, tau, W, 2, 9)
    if W.shape[0] < workspace_rows(n, m) or W.shape[1] != m:
        raise ValueError("rls_update: the workspace W must have workspace_rows(n, m) rows of m")
    if n >= WIDE:
        return _rls_wide(lam, trace_max, sigma, P, Lam, tau, W)
    return _rls_core(lam, trace_max, sigma, P, Lam, tau, W, m, n)


@njit(inline="always")
def _prior_error(Lam, sigma, tau, err, m, n):
    """err = Λσ - τ (m,) in place for an (m, n) Λ; returns ‖err‖²."""
    e2 = 0.0
    for a in range(m):
        acc = -tau[a]
        for k in range(n):
            acc += Lam[a, k] * sigma[k]
        err[a] = acc
        e2 += acc * acc
    return e2


@njit(inline="always")
def _bound_trace(P, tr, trace_max):
    """P ← P · trace_max / tr when its trace tr exceeds trace_max (the optional bound)."""
    if tr > trace_max:
        s = trace_max / tr
        n = P.shape[0]
        for i in range(n):
            for j in range(n):
                P[i, j] *= s


@njit(inline="always")
def _cholesky_in_place(L, m):
    """The lower Cholesky factor of the symmetric S held in L's lower triangle (m, m), in place."""
    for a in range(m):
        for b in range(a + 1):
            acc = L[a, b]
            for k in range(b):
                acc -= L[a, k] * L[b, k]
            if a == b:
                L[a, a] = math.sqrt(acc)
            else:
                L[a, b] = acc / L[b, b]


@njit(inline="always")
def _rls_core(lam, trace_max, sigma, P, Lam, tau, W, m, n):
    """The body of :func:`rls_update` for an (m, n) regressor (m, n passed in, see there)."""
    PL = W[0:n]
    K = W[n:2 * n]
    L = W[2 * n:2 * n + m]
    err = W[2 * n + m]
    # PΛᵀ
    for i in range(n):
        for a in range(m):
            acc = 0.0
            for k in range(n):
                acc += P[i, k] * Lam[a, k]
            PL[i, a] = acc
    # S = λI + Λ P Λᵀ, Cholesky factor in place (lower)
    for a in range(m):
        for b in range(a + 1):
            acc = lam if a == b else 0.0
            for k in range(n):
                acc += Lam[a, k] * PL[k, b]
            L[a, b] = acc
    _cholesky_in_place(L, m)
    # K = PΛᵀ S⁻¹: solve S Kᵢᵀ = (PΛᵀ)ᵢᵀ row by row
    for i in range(n):
        for a in range(m):
            acc = PL[i, a]
            for k in range(a):
                acc -= L[a, k] * K[i, k]
            K[i, a] = acc / L[a, a]
        for a in range(m - 1, -1, -1):
            acc = K[i, a]
            for k in range(a + 1, m):
                acc -= L[k, a] * K[i, k]
            K[i, a] = acc / L[a, a]
    # a-priori error and σ update (Eq. 10)
    e2 = _prior_error(Lam, sigma, tau, err, m, n)
    for i in range(n):
        acc = 0.0
        for a in range(m):
            acc += K[i, a] * err[a]
        sigma[i] -= acc
    # P ← (P - K (PΛᵀ)ᵀ)/λ, symmetrized (Eq. 11)
    inv = 1.0 / lam
    tr = 0.0
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for a in range(m):
                acc += 0.5 * (K[i, a] * PL[j, a] + K[j, a] * PL[i, a])
            v = 0.5 * (P[i, j] + P[j, i]) - acc
            v *= inv
            P[i, j] = v
            P[j, i] = v
        tr += P[i, i]
    _bound_trace(P, tr, trace_max)
    return e2


@njit
def _rls_wide(lam, trace_max, sigma, P, Lam, tau, W):
    """The module equations with the loops over the n parameters innermost, and S's Cholesky
    factor L (S = L Lᵀ) used once: with G = PΛᵀ L⁻ᵀ,

        K (Λσ - τ) = G L⁻¹ (Λσ - τ),      K Λ P = G Gᵀ,

    so P_N = (P - G Gᵀ)/λ is formed on its lower triangle and mirrored (symmetric by
    construction, half the products of K (PΛᵀ)ᵀ symmetrized) and K is never formed.

    The workspace W is read flat: (PΛᵀ)ᵀ (m, n), Gᵀ (m, n), L (m, m), the error (m), a row
    buffer (n). PΛᵀ is taken as (Λ P)ᵀ, P being symmetric.
    """
    m, n = Lam.shape
    F = W.reshape(-1)
    o1, o2, o3, o4 = m * n, 2 * m * n, 2 * m * n + m * m, 2 * m * n + m * m + m
    PLt = F[0:o1].reshape((m, n))
    Gt = F[o1:o2].reshape((m, n))
    L = F[o2:o3].reshape((m, m))
    err = F[o3:o4]
    row = F[o4:o4 + n]
    for a in range(m):                          # (PΛᵀ)ᵀ = Λ P
        for i in range(n):
            PLt[a, i] = 0.0
        for k in range(n):
            la = Lam[a, k]
            if la != 0.0:                       # a URDF regressor row is about half zeros
                for i in range(n):
                    PLt[a, i] += la * P[k, i]
    for a in range(m):                          # S = λI + Λ P Λᵀ and its Cholesky factor (lower)
        for b in range(a + 1):
            acc = lam if a == b else 0.0
            for k in range(n):
                acc += Lam[a, k] * PLt[b, k]
            L[a, b] = acc
    _cholesky_in_place(L, m)
    for a in range(m):                          # Gᵀ = L⁻¹ (PΛᵀ)ᵀ: forward substitution
        for i in range(n):
            Gt[a, i] = PLt[a, i]
        for k in range(a):
            lk = L[a, k]
            for i in range(n):
                Gt[a, i] -= lk * Gt[k, i]
        d = 1.0 / L[a, a]
        for i in range(n):
            Gt[a, i] *= d
    e2 = _prior_error(Lam, sigma, tau, err, m, n)     # a-priori error Λσ - τ
    for a in range(m):                          # err ← L⁻¹ err, then σ -= G err (Eq. 10)
        acc = err[a]
        for k in range(a):
            acc -= L[a, k] * err[k]
        err[a] = acc / L[a, a]
    for a in range(m):
        ea = err[a]
        for i in range(n):
            sigma[i] -= Gt[a, i] * ea
    inv = 1.0 / lam                             # P ← (P - G Gᵀ)/λ (Eq. 11), lower triangle, mirrored
    tr = 0.0
    for i in range(n):
        for j in range(i + 1):
            row[j] = 0.0
        for a in range(m):
            gi = Gt[a, i]
            for j in range(i + 1):
                row[j] += gi * Gt[a, j]
        for j in range(i + 1):
            v = (P[i, j] - row[j]) * inv
            P[i, j] = v
            P[j, i] = v
        tr += P[i, i]
    _bound_trace(P, tr, trace_max)
    return e2


@dataclass(frozen=True)
class RLSParams:
    """RLS settings: forgetting λ ∈ (0, 1] (paper: 1) and an upper bound on trace(P) (paper: none)."""
    forgetting: float = 1.0
    trace_max: float = math.inf

    def __post_init__(self):
        if not (0.0 < self.forgetting <= 1.0):
            raise ValueError(f"RLS forgetting must be in (0, 1], got {self.forgetting}")
        if not self.trace_max > 0:
            raise ValueError(f"RLS trace_max must be > 0, got {self.trace_max}")


@njit
def rls_update_packed(state, Lam, tau):
    """:func:`rls_update` on one packed buffer: state = [λ, trace_max, σ (n), P (n·n), W].

    W is the (:func:`workspace_rows` (n, m), m) workspace, row-major. The same arithmetic as :func:`rls_update`
    (it is called), with three array arguments to unbox instead of five: the fast path of
    :meth:`RLS.update`. A buffer of the wrong size raises instead of writing out of bounds.
    """
    m, n = Lam.shape
    a = 2 + n
    b = a + n * n
    rows = workspace_rows(n, m)
    c = b + rows * m
    if state.shape[0] != c or tau.shape[0] != m:
        raise ValueError("rls_update_packed: state or tau does not match the regressor's shape")
    sigma = state[2:a]
    P = state[a:b].reshape((n, n))
    W = state[b:c].reshape((rows, m))
    return rls_update(state[0], state[1], sigma, P, Lam, tau, W)


_F8 = np.dtype(np.float64)
_ND = np.ndarray


class RLS:
    """Recursive least squares over an (m, n) regressor (Eq. 10-11); thin class over :func:`rls_update`.

    ``RLS(sigma0, P0, forgetting=1.0)``; Table 2: σ0 = 0, P0 = 100·I.

    σ, P and the workspace live in one buffer (see :func:`rls_update_packed`); ``sigma`` and
    ``P`` are views of it, updated in place (assigning to them copies into the buffer). The
    buffer is laid out for the number of outputs m of the first update; an update with another
    m moves σ and P to a new buffer, so views taken before then stop following the estimates.
    """

    def __init__(self, sigma0, P0, forgetting: float = 1.0, *, trace_max: float = math.inf):
        self.params = RLSParams(float(forgetting), float(trace_max))
        sigma = np.array(sigma0, dtype=float)
        if sigma.ndim != 1:
            raise ValueError("RLS: P0 must be finite (n, n) or scalar and sigma0 finite (n,)")
        n = sigma.shape[0]
        P0 = np.asarray(P0, dtype=float)
        P = P0 * np.eye(n) if P0.ndim == 0 else P0.copy()
        if P.shape != (n, n) or not np.all(np.isfinite(P)) or not np.all(np.isfinite(sigma)):
            raise ValueError("RLS: P0 must be finite (n, n) or scalar and sigma0 finite (n,)")
        if not np.allclose(P, P.T) or np.linalg.eigvalsh(P).min() <= 0:
            raise ValueError("RLS: P0 must be symmetric positive definite")
        self._n = n
        self._shape = None          # (m, n) the buffer is laid out for
        self._fn: Any = None
        self._layout(0, sigma, P)

    def _layout(self, m, sigma, P):
        n = self._n
        state = np.zeros(2 + n + n * n + workspace_rows(n, m) * m)
        state[0] = self.params.forgetting
        state[1] = self.params.trace_max
        state[2:2 + n] = sigma
        state[2 + n:2 + n + n * n] = P.ravel()
        self._state = state
        self._sigma = state[2:2 + n]
        self._P = state[2 + n:2 + n + n * n].reshape(n, n)

    @property
    def sigma(self) -> np.ndarray:
        """The current estimate σ̂ (Eq. 10), a view: do not write into it."""
        return self._sigma

    @sigma.setter
    def sigma(self, value) -> None:
        self._sigma[:] = value

    @property
    def P(self) -> np.ndarray:
        """The current covariance P (Eq. 11), a view: do not write into it."""
        return self._P

    @P.setter
    def P(self, value) -> None:
        self._P[:] = value

    def _prepare(self, Lam, tau) -> None:
        if Lam.ndim != 2 or Lam.shape[1] != self._n or tau.shape != (Lam.shape[0],) or Lam.shape[0] < 1:
            raise ValueError(f"RLS.update: Λ must be (m, {self._n}) and τ (m,), got {Lam.shape} and {tau.shape}")
        m = Lam.shape[0]
        if self._shape is None or self._shape[0] != m:
            self._layout(m, self._sigma.copy(), self._P.copy())
        self._shape = Lam.shape
        self._fn = compiled_entry(rls_update_packed, (self._state, Lam, tau))

    def update(self, Lambda, tau) -> np.ndarray:
        """One update with regressor Λ (m, n) and output τ (m,); returns σ (a view, updated in place)."""
        if (type(Lambda) is _ND and type(tau) is _ND and Lambda.dtype is _F8 and tau.dtype is _F8
                and Lambda.flags.c_contiguous and tau.flags.c_contiguous and Lambda.shape == self._shape):
            self._fn(self._state, Lambda, tau)     # the kernel checks τ's length
            return self._sigma
        return self._update_slow(Lambda, tau)

    def _update_slow(self, Lambda, tau) -> np.ndarray:
        Lambda = np.ascontiguousarray(Lambda, dtype=float)
        tau = np.ascontiguousarray(tau, dtype=float)
        if Lambda.shape != self._shape or tau.shape != (Lambda.shape[0],):
            self._prepare(Lambda, tau)
        self._fn(self._state, Lambda, tau)
        return self._sigma


def batch_least_squares(Lambdas, taus, sigma0=None, P0=None, forgetting: float = 1.0) -> np.ndarray:
    """argmin Σ λ^{N-i}‖Λ_i σ - τ_i‖² + λ^N (σ-σ0)ᵀ P0⁻¹ (σ-σ0), by one stacked lstsq.

    With ``P0=None`` there is no prior term (plain offline least squares).
    """
    Lams = np.asarray(Lambdas, dtype=float)
    taus = np.asarray(taus, dtype=float)
    N, m, n = Lams.shape
    w = np.sqrt(forgetting ** (N - 1 - np.arange(N)))
    A = (Lams * w[:, None, None]).reshape(N * m, n)
    b = (taus * w[:, None]).reshape(N * m)
    if P0 is not None:
        P0 = np.asarray(P0, dtype=float)
        P0 = P0 * np.eye(n) if P0.ndim == 0 else P0
        s0 = np.zeros(n) if sigma0 is None else np.asarray(sigma0, float)
        R = np.linalg.cholesky(np.linalg.inv(P0)).T * math.sqrt(forgetting ** N)  # RᵀR = λ^N P0⁻¹
        A = np.vstack([A, R])
        b = np.concatenate([b, R @ s0])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def offline_least_squares(Lambdas, taus) -> np.ndarray:
    """The paper's offline comparison: ordinary least squares over a window of samples."""
    return batch_least_squares(Lambdas, taus)
