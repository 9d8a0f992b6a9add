"""A planar chain of point masses, from Newton's laws: the naive twin of tests/sim/three_link.py.

Nothing here imports pidac. Joint j turns about the z axis at o_j; link i carries a point mass
m_i at its tip, at distance l_i from joint i. Absolute link angles φ_i = q_1 + ... + q_i.
Gravity g acts along -y (in the plane of motion). Friction per joint: c_v q̇ + c_c sign(q̇).

Inverse dynamics by Newton's second law on every mass and the moment balance at every joint:
a_i = Σ_{k ≤ i} l_k (φ̈_k e⊥(φ_k) - φ̇_k² e(φ_k)),  F_i = m_i (a_i + g e_y),
τ_j = Σ_{i ≥ j} (p_i - o_j) × F_i + c_v,j q̇_j + c_c,j sign(q̇_j).
"""
from __future__ import annotations

import math

import numpy as np


def _e(phi):
    return np.array([math.cos(phi), math.sin(phi)])


def _ep(phi):
    return np.array([-math.sin(phi), math.cos(phi)])


def inverse_dynamics(q, dq, ddq, m, l, cv, cc, g=9.81, armature=None, friction="sign"):
    """τ (n,) that produces ddq at (q, dq); armature adds Ia·q̈; friction "sign" | "none" | eps>0 (tanh)."""
    n = len(q)
    phi = np.cumsum(q)
    dphi = np.cumsum(dq)
    ddphi = np.cumsum(ddq)
    pos, acc = [], []
    p = np.zeros(2)
    a = np.zeros(2)
    joints = []
    for i in range(n):
        joints.append(p.copy())
        p = p + l[i] * _e(phi[i])
        a = a + l[i] * (ddphi[i] * _ep(phi[i]) - dphi[i] ** 2 * _e(phi[i]))
        pos.append(p.copy())
        acc.append(a.copy())
    tau = np.zeros(n)
    for j in range(n):
        for i in range(j, n):
            F = m[i] * (acc[i] + np.array([0.0, g]))
            r = pos[i] - joints[j]
            tau[j] += r[0] * F[1] - r[1] * F[0]
        if friction == "sign":
            s = math.copysign(1.0, dq[j]) if dq[j] != 0 else 0.0
        elif friction == "none":
            s = 0.0
        else:
            s = math.tanh(dq[j] / float(friction))
        tau[j] += cv[j] * dq[j] + cc[j] * s
        if armature is not None:
            tau[j] += armature[j] * ddq[j]
    return tau


def forward_dynamics(q, dq, tau, m, l, cv, cc, g=9.81, armature=None, friction=1e-3):
    """q̈ from τ: M from unit accelerations of the inverse dynamics, then a linear solve."""
    n = len(q)
    h = inverse_dynamics(q, dq, np.zeros(n), m, l, cv, cc, g, armature, friction)
    M = np.zeros((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        M[:, k] = inverse_dynamics(q, np.zeros(n), e, m, l, np.zeros(n), np.zeros(n), 0.0, armature, "none")
    return np.linalg.solve(M, tau - h)


class ChainPlant:
    """The chain integrated by fixed-step RK4 under zero-order hold (the plant interface)."""

    def __init__(self, model, *, dt=2e-3, substeps=10, friction_eps=1e-3, newton_euler=False):
        self.model, self.dt, self.substeps, self.eps = model, dt, substeps, friction_eps
        self.newton_euler = newton_euler
        self.n = model.n
        self.x = np.zeros(2 * self.n)
        self.t = 0.0

    @property
    def true_model(self):
        return self.model

    @property
    def q(self):
        return self.x[:self.n].copy()

    @property
    def dq(self):
        return self.x[self.n:].copy()

    def reset(self, q0, dq0, t0=0.0):
        self.x[:self.n], self.x[self.n:], self.t = q0, dq0, t0

    def set_payload(self, mass):
        self.model = self.model.with_payload(mass)

    def _f(self, x, tau):
        m, n = self.model, self.n
        q, dq = x[:n], x[n:]
        if self.newton_euler:
            dd = forward_dynamics(q, dq, tau, m.masses_now, m.lengths, m.cv, m.cc, m.g, m.armature, self.eps)
        else:   # the model's own M and h (checked against Newton-Euler by the tests), tanh friction
            s = m.params()
            h = m.bias(q, dq) - (m.static_regressor(q, dq) - m.static_regressor(q, np.zeros(n)))[:, 3:] @ s[3:]
            h = h + np.array([s[4 + 2 * j] * math.tanh(dq[j] / self.eps) for j in range(n)])
            dd = np.linalg.solve(m.inertia(q) + np.diag(m.armature), tau - h)
        return np.concatenate([dq, dd])

    def step(self, tau):
        tau = np.asarray(tau, dtype=float).copy()
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            x = self.x
            k1 = self._f(x, tau)
            k2 = self._f(x + 0.5 * h * k1, tau)
            k3 = self._f(x + 0.5 * h * k2, tau)
            k4 = self._f(x + h * k3, tau)
            self.x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += self.dt
        return tau
