"""The 2-link manipulator of the paper (Eq. 4-6, Table 1) and its regressor (Eq. 9).

Model:  M(θ) θ̈ + h(θ, θ̇) = τ   (Eq. 5), written in the base parameters J1..J9 (under Eq. 4)

    M = [[J1 + J2 + J3 cos θ2,  J2 + ½ J3 cos θ2],
         [J2 + ½ J3 cos θ2,     J2             ]]                         (Eq. 6)
    h = [-½ J3 θ̇2 (2θ̇1 + θ̇2) sin θ2 + J4 θ̇1 + J5 sgn(θ̇1) + J8 cos θ1 + J9 cos(θ1+θ2),
          ½ J3 θ̇1² sin θ2          + J6 θ̇2 + J7 sgn(θ̇2) + J9 cos(θ1+θ2)]

θ1 is measured from the horizontal, θ2 relative to link 1. The joint-2 mass m_j2 is a point
mass at l1, the payload m_p a point mass at the tip of link 2.

Rotor (armature) inertia reflected through the gearbox adds diag(Ia1, Ia2) to M in the plant;
it is not part of J1..J9 (the paper's model does not have it), so a controller using the
paper's model does not know it.

Coulomb friction sgn(θ̇) is discontinuous. The plant offers three treatments (``friction``):
``"tanh"`` (default): J5·tanh(θ̇/ε), ε = ``friction_eps`` = 1e-3 rad/s, smooth so fixed-step
RK4 keeps its order; ``"sign"``: the exact discontinuous sign (chatters around θ̇ = 0);
``"none"``. The regressor and :func:`bias` use the exact sign, as the paper does.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._jit import njit

__all__ = [
    "ArmParams", "inertia", "bias", "regressor", "forward_dynamics", "energy",
    "FRICTION_CODES", "gravity_torque",
]

FRICTION_CODES = {"none": 0, "tanh": 1, "sign": 2}

_F = dict(allow_inf_nan=False)


class ArmParams(BaseModel):
    """Physical parameters of the arm (Table 1), SI units, frozen.

    ``plane="horizontal"`` puts gravity normal to the plane of motion, so J8 = J9 = 0;
    ``"vertical"`` puts it in the plane (g = 9.81 m/s², Fig. 3).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    m1: float = Field(0.112, ge=0, description="mass of link 1 [kg] (Table 1)")
    m2: float = Field(0.150, ge=0, description="mass of link 2 [kg] (Table 1)")
    mj2: float = Field(0.410, ge=0, description="mass of joint 2, point mass at l1 [kg] (Table 1)")
    mp: float = Field(0.100, ge=0, description="payload, point mass at the tip of link 2 [kg] (Table 1)")
    l1: float = Field(0.14, gt=0, description="length of link 1 [m] (Table 1)")
    l2: float = Field(0.150, gt=0, description="length of link 2 [m] (Table 1)")
    lg1: float = Field(0.0625, ge=0, description="joint 1 to centre of mass of link 1 [m] (Table 1)")
    lg2: float = Field(0.0750, ge=0, description="joint 2 to centre of mass of link 2 [m] (Table 1)")
    ig1: float = Field(5.56e-4, gt=0, description="inertia of link 1 about its centre of mass [kg m²] (Table 1)")
    ig2: float = Field(2.81e-4, gt=0, description="inertia of link 2 about its centre of mass [kg m²] (Table 1)")
    cv1: float = Field(1.22e-4, ge=0, description="viscous friction, joint 1 [N m s/rad] (Table 1)")
    cv2: float = Field(1.22e-4, ge=0, description="viscous friction, joint 2 [N m s/rad] (Table 1)")
    cc1: float = Field(1.20e-2, ge=0, description="Coulomb friction, joint 1 [N m] (Table 1 'C_e1')")
    cc2: float = Field(1.20e-2, ge=0, description="Coulomb friction, joint 2 [N m] (Table 1 'C_e2')")
    g: float = Field(9.81, ge=0, description="gravitational acceleration [m/s²]")
    plane: Literal["vertical", "horizontal"] = Field(
        "vertical", description="vertical: gravity in the plane of motion; horizontal: normal to it")
    rotor_inertia: tuple[float, float] = Field(
        (0.0, 0.0), description="rotor (armature) inertia reflected to each joint [kg m²]; not in the paper")
    torque_limit: tuple[float, float] | None = Field(
        None, description="actuator torque limit per joint [N m]; None = unlimited (the paper)")

    @model_validator(mode="after")
    def _physical(self):
        if self.lg1 > self.l1:
            raise ValueError(f"lg1 = {self.lg1} m lies outside link 1 (l1 = {self.l1} m)")
        if self.lg2 > self.l2:
            raise ValueError(f"lg2 = {self.lg2} m lies outside link 2 (l2 = {self.l2} m)")
        if any((not math.isfinite(r)) or r < 0 for r in self.rotor_inertia):
            raise ValueError(f"rotor_inertia must be finite and >= 0, got {self.rotor_inertia}")
        if self.torque_limit is not None and any(
                (not math.isfinite(t)) or t <= 0 for t in self.torque_limit):
            raise ValueError(f"torque_limit must be finite and > 0, got {self.torque_limit}")
        return self

    @classmethod
    def paper(cls, plane: Literal["vertical", "horizontal"] = "vertical", **changes) -> "ArmParams":
        """Table 1 with m_p = 0.100 kg and g = 9.81 m/s² (``changes`` override any field)."""
        return cls(plane=plane, **changes)

    def replace(self, **changes) -> "ArmParams":
        """A validated copy with some fields changed (e.g. ``replace(mp=0.25)``)."""
        return type(self).model_validate({**self.model_dump(), **changes})

    def base_params(self) -> np.ndarray:
        """J1..J9 of Eq. 4 as a float array of shape (9,)."""
        m1, m2, mj2, mp = self.m1, self.m2, self.mj2, self.mp
        l1, l2, lg1, lg2 = self.l1, self.l2, self.lg1, self.lg2
        g = self.g if self.plane == "vertical" else 0.0
        return np.array([
            m1 * lg1**2 + (m2 + mj2 + mp) * l1**2 + self.ig1,      # J1
            m2 * lg2**2 + mp * l2**2 + self.ig2,                  # J2
            2 * m2 * l1 * lg2 + 2 * mp * l1 * l2,                 # J3
            self.cv1, self.cc1, self.cv2, self.cc2,               # J4..J7
            (m1 * lg1 + mj2 * l1 + m2 * l1 + mp * l1) * g,        # J8
            (m2 * lg2 + mp * l2) * g,                             # J9
        ])

    def armature(self) -> np.ndarray:
        return np.asarray(self.rotor_inertia, dtype=float)

    def lambda_min(self) -> float:
        """Smallest eigenvalue of M(θ) + diag(Ia) over θ2 [kg m²] (closed form per θ2, 1° grid)."""
        J = self.base_params()
        Ia = self.armature()
        c2 = np.cos(np.linspace(0.0, np.pi, 181))     # M depends on θ2 through cos θ2 only
        a, b, d = J[0] + J[1] + J[2] * c2 + Ia[0], J[1] + 0.5 * J[2] * c2, J[1] + Ia[1]
        return float(np.min(0.5 * (a + d) - np.sqrt(0.25 * (a - d) ** 2 + b * b)))


# ----------------------------------------------------------------------------- kernels
# Scalar kernels: plain floats in, results written into caller-owned arrays (no allocation).

@njit
def inertia_into(J, q2, out):
    """M(θ) of Eq. 6 written into ``out`` (2, 2)."""
    c2 = math.cos(q2)
    out[0, 0] = J[0] + J[1] + J[2] * c2
    out[0, 1] = J[1] + 0.5 * J[2] * c2
    out[1, 0] = out[0, 1]
    out[1, 1] = J[1]


# tanh(z) rounds to exactly ±1.0 in double for |z| > 55·ln2/2 ≈ 19.06 (1 - tanh z < 2⁻⁵⁴), and
# glibc's tanh returns exactly ±1.0 by construction for |z| >= 22: past that bound the libm call
# is skipped, with bit-identical results (the benchmark ``pidac.bench.bench_loop`` re-checks it).
# accel and _fric are inlined into their callers (rk4_advance): the call and its array
# reference counting cost more than the arithmetic.
_TANH_ONE = 22.0


@njit(inline="always")
def sgn(v):
    """sign(v) as a float (0 at 0); also safe for NumPy scalars in plain Python."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(inline="always")
def _fric(v, mode, eps):
    if mode == 1:
        z = v / eps
        if z >= _TANH_ONE:
            return 1.0
        if z <= -_TANH_ONE:
            return -1.0
        return math.tanh(z)
    if mode == 2:
        return sgn(v)
    return 0.0


@njit
def bias_into(J, q1, q2, dq1, dq2, fmode, eps, out):
    """h(θ, θ̇) of Eq. 4/5 into ``out`` (2,); friction sign by ``fmode`` (0 none, 1 tanh, 2 sign)."""
    s2 = math.sin(q2)
    c12 = math.cos(q1 + q2)
    out[0] = (-0.5 * J[2] * dq2 * (2.0 * dq1 + dq2) * s2 + J[3] * dq1
              + J[4] * _fric(dq1, fmode, eps) + J[7] * math.cos(q1) + J[8] * c12)
    out[1] = (0.5 * J[2] * dq1 * dq1 * s2 + J[5] * dq2
              + J[6] * _fric(dq2, fmode, eps) + J[8] * c12)


@njit
def regressor_into(q1, q2, dq1, dq2, ddq1, ddq2, out):
    """Λ(θ, θ̇, θ̈) of Eq. 9 into ``out`` (2, 9), so that Λ·[J1..J9] = M θ̈ + h (Eq. 7-8)."""
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    c12 = math.cos(q1 + q2)
    out[0, 0] = ddq1
    out[0, 1] = ddq1 + ddq2
    out[0, 2] = c2 * ddq1 + 0.5 * c2 * ddq2 - 0.5 * dq2 * (2.0 * dq1 + dq2) * s2
    out[0, 3] = dq1
    out[0, 4] = sgn(dq1)
    out[0, 5] = 0.0
    out[0, 6] = 0.0
    out[0, 7] = math.cos(q1)
    out[0, 8] = c12
    out[1, 0] = 0.0
    out[1, 1] = ddq1 + ddq2
    out[1, 2] = 0.5 * c2 * ddq1 + 0.5 * dq1 * dq1 * s2
    out[1, 3] = 0.0
    out[1, 4] = 0.0
    out[1, 5] = dq2
    out[1, 6] = sgn(dq2)
    out[1, 7] = 0.0
    out[1, 8] = c12


@njit(inline="always")
def accel(J, arm, fmode, eps, q1, q2, dq1, dq2, tau1, tau2):
    """Forward dynamics θ̈ = (M + diag(Ia))⁻¹ (τ - h): returns (θ̈1, θ̈2)."""
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    c12 = math.cos(q1 + q2)
    m11 = J[0] + J[1] + J[2] * c2 + arm[0]
    m12 = J[1] + 0.5 * J[2] * c2
    m22 = J[1] + arm[1]
    h1 = (-0.5 * J[2] * dq2 * (2.0 * dq1 + dq2) * s2 + J[3] * dq1
          + J[4] * _fric(dq1, fmode, eps) + J[7] * math.cos(q1) + J[8] * c12)
    h2 = (0.5 * J[2] * dq1 * dq1 * s2 + J[5] * dq2
          + J[6] * _fric(dq2, fmode, eps) + J[8] * c12)
    r1 = tau1 - h1
    r2 = tau2 - h2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


# ----------------------------------------------------------------------------- public API

def _J(J) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.shape != (9,):
        raise ValueError(f"J must have shape (9,), got {J.shape}")
    return J


def inertia(J, q) -> np.ndarray:
    """Inertia matrix M(θ) of Eq. 6, shape (2, 2)."""
    out = np.empty((2, 2))
    inertia_into(_J(J), float(q[1]), out)
    return out


def bias(J, q, dq, friction: str = "sign", eps: float = 1e-3) -> np.ndarray:
    """h(θ, θ̇) of Eq. 5: Coriolis/centrifugal + friction + gravity, shape (2,)."""
    out = np.empty(2)
    bias_into(_J(J), float(q[0]), float(q[1]), float(dq[0]), float(dq[1]),
              FRICTION_CODES[friction], float(eps), out)
    return out


def regressor(q, dq, ddq) -> np.ndarray:
    """Λ of Eq. 9, shape (2, 9): ``regressor(q, dq, ddq) @ J == inertia(J, q) @ ddq + bias(J, q, dq)``."""
    out = np.empty((2, 9))
    regressor_into(float(q[0]), float(q[1]), float(dq[0]), float(dq[1]),
                   float(ddq[0]), float(ddq[1]), out)
    return out


def gravity_torque(J, q) -> np.ndarray:
    """The gravity part of h: [J8 cos θ1 + J9 cos(θ1+θ2), J9 cos(θ1+θ2)]."""
    J = _J(J)
    c12 = math.cos(q[0] + q[1])
    return np.array([J[7] * math.cos(q[0]) + J[8] * c12, J[8] * c12])


def forward_dynamics(J, q, dq, tau, armature=(0.0, 0.0), friction: str = "tanh",
                     eps: float = 1e-3) -> np.ndarray:
    """θ̈ from θ, θ̇, τ with rotor inertia ``armature`` and the chosen friction treatment."""
    a = accel(_J(J), np.asarray(armature, dtype=float), FRICTION_CODES[friction], float(eps),
              float(q[0]), float(q[1]), float(dq[0]), float(dq[1]), float(tau[0]), float(tau[1]))
    return np.array(a)


def energy(J, q, dq, armature=(0.0, 0.0)) -> float:
    """Kinetic + potential energy ½θ̇ᵀ(M + diag Ia)θ̇ + J8 sin θ1 + J9 sin(θ1+θ2) [J]."""
    J = _J(J)
    M = inertia(J, q) + np.diag(np.asarray(armature, dtype=float))
    dq = np.asarray(dq, dtype=float)
    return float(0.5 * dq @ M @ dq + J[7] * math.sin(q[0]) + J[8] * math.sin(q[0] + q[1]))
