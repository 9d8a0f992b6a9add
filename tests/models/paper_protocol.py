"""The paper's 2-link arm behind the RobotModel protocol, for the conformance test only.

A stand-in built from the public functions of :mod:`pidac.models.paper_arm` (Eq. 4-9): if
that module offers its own protocol class (``PaperArmModel``), :func:`paper_model` returns it.
σ = J1..J9; the payload m_p at the tip enters J1, J2, J3, J8, J9 (∂J/∂m_p below, from Eq. 4).
"""
from __future__ import annotations

import numpy as np

from pidac.blocks.rls import inertia_is_pd, project_inertia
from pidac.models import paper_arm as pa


class PaperArmStandIn:
    n = 2
    param_names = tuple(f"J{i}" for i in range(1, 10))

    def __init__(self, arm: pa.ArmParams):
        self.arm = arm
        self._J = arm.base_params()

    def _s(self, sigma):
        return self._J if sigma is None else np.asarray(sigma, float)

    def params(self):
        return self._J.copy()

    def inertia(self, q, sigma=None):
        return pa.inertia(self._s(sigma), q)

    def bias(self, q, dq, sigma=None):
        return pa.bias(self._s(sigma), q, dq, friction="sign")

    def gravity(self, q, sigma=None):
        return pa.gravity_torque(self._s(sigma), q)

    def regressor(self, q, dq, ddq):
        return pa.regressor(q, dq, ddq)

    def static_regressor(self, q, dq):
        Y = pa.regressor(q, dq, np.zeros(2))
        S = np.zeros_like(Y)
        S[:, [4, 6, 7, 8]] = Y[:, [4, 6, 7, 8]]
        return S

    @property
    def armature(self):
        return self.arm.armature()

    @property
    def friction_index(self):
        return np.array([[3, 4], [5, 6]])

    def payload_direction(self):
        a = self.arm
        g = a.g if a.plane == "vertical" else 0.0
        return np.array([a.l1 ** 2, a.l2 ** 2, 2 * a.l1 * a.l2, 0, 0, 0, 0, a.l1 * g, a.l2 * g])

    def with_payload(self, mass):
        return PaperArmStandIn(self.arm.replace(mp=float(mass)))

    def mass_is_pd(self, sigma, q):
        return bool(inertia_is_pd(np.asarray(sigma, float)))

    def project(self, sigma, P=None):
        s = np.array(sigma, float)
        project_inertia(s, 1e-5, 0.0)
        return s


def paper_model():
    """The paper arm (Table 1, vertical) as a RobotModel."""
    cls = getattr(pa, "PaperArmModel", None)
    return cls(pa.ArmParams.paper()) if cls is not None else PaperArmStandIn(pa.ArmParams.paper())
