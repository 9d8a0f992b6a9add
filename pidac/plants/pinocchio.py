"""A URDF arm integrated on Pinocchio's ABA: RK4 sub-steps under zero-order-hold torque.

Over one sample period T the torque τ (saturated to the URDF's effort limits, as an actuator
would) is held; the state (q, q̇) is advanced by ``substeps`` classical RK4 steps of
h = T / substeps with

    q̈ = ABA(q, q̇, τ - c_v q̇ - c_c f(q̇))          (Featherstone 2008, ch. 7)

``pinocchio.aba`` on the physical model (:meth:`UrdfModel.pinocchio_model`: current payload,
rotor inertia in ``model.armature``). The Coulomb term f as the paper arm's native plant
(:mod:`pidac.plants.native`): ``"tanh"`` (default) tanh(q̇/ε), ε = ``friction_eps`` rad/s,
smooth so RK4 keeps its order; ``"sign"`` the exact sign (chatters around q̇ = 0); ``"none"``.
Joint position limits are not enforced (neither does the MuJoCo twin,
:mod:`pidac.plants.mujoco_urdf`): the reference is where limits are checked.

Interface as every plant: ``n``, ``dt``, ``t``, ``q``, ``dq`` (copies), ``reset(q0, dq0, t0)``,
``step(tau) -> applied``, ``set_payload(mass)``, ``true_model``.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .._jit import njit
from ..models.paper_arm import FRICTION_CODES
from ..models.urdf import pinocchio_module

__all__ = ["FRICTIONS", "PinocchioPlant"]

FRICTIONS = ("tanh", "sign", "none")


# The arithmetic between the ABA calls, compiled: one call per RK4 stage instead of about ten
# small NumPy operations (the ABA itself is Pinocchio's, called from Python).

@njit
def _drive(tau, fv, fc, mode, eps, v, out):
    """out = τ - c_v q̇ - c_c f(q̇): the torque given to the ABA (f by ``mode``, as the native plant)."""
    for j in range(tau.shape[0]):
        c = 0.0
        if mode == 1:
            c = math.tanh(v[j] / eps)
        elif mode == 2:
            c = 1.0 if v[j] > 0.0 else (-1.0 if v[j] < 0.0 else 0.0)
        out[j] = tau[j] - fv[j] * v[j] - fc[j] * c


@njit
def _stage(q, v, k_q, a, h, tau, fv, fc, mode, eps, q_out, v_out, f_out):
    """The next RK4 stage state q + h k_q, v + h a, and its ABA torque."""
    for j in range(q.shape[0]):
        q_out[j] = q[j] + h * k_q[j]
        v_out[j] = v[j] + h * a[j]
    _drive(tau, fv, fc, mode, eps, v_out, f_out)


@njit
def _combine(q, v, v2, v3, v4, a1, a2, a3, a4, h6):
    """RK4 update in place: q += h/6 (v + 2v2 + 2v3 + v4), v += h/6 (a1 + 2a2 + 2a3 + a4)."""
    for j in range(q.shape[0]):
        q[j] += h6 * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j])
        v[j] += h6 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])


def check_sampling(dt, substeps, friction, friction_eps, allowed=FRICTIONS) -> None:
    """ValueError (one line) for a bad sample period, sub-step count or friction option."""
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0 [s], got {dt!r}")
    if int(substeps) != substeps or int(substeps) < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    if friction not in allowed:
        raise ValueError(f"unknown friction model {friction!r}; choose from {allowed}")
    if not (math.isfinite(friction_eps) and friction_eps > 0):
        raise ValueError(f"friction_eps must be finite and > 0 [rad/s], got {friction_eps!r}")


class PinocchioPlant:
    """The arm of a :class:`~pidac.models.urdf_model.UrdfModel` (see the module docstring)."""

    def __init__(self, model, *, dt: float = 2e-3, substeps: int = 20,
                 friction: Literal["tanh", "sign", "none"] = "tanh", friction_eps: float = 1e-3,
                 torque_limit: bool = True):
        check_sampling(dt, substeps, friction, friction_eps)
        self._pin = pinocchio_module()
        self.n = model.n
        self.dt, self.substeps = float(dt), int(substeps)
        self.friction, self.eps = friction, float(friction_eps)
        self._use_limit = bool(torque_limit)
        self.t = 0.0
        self._q = np.zeros(self.n)
        self._v = np.zeros(self.n)
        z = np.zeros((10, self.n))                 # stage states and ABA torques
        self._buf = ((z[0], z[1], z[2]), (z[3], z[4], z[5]), (z[6], z[7], z[8], z[9]))
        self._set_model(model)

    def _set_model(self, model) -> None:
        self.true_model = model
        self._pm = model.pinocchio_model()
        self._pd = self._pm.createData()
        self._fv = np.array(self._pm.damping, float)
        self._fc = np.array(self._pm.friction, float)
        self._coulomb = self.friction != "none" and bool(np.any(self._fc != 0.0))
        self.limit = model.effort_limit if self._use_limit else np.full(self.n, np.inf)

    def set_payload(self, mass: float) -> None:
        """The payload at the model's ``payload_frame`` is now ``mass`` [kg] (from now on)."""
        self._set_model(self.true_model.with_payload(mass))

    def reset(self, q0, dq0=None, t0: float = 0.0) -> None:
        """State (q0, dq0) [rad, rad/s] at time t0 [s]; dq0 defaults to rest."""
        self._q[:] = q0
        self._v[:] = 0.0 if dq0 is None else dq0
        self.t = float(t0)

    @property
    def q(self) -> np.ndarray:
        """A copy of the joint angles (rad)."""
        return self._q.copy()

    @property
    def dq(self) -> np.ndarray:
        """A copy of the joint velocities (rad/s)."""
        return self._v.copy()

    def _acc(self, q, v, tau):
        """q̈ = ABA(q, q̇, τ - friction(q̇)) (plain NumPy; the reference of :meth:`step`'s kernels)."""
        f = tau - self._fv * v
        if self._coulomb:
            f = f - self._fc * (np.tanh(v / self.eps) if self.friction == "tanh" else np.sign(v))
        return self._pin.aba(self._pm, self._pd, q, v, f)

    def step(self, tau) -> np.ndarray:
        """Hold ``tau`` (saturated to the effort limits) for one sample; return the applied torque."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,):
            raise ValueError(f"tau must have shape ({self.n},), got {tau.shape}")
        tau = np.clip(tau, -self.limit, self.limit)
        h = self.dt / self.substeps
        hh, h6 = 0.5 * h, h / 6.0
        aba, pm, pd = self._pin.aba, self._pm, self._pd
        fv, fc, eps = self._fv, self._fc, self.eps
        mode = FRICTION_CODES[self.friction] if self._coulomb else 0
        q, v = self._q, self._v
        (q2, q3, q4), (v2, v3, v4), (f1, f2, f3, f4) = self._buf
        for _ in range(self.substeps):
            _drive(tau, fv, fc, mode, eps, v, f1)
            a1 = aba(pm, pd, q, v, f1)
            _stage(q, v, v, a1, hh, tau, fv, fc, mode, eps, q2, v2, f2)
            a2 = aba(pm, pd, q2, v2, f2)
            _stage(q, v, v2, a2, hh, tau, fv, fc, mode, eps, q3, v3, f3)
            a3 = aba(pm, pd, q3, v3, f3)
            _stage(q, v, v3, a3, h, tau, fv, fc, mode, eps, q4, v4, f4)
            a4 = aba(pm, pd, q4, v4, f4)
            _combine(q, v, v2, v3, v4, a1, a2, a3, a4, h6)
        self.t += self.dt
        return tau
