"""A 3-joint planar chain of point masses implementing pidac's robot-model interface.

Written for the tests, by the Jacobian-transpose form (not pidac's code, not the Newton-Euler
twin in tests/reference/chain_naive.py it is checked against). σ = [m_1, m_2, m_3, c_v1, c_c1,
c_v2, c_c2, c_v3, c_c3]; column m_i of Y is J_iᵀ (J_i q̈ + J̇_i q̇ + g e_y), linear in m_i.
The payload is a point mass at the tip of link 3 (it adds to m_3).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ThreeLink:
    masses: tuple = (0.6, 0.4, 0.25)
    lengths: tuple = (0.25, 0.2, 0.15)
    cv: tuple = (2e-3, 2e-3, 2e-3)
    cc: tuple = (5e-3, 5e-3, 5e-3)
    g: float = 9.81
    rotor_inertia: tuple = (2e-3, 1e-3, 5e-4)
    payload: float = 0.0

    n = 3
    param_names = ("m1", "m2", "m3", "cv1", "cc1", "cv2", "cc2", "cv3", "cc3")

    @property
    def masses_now(self):
        """The point masses with the payload at the tip."""
        return (self.masses[0], self.masses[1], self.masses[2] + self.payload)

    @property
    def armature(self):
        return np.asarray(self.rotor_inertia, float)

    @property
    def friction_index(self):
        return np.array([[3, 4], [5, 6], [7, 8]])

    def params(self):
        m = np.array(self.masses, float)
        m[2] += self.payload
        return np.concatenate([m, np.ravel(np.column_stack([self.cv, self.cc]))])

    def _jac(self, q, dq):
        phi, dphi = np.cumsum(q), np.cumsum(dq)
        J = np.zeros((3, 2, 3))          # J[i]: (2, n) of mass i
        Jd = np.zeros((3, 2))            # J̇_i q̇
        for i in range(3):
            for k in range(i + 1):
                col = self.lengths[k] * np.array([-math.sin(phi[k]), math.cos(phi[k])])
                J[i, :, :k + 1] += col[:, None]
                Jd[i] -= self.lengths[k] * dphi[k] ** 2 * np.array([math.cos(phi[k]), math.sin(phi[k])])
        return J, Jd

    def regressor(self, q, dq, ddq):
        q, dq, ddq = (np.asarray(v, float) for v in (q, dq, ddq))
        J, Jd = self._jac(q, dq)
        Y = np.zeros((3, 9))
        for i in range(3):
            Y[:, i] = J[i].T @ (J[i] @ ddq + Jd[i] + np.array([0.0, self.g]))
        for j in range(3):
            Y[j, 3 + 2 * j] = dq[j]
            Y[j, 4 + 2 * j] = np.sign(dq[j])
        return Y

    def static_regressor(self, q, dq):
        J, _ = self._jac(np.asarray(q, float), np.zeros(3))
        Y = np.zeros((3, 9))
        for i in range(3):
            Y[:, i] = J[i].T @ np.array([0.0, self.g])
        for j in range(3):
            Y[j, 4 + 2 * j] = np.sign(dq[j])
        return Y

    def _s(self, sigma):
        return self.params() if sigma is None else np.asarray(sigma, float)

    def inertia(self, q, sigma=None):
        s = self._s(sigma)
        J, _ = self._jac(np.asarray(q, float), np.zeros(3))
        return sum(s[i] * J[i].T @ J[i] for i in range(3))

    def bias(self, q, dq, sigma=None):
        return self.regressor(q, dq, np.zeros(3)) @ self._s(sigma)

    def gravity(self, q, sigma=None):
        s = self._s(sigma).copy()
        s[3:] = 0.0
        return self.static_regressor(q, np.zeros(3)) @ s

    def payload_direction(self):
        d = np.zeros(9)
        d[2] = 1.0
        return d

    def with_payload(self, mass):
        return dataclasses.replace(self, payload=float(mass))

    def mass_is_pd(self, sigma, q):
        try:
            np.linalg.cholesky(self.inertia(q, sigma))
        except np.linalg.LinAlgError:
            return False
        return True

    def project(self, sigma, P=None, *, jmin=1e-5, margin=0.05):
        s = np.array(sigma, float)
        s[:3] = np.maximum(s[:3], 1e-3)
        return s
