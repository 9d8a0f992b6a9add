"""The gain rule of URDF arms: PID / PID-DAC gains of any RobotModel from its inertia over the task.

The sampled derivative loop with exact velocity is stable while T·K_d/λ < 2 on one joint (the
paper arm's analysis, :mod:`pidac.analysis`; for coupled joints the bound is on the spectral
radius, T·ρ(M(q)⁻¹ K_d) < 2). The rule keeps a gain margin of 2 on every posture of the task:

    K_d,j = λ_j / (T ρ*)                                                      [N m s/rad]
    λ_j   = min over the task of 1 / [(M(q) + diag(I_a))⁻¹]_jj                [kg m²]
    ρ*    = max over the task of ρ((M(q) + diag(I_a))⁻¹ diag(λ))              (>= 1)
    K_p,j = K_d,j · kp_ratio,  K_i,j = K_d,j · ki_ratio    [N m/rad, N m/(rad s)]

with kp_ratio = 1 s⁻¹ and ki_ratio = 1/30 s⁻² by default: the ratios of the paper's Table 2
(K_p : K_d : K_i = 1.5 : 1.5 : 0.05). λ_j is joint j's effective inertia with the other joints
free (the inertia a torque on joint j alone sees), ρ* divides out the coupling between joints
(1 for decoupled joints), so T·ρ(M⁻¹K_d) <= 1 on the whole task: half the bound. The task is
q(t) = q0 + A sin(2π t / P), taken at ``points`` instants of one period, with the model's
payload. Source: issue 11 (URDF arms) of this project; the bound, the paper's Eq. 1 loop
sampled with period T (README, "What reproduces").

A margin of 2 in gain is not a delay margin: with one sample of actuator delay these designs
are close to their limit (``pidac analyze``); :func:`pidac.design` scales them for a delay.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RuleGains", "coupling_radius", "effective_inertia", "rule_gains"]


def _task_inertias(model, q0, amplitude, period, points: int = 101):
    """M(q) + diag(I_a) at ``points`` instants of one period of the task sine."""
    q0 = np.asarray(q0, float)
    a = np.asarray(amplitude, float)
    for t in np.linspace(0.0, period, points):
        yield model.inertia(q0 + a * np.sin(2 * np.pi * t / period)) + np.diag(model.armature)


def effective_inertia(model, q0, amplitude, period, points: int = 101) -> np.ndarray:
    """λ_j [kg m²] (module docstring) on q = q0 + A sin(2π t / P), shape (n,)."""
    out = np.full(model.n, np.inf)
    for M in _task_inertias(model, q0, amplitude, period, points):
        out = np.minimum(out, 1.0 / np.diag(np.linalg.inv(M)))
    return out


def coupling_radius(model, lam, q0, amplitude, period, points: int = 101) -> float:
    """ρ* = max over the task of ρ((M + diag(I_a))⁻¹ diag(λ)) (module docstring), dimensionless."""
    return max(float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(lam))).real))
               for M in _task_inertias(model, q0, amplitude, period, points))


@dataclass(frozen=True)
class RuleGains:
    """The rule's gains per joint: ``kp`` [N m/rad], ``ki`` [N m/(rad s)], ``kd`` [N m s/rad];
    ``lam`` the effective inertias λ [kg m²], ``rho`` the coupling divisor ρ* (module docstring)."""
    kp: tuple
    ki: tuple
    kd: tuple
    lam: tuple
    rho: float


def rule_gains(model, *, q0, amplitude, period: float, dt: float, kp_ratio: float = 1.0,
               ki_ratio: float = 1.0 / 30.0, points: int = 101) -> RuleGains:
    """The gain rule (module docstring) for ``model`` (a RobotModel) on the task q0 + A sin(2π t/P)
    [rad, rad, s] with sample period ``dt`` = T [s]; ``kp_ratio`` [1/s] and ``ki_ratio`` [1/s²]
    are K_p/K_d and K_i/K_d (default Table 2's)."""
    if not (dt > 0 and period > 0):
        raise ValueError(f"the gain rule needs dt > 0 and period > 0, got dt = {dt!r}, period = {period!r}")
    lam = effective_inertia(model, q0, amplitude, period, points)
    rho = coupling_radius(model, lam, q0, amplitude, period, points)
    kd = lam / (dt * rho)
    t = lambda v: tuple(float(x) for x in v)     # noqa: E731
    return RuleGains(kp=t(kd * kp_ratio), ki=t(kd * ki_ratio), kd=t(kd), lam=t(lam), rho=float(rho))
