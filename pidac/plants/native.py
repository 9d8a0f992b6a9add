"""The native plant: the arm of :mod:`pidac.arm`, continuous, sampled with zero-order hold.

Over one sample period T the torque is held; the state x = [θ1, θ2, θ̇1, θ̇2] is advanced
by ``substeps`` classical RK4 steps of h = T / substeps (default T = 2 ms, 20 sub-steps of
0.1 ms). Torque saturation (``ArmParams.torque_limit``) acts on the held torque, as an
actuator would.

Every plant (this one, :class:`pidac.mujoco_plant.MujocoPlant`) offers the same interface:
``reset(q0, dq0)``, ``step(tau)`` (advance one sample), ``set_arm(arm)`` (payload change),
``q``, ``dq``, ``t``.
"""
from __future__ import annotations

from typing import Literal

import numpy as np

from .._jit import njit
from ..models.paper_arm import ANGLE_SUM_CODES, FRICTION_CODES, ArmParams, accel

__all__ = ["NativePlant", "rk4_advance", "clip_torque"]


@njit
def clip_torque(tau, lim):
    """Saturate ``tau`` (n,) in place to ±lim; lim[j] = inf means no limit. Returns True if clipped."""
    hit = False
    for j in range(tau.shape[0]):
        if tau[j] > lim[j]:
            tau[j] = lim[j]
            hit = True
        elif tau[j] < -lim[j]:
            tau[j] = -lim[j]
            hit = True
    return hit


@njit
def rk4_advance(J, arm, fmode, eps, x, tau1, tau2, h, nsub, angle_sum=0):
    """Advance x = [θ1, θ2, θ̇1, θ̇2] in place by ``nsub`` RK4 steps of ``h`` under constant τ.

    Each of the 4 stages evaluates :func:`pidac.models.paper_arm.accel` once: sin and cos of θ1
    and θ2 once per stage, cos(θ1 + θ2) from them (``angle_sum`` = 0, default) or from its own
    libm call (1, pidac 0.2's arithmetic; :data:`pidac.models.paper_arm.ANGLE_SUM_CODES`)."""
    for _ in range(nsub):
        q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
        a1, a2 = accel(J, arm, fmode, eps, q1, q2, v1, v2, tau1, tau2, angle_sum)
        k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2
        hh = 0.5 * h
        b1, b2 = accel(J, arm, fmode, eps, q1 + hh * k1q1, q2 + hh * k1q2,
                       v1 + hh * k1v1, v2 + hh * k1v2, tau1, tau2, angle_sum)
        k2q1, k2q2, k2v1, k2v2 = v1 + hh * k1v1, v2 + hh * k1v2, b1, b2
        c1, c2 = accel(J, arm, fmode, eps, q1 + hh * k2q1, q2 + hh * k2q2,
                       v1 + hh * k2v1, v2 + hh * k2v2, tau1, tau2, angle_sum)
        k3q1, k3q2, k3v1, k3v2 = v1 + hh * k2v1, v2 + hh * k2v2, c1, c2
        d1, d2 = accel(J, arm, fmode, eps, q1 + h * k3q1, q2 + h * k3q2,
                       v1 + h * k3v1, v2 + h * k3v2, tau1, tau2, angle_sum)
        k4q1, k4q2, k4v1, k4v2 = v1 + h * k3v1, v2 + h * k3v2, d1, d2
        s = h / 6.0
        x[0] = q1 + s * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        x[1] = q2 + s * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        x[2] = v1 + s * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
        x[3] = v2 + s * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2)


class PaperArmPlant:
    """What the paper arm's plants share: 2 joints, the arm as it is now, payload changes."""
    n = 2
    arm: ArmParams

    @property
    def true_model(self) -> ArmParams:
        """The arm as it is now (with the current payload)."""
        return self.arm

    def set_payload(self, mass: float) -> None:
        """The payload at the tip is now ``mass`` [kg]."""
        self.set_arm(self.arm.replace(mp=float(mass)))

    def set_arm(self, arm: ArmParams) -> None:
        raise NotImplementedError


class NativePlant(PaperArmPlant):
    """The paper's arm integrated by fixed-step RK4 under zero-order-hold torque."""

    def __init__(self, arm: ArmParams, *, dt: float = 2e-3, substeps: int = 20,
                 friction: Literal["tanh", "sign", "none"] = "tanh", friction_eps: float = 1e-3,
                 angle_sum: Literal["identity", "libm"] = "identity"):
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        if friction not in FRICTION_CODES:
            raise ValueError(f"unknown friction model {friction!r}; choose from {sorted(FRICTION_CODES)}")
        if not friction_eps > 0:
            raise ValueError(f"friction_eps must be > 0, got {friction_eps}")
        if angle_sum not in ANGLE_SUM_CODES:
            raise ValueError(f"unknown angle_sum {angle_sum!r}; choose from {sorted(ANGLE_SUM_CODES)}")
        self.angle_sum = ANGLE_SUM_CODES[angle_sum]
        self.dt, self.substeps = float(dt), int(substeps)
        self.fmode, self.eps = FRICTION_CODES[friction], float(friction_eps)
        self.x = np.zeros(4)
        self.t = 0.0
        self._tau = np.zeros(2)
        self.set_arm(arm)

    def set_arm(self, arm: ArmParams) -> None:
        """Change the physical parameters (e.g. the payload) from now on."""
        self.arm = arm
        self.J = arm.base_params()
        self.armature = arm.armature
        self.limit = np.full(2, np.inf) if arm.torque_limit is None else np.asarray(arm.torque_limit, float)

    def reset(self, q0=(0.0, 0.0), dq0=(0.0, 0.0), t0: float = 0.0) -> None:
        """Reset to angles q0 (rad), velocities dq0 (rad/s) at time t0 (s)."""
        self.x[:2] = q0
        self.x[2:] = dq0
        self.t = float(t0)

    @property
    def q(self) -> np.ndarray:
        """A copy of the joint angles (rad)."""
        return self.x[:2].copy()

    @property
    def dq(self) -> np.ndarray:
        """A copy of the joint velocities (rad/s)."""
        return self.x[2:].copy()

    def step(self, tau) -> np.ndarray:
        """Hold ``tau`` (saturated to the torque limit) for one sample; return the applied torque."""
        self._tau[:] = tau
        clip_torque(self._tau, self.limit)
        rk4_advance(self.J, self.armature, self.fmode, self.eps, self.x,
                    self._tau[0], self._tau[1], self.dt / self.substeps, self.substeps, self.angle_sum)
        self.t += self.dt
        return self._tau.copy()


def min_friction_eps(arm: ArmParams, h: float) -> float:
    """Smallest tanh(θ̇/ε) width [rad/s] that fixed-step RK4 with step ``h`` integrates stably.

    Near θ̇ = 0 the smoothed friction is a damper of slope C_c/ε acting on an inertia of at
    least λ_min(M + Ia); RK4 is stable on that mode for h·C_c/(ε·λ_min) below 2.78. The margin
    2.5 keeps clear of the edge.
    """
    return h * max(arm.cc1, arm.cc2) / (2.5 * arm.lambda_min())
