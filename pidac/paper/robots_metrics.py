"""The numbers of the URDF-arm report: tracking per phase, identification errors (and the gain rule).

The gain rule of the built-in URDF scenarios is the library's
(:func:`pidac.analysis.gain_rule.rule_gains`); it is re-exported here for the report.

Identification metrics (issue 11 targets): a base parameter's share of the torque energy
over a phase, E_i = Σ_k ‖Y_k[:, i] σ_i‖² / Σ_l Σ_k ‖Y_k[:, l] σ_l‖² (shares of the summed
column energies, so they add up to 1 whatever the cancellation between columns), with Y on
the reference (θ_d, θ̇_d, θ̈_d); the gravity base parameters are those whose column of
Y(q, 0, 0) is not zero, their shares computed on Y(θ_d, 0, 0); relative errors
|σ̂_i - σ_i| / |σ_i|.
"""
from __future__ import annotations

import numpy as np

from ..analysis.gain_rule import coupling_radius, effective_inertia, rule_gains

__all__ = [
    "coupling_radius",
    "effective_inertia",
    "energy_share",
    "gravity_columns",
    "phase_errors",
    "reference_rows",
    "relative_errors",
    "rule_gains",
    "timing_fit",
]


def phase_errors(res, t0: float, t1: float) -> dict:
    """RMS and max |θ_d - θ| per joint [rad] over t0 <= t < t1."""
    m = (res.t >= t0 - 1e-12) & (res.t < t1 - 1e-12)
    e = res.error[m]
    if e.shape[0] == 0:
        return {"rms": [float("nan")] * res.error.shape[1], "max": [float("nan")] * res.error.shape[1]}
    return {"rms": np.sqrt(np.mean(e ** 2, axis=0)).tolist(), "max": np.max(np.abs(e), axis=0).tolist()}


def reference_rows(ctl, t0: float, t1: float, dt: float, stride: int = 5):
    """[θ_d, θ̇_d, θ̈_d] (k, 3, n) of the controller's reference every ``stride`` samples in [t0, t1)."""
    ts = np.arange(t0, t1 - 1e-12, stride * dt)
    return np.array([ctl.reference(t) for t in ts])


def energy_share(model, rows, sigma, gravity_only: bool = False) -> np.ndarray:
    """E_i (module docstring), (p,), on the reference rows (k, 3, n) and parameters σ;
    ``gravity_only``: on Y(θ_d, 0, 0)."""
    num = np.zeros(len(sigma))
    z = np.zeros(model.n)
    for r in rows:
        Y = model.regressor(r[0], z, z) if gravity_only else model.regressor(r[0], r[1], r[2])
        num += np.sum((Y * sigma) ** 2, axis=0)
    return num / num.sum()


def gravity_columns(model, n_states: int = 20, seed: int = 0) -> np.ndarray:
    """Indices of the base parameters whose gravity column Y(q, 0, 0) is not zero (random q)."""
    rng = np.random.default_rng(seed)
    z = np.zeros(model.n)
    acc = np.zeros(len(model.param_names))
    for _ in range(n_states):
        acc += np.abs(model.static_regressor(rng.uniform(-np.pi, np.pi, model.n), z)).sum(axis=0)
    return np.flatnonzero(acc > 1e-9 * acc.max())


def relative_errors(sigma_hat, sigma_true, idx) -> np.ndarray:
    """|σ̂_i - σ_i| / |σ_i| for the indices ``idx``."""
    idx = np.asarray(idx, int)
    return np.abs(sigma_hat[idx] - sigma_true[idx]) / np.maximum(np.abs(sigma_true[idx]), 1e-300)


def timing_fit(res, ctl, t0: float) -> dict:
    """The error explained by a time shift, over t >= t0: e ≈ -δ θ̇_d per joint (least squares),
    so θ runs δ [s] ahead of θ_d (δ < 0: behind); ``rms_rest`` [rad] is what the shift leaves."""
    m = res.t >= t0 - 1e-12
    e = res.error[m]
    if e.shape[0] == 0:                       # the run ended (diverged) before t0
        nan = [float("nan")] * res.error.shape[1]
        return {"lead": nan, "rms_rest": nan}
    v = np.array([ctl.reference(t)[1] for t in res.t[m]])
    c = np.sum(e * v, axis=0) / np.maximum(np.sum(v * v, axis=0), 1e-300)
    return {"lead": (-c).tolist(), "rms_rest": np.sqrt(np.mean((e - c * v) ** 2, axis=0)).tolist()}
