"""Naive twins of the baseline laws (pidac.control.laws) and an independent Slotine-Li torque.

Nothing here imports pidac: plain Python/NumPy transcriptions of the equations in the
laws' docstrings (and of their sources), with NumPy's matrix algebra where the kernels loop.

* :class:`CTCNaive`: Drake's vd_command = kp e + kd ė + ki ∫e + vd_d, τ = M v + h.
* :class:`PDGravityNaive`: τ = Kp e + Kd ė + g (Takegaki and Arimoto).
* :class:`TDCNaive`: τ(k) = τ(k-1) - M̄ θ̈(k-1) + M̄(θ̈_d + Kd ė + Kp e) (Hsia).
* :class:`INDINaive`: Paparazzi's INDI: filtered actuator + increment, the same filter on the
  acceleration, LMS on the effectiveness (every entry, or per-actuator scales) with bounds;
  the filter is run by scipy.signal.lfilter with its own state, the solve by np.linalg.solve.
* :class:`SlotineLiNaive`: Slotine-Li's law and projected update.
* :func:`slotine_li_torque`: M(θ)θ̈_r + C(θ, θ̇)θ̇_r + g(θ) + c_v θ̇_r + c_c sgn θ̇_r from the
  physical arm of reference.naive, C from the Christoffel symbols of M by central differences.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from reference.naive import physical_h, physical_M


def _errors(ref, qm, dq):
    ref = np.asarray(ref, float)
    return ref[0] - qm, ref[1] - dq


class CTCNaive:
    def __init__(self, kp, kd, ki, dt):
        self.kp, self.kd, self.ki, self.dt = map(np.asarray, (kp, kd, ki, dt))
        self.I = None

    def step(self, ref, qm, dq, M, h):
        e, de = _errors(ref, qm, dq)
        self.I = (np.zeros_like(e) if self.I is None else self.I) + self.dt * e
        v = ref[2] + self.kd * de + self.kp * e + self.ki * self.I
        return np.asarray(M) @ v + h


class PDGravityNaive:
    def __init__(self, kp, kd):
        self.kp, self.kd = np.asarray(kp), np.asarray(kd)

    def step(self, ref, qm, dq, g):
        e, de = _errors(ref, qm, dq)
        return self.kp * e + self.kd * de + g


class TDCNaive:
    def __init__(self, kp, kd, Mbar, delay=0):
        self.kp, self.kd, self.Mbar, self.delay = np.asarray(kp), np.asarray(kd), np.asarray(Mbar), delay
        self.a_prev = None

    def step(self, ref, qm, dq, ddq, tau_prev):
        e, de = _errors(ref, qm, dq)
        prev = np.zeros_like(e) if self.a_prev is None else self.a_prev
        a = ddq if self.delay == 0 else prev
        self.a_prev = np.array(ddq, float)
        return tau_prev + self.Mbar @ (ref[2] + self.kd * de + self.kp * e - a)


class INDINaive:
    def __init__(self, G0, kp, kd, dt, cutoff_hz, mu, eps, factor, adaptive=True, estimate="elements"):
        self.G0 = np.array(G0, float)
        self.G = self.G0.copy()
        self.kappa = np.ones(len(self.G0))
        self.kp, self.kd, self.dt = np.asarray(kp), np.asarray(kd), dt
        self.b, self.a = signal.butter(2, cutoff_hz, btype="low", fs=1.0 / dt)
        n = len(self.G0)
        self.zt = [np.zeros(2) for _ in range(n)]
        self.za = [np.zeros(2) for _ in range(n)]
        self.mu, self.eps, self.adaptive, self.estimate = mu, eps, adaptive, estimate
        self.lo = np.where(self.G0 > 0, self.G0 / factor, self.G0 * factor)
        self.hi = np.where(self.G0 > 0, self.G0 * factor, self.G0 / factor)
        self.factor = factor
        self.tf = self.af = None
        self.flags = 0

    def _filter(self, zs, u):
        out = np.empty(len(u))
        for j, x in enumerate(u):
            y, zs[j] = signal.lfilter(self.b, self.a, [x], zi=zs[j])
            out[j] = y[0]
        return out

    def step(self, ref, qm, dq, ddq, tau_prev):
        self.flags = 0
        e, de = _errors(ref, qm, dq)
        tf = self._filter(self.zt, np.asarray(tau_prev, float))
        af = self._filter(self.za, np.asarray(ddq, float))
        if self.adaptive and self.tf is not None:
            du = (tf - self.tf) / self.dt
            dx = (af - self.af) / self.dt
            if self.estimate == "elements":
                err = self.G @ du - dx
                G = self.G - self.mu * np.outer(err, du) / (self.eps + du @ du)
                ok = np.all(np.isfinite(G))
                self.G = np.clip(G, self.lo, self.hi)
            else:
                phi = self.G0 * du[None, :]
                err = phi @ self.kappa - dx
                k = self.kappa - self.mu * (phi.T @ err) / (self.eps * np.sum(self.G0 ** 2) + np.sum(phi ** 2))
                ok = np.all(np.isfinite(k))
                self.kappa = np.clip(k, 1.0 / self.factor, self.factor)
                self.G = self.G0 * self.kappa[None, :]
            if not ok:
                self.flags = 1
                self.G, self.kappa = self.G0.copy(), np.ones(len(self.G0))
        self.tf, self.af = tf, af
        v = ref[2] + self.kd * de + self.kp * e - af
        return tf + np.linalg.solve(self.G, v)


class SlotineLiNaive:
    def __init__(self, sigma0, gamma, lo, hi, kd, lam, armature, dt):
        self.sigma = np.array(sigma0, float)
        self.gamma, self.lo, self.hi = map(np.asarray, (gamma, lo, hi))
        self.kd, self.lam, self.ia, self.dt = np.asarray(kd), np.asarray(lam), np.asarray(armature), dt

    def reference(self, ref, qm, dq):
        e, de = _errors(ref, qm, dq)
        self.dq_r = ref[1] + self.lam * e
        self.ddq_r = ref[2] + self.lam * de
        self.s = de + self.lam * e
        return self.dq_r, self.ddq_r

    def step(self, Y):
        Y = np.asarray(Y)
        tau = Y @ self.sigma + self.ia * self.ddq_r + self.kd * self.s
        raw = self.sigma + self.dt * self.gamma * (Y.T @ self.s)
        self.projected = bool(np.any((raw < self.lo) | (raw > self.hi)))
        self.sigma = np.clip(raw, self.lo, self.hi)
        return tau


# ----------------------------------------------------------------------------- Slotine-Li truth

def christoffel_C(p: dict, q, dq, h: float = 1e-6) -> np.ndarray:
    """C_kj = Σ_i ½(∂M_kj/∂q_i + ∂M_ki/∂q_j - ∂M_ij/∂q_k) q̇_i, ∂M by central differences of
    the physical M."""
    q = np.asarray(q, float)
    n = len(q)
    dM = []
    for i in range(n):
        d = np.zeros(n)
        d[i] = h
        dM.append((physical_M(p, q + d) - physical_M(p, q - d)) / (2 * h))
    C = np.zeros((n, n))
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n))
    return C


def mdot(p: dict, q, dq, h: float = 1e-6) -> np.ndarray:
    """Ṁ = Σ_i ∂M/∂q_i q̇_i by central differences."""
    q = np.asarray(q, float)
    out = np.zeros((len(q), len(q)))
    for i in range(len(q)):
        d = np.zeros(len(q))
        d[i] = h
        out += (physical_M(p, q + d) - physical_M(p, q - d)) / (2 * h) * dq[i]
    return out


def slotine_li_torque(p: dict, q, dq, dq_r, ddq_r) -> np.ndarray:
    """M θ̈_r + C(θ, θ̇) θ̇_r + g + c_v θ̇_r + c_c sgn θ̇_r of the physical arm."""
    g = physical_h(p, q, np.zeros(2), friction="none")
    fr = np.array([p["cv1"] * dq_r[0] + p["cc1"] * np.sign(dq_r[0]),
                   p["cv2"] * dq_r[1] + p["cc2"] * np.sign(dq_r[1])])
    return physical_M(p, q) @ ddq_r + christoffel_C(p, q, dq) @ dq_r + g + fr
