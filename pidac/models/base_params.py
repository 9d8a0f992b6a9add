"""Base (identifiable) parameters by QR with column pivoting of a stacked regressor.

The inverse dynamics is linear in the standard parameters σ_s (10 per body, friction and
armature per joint): τ = Y_s(q, q̇, q̈) σ_s. Some columns of Y_s are zero or linear
combinations of others for *every* state, so σ_s is not identifiable; the base parameters are

    σ_b = σ_1 + β σ_2 = K σ_s,    Y_s σ_s = Y_b σ_b,    Y_b = Y_s[:, P1]

with P1 the r independent columns, P2 the others and β (r × (p - r)) their coefficients
(Gautier 1990, "Numerical calculation of the base inertial parameters of robots",
J. Robotic Systems 8(4); Gautier & Khalil 1990). Numerical method: stack
W = [Y_s(x_1); ...; Y_s(x_N)] over N random states x_k (q uniform in [-π, π] for revolute
joints, in the limits for prismatic ones: URDF limits can be degenerate; q̇, q̈ standard
normal, rad/s, rad/s²), factor W Π = Q R with column pivoting (:func:`pidac.fixed_la.qr_householder`:
a fixed order of operations, and columns tied to 1e-10 in norm taken by index, so the chosen
columns and their coefficients do not depend on the BLAS kernel or the CPU), take the numerical rank
r = #{|R_ii| > N·ε·|R_11|} (Gautier's tolerance), P1 = Π[:r], P2 = Π[r:] and
β = R_11⁻¹ R_12 (entries below 1e-13·max(1, max|β|) are rounding of exact zeros and set
to 0). The base columns are then re-ordered by standard index, so the order does not depend
on the pivoting.

``metric`` is R of the QR of W_b = W[:, P1] divided by √N: ‖metric·Δσ_b‖ is the RMS torque
[N m] that a base-parameter change Δσ_b produces over the sampled states, the metric used by
:mod:`pidac.models.consistent`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..fixed_la import qr_householder, rows_times, solve_upper

__all__ = ["BaseParameters", "numerical_base", "sample_states", "PIVOT_TIE"]

PIVOT_TIE = 1e-10   # relative squared-norm difference under which two pivot columns count as tied


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The map from standard to base parameters σ_b = K σ_s (see the module docstring)."""

    independent: np.ndarray      # (r,) standard indices of the base columns, ascending
    dependent: np.ndarray        # (p - r,) standard indices of the other columns
    beta: np.ndarray             # (r, p - r): σ_b = σ_s[independent] + beta @ σ_s[dependent]
    standard_names: tuple[str, ...]
    metric: np.ndarray           # (r, r) upper triangular, torque metric [N m per unit σ_b]
    column_rms: np.ndarray       # (p,) RMS over the samples of each standard column of Y_s
    condition_number: float      # 2-norm condition number of W_b with unit-norm columns
    n_samples: int
    group_ranks: dict = field(default_factory=dict)  # {group: rank of W restricted to it}
    K: np.ndarray = field(init=False)
    names: tuple[str, ...] = field(init=False)
    expressions: tuple[str, ...] = field(init=False)

    def __post_init__(self):
        p = len(self.standard_names)
        K = np.zeros((self.rank, p))
        K[np.arange(self.rank), self.independent] = 1.0
        K[:, self.dependent] = self.beta
        K.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "names", tuple(self.standard_names[i] for i in self.independent))
        object.__setattr__(self, "expressions", tuple(self._expression(i) for i in range(self.rank)))

    @property
    def rank(self) -> int:
        """Number of base parameters r."""
        return int(self.independent.size)

    def to_base(self, sigma_s) -> np.ndarray:
        """σ_b = K σ_s, shape (r,) (or (..., r) for stacked σ_s), in a fixed order of operations."""
        s = np.asarray(sigma_s, dtype=float)
        flat = np.ascontiguousarray(s.reshape(-1, s.shape[-1]))
        out = rows_times(flat, np.ascontiguousarray(self.K.T), np.empty((flat.shape[0], self.rank)))
        return out.reshape(s.shape[:-1] + (self.rank,))

    def lift(self, sigma_b) -> np.ndarray:
        """A standard vector with K σ_s = σ_b: σ_b on the independent entries, 0 elsewhere."""
        out = np.zeros(len(self.standard_names))
        out[self.independent] = sigma_b
        return out

    def count(self, standard_mask) -> int:
        """How many base parameters have their independent column among ``standard_mask``."""
        return int(np.count_nonzero(np.asarray(standard_mask, bool)[self.independent]))

    def _expression(self, i: int) -> str:
        terms = [self.standard_names[self.independent[i]]]
        for c, j in zip(self.beta[i], self.dependent):
            if c != 0.0:
                terms.append(f"{c:+.6g} {self.standard_names[j]}")
        return " ".join(terms)


def sample_states(n: int, n_samples: int, prismatic=None, limits=None, seed: int = 0):
    """Random states (q, q̇, q̈), each (n_samples, n), as described in the module docstring.

    ``prismatic`` (n,) bool marks prismatic joints, sampled uniformly within ``limits``
    (n, 2) [m] when finite, else in [-1, 1] m; revolute joints in [-π, π] rad.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.full(n, -np.pi), np.full(n, np.pi)
    if prismatic is not None:
        pr = np.asarray(prismatic, bool)
        lim = np.asarray(limits, float) if limits is not None else np.full((n, 2), np.inf)
        fin = pr & np.isfinite(lim).all(axis=1) & (lim[:, 1] > lim[:, 0])
        lo[pr], hi[pr] = -1.0, 1.0
        lo[fin], hi[fin] = lim[fin, 0], lim[fin, 1]
    q = rng.uniform(lo, hi, (n_samples, n))
    return q, rng.standard_normal((n_samples, n)), rng.standard_normal((n_samples, n))


def _rank(W, tol_scale) -> int:
    if W.shape[1] == 0:
        return 0
    d = np.abs(np.diag(scipy.linalg.qr(W, mode="r", pivoting=True)[0]))
    return int(np.count_nonzero(d > tol_scale * d[0])) if d[0] > 0 else 0


def numerical_base(regressor, standard_names, states, groups=None) -> BaseParameters:
    """Base parameters of ``regressor(q, dq, ddq) -> (n, p)`` over ``states`` = (q, dq, ddq).

    Gautier's numerical method, as in the module docstring. ``groups`` = {name: column mask}:
    the number of identifiable combinations of those columns alone (the rank of W restricted
    to them, same tolerance), e.g. the inertial parameters without friction and armature.
    """
    qs, dqs, ddqs = states
    W = np.vstack([regressor(q, dq, ddq) for q, dq, ddq in zip(qs, dqs, ddqs)])
    rows, p = W.shape
    if p != len(standard_names):
        raise ValueError(f"regressor has {p} columns but {len(standard_names)} names")
    R, piv = qr_householder(np.ascontiguousarray(W), True, PIVOT_TIE)
    d = np.abs(np.diag(R))
    tol = max(rows, p) * np.finfo(float).eps * d[0]
    r = int(np.count_nonzero(d > tol))
    if r == 0:
        raise ValueError("the regressor is zero on every sampled state: no identifiable parameter")
    beta = solve_upper(np.ascontiguousarray(R[:r, :r]), np.ascontiguousarray(R[:r, r:]))
    order = np.argsort(piv[:r])  # base columns by standard index
    indep, beta = piv[:r][order], beta[order]
    dep = piv[r:]
    beta[np.abs(beta) < 1e-13 * max(1.0, float(np.abs(beta).max(initial=0.0)))] = 0.0
    Wb = W[:, indep]
    metric, _ = qr_householder(np.ascontiguousarray(Wb / np.sqrt(len(qs))), False, 0.0)
    metric *= np.sign(np.diag(metric))[:, None]  # positive diagonal: unique
    norms = np.linalg.norm(Wb, axis=0)
    cond = float(np.linalg.cond(Wb / norms))
    return BaseParameters(independent=indep, dependent=dep, beta=beta,
                          standard_names=tuple(standard_names), metric=metric,
                          column_rms=np.sqrt(np.einsum("ij,ij->j", W, W, optimize=False)) / np.sqrt(len(qs)),
                          condition_number=cond, n_samples=len(qs),
                          group_ranks={k: _rank(W[:, np.asarray(v, bool)], max(rows, p) * np.finfo(float).eps)
                                       for k, v in (groups or {}).items()})
