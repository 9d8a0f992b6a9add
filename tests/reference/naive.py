"""Slow, obviously-correct references, written from the paper and from first principles.

Nothing here imports pidac. Each function is a direct transcription:

* :func:`physical_M`, :func:`physical_h`: the arm from its physical description (point
  masses and link centres of mass, Jacobians, Lagrange), *not* from J1..J9, so it also
  checks the base-parameter formulas under Eq. 4.
* :func:`eq4_M`, :func:`eq4_h`, :func:`eq4_J`: Eq. 4/6 and the J-list, typed in from the paper.
* :func:`rls_eq10_11`: Eq. 10-11 (with an optional forgetting factor) using np.linalg.inv.
* :func:`normal_equations_ls`: the regularized weighted least-squares problem solved by its
  normal equations.
* :func:`esds_euler`: a plain Python loop of Eq. 2-3.
* :func:`pid_naive`, :func:`rk4`, :func:`quantize`: textbook versions.
"""
from __future__ import annotations

import math

import numpy as np

G_DEFAULT = 9.81


# ----------------------------------------------------------------------------- arm, physics

def _e(phi):
    return np.array([math.cos(phi), math.sin(phi)])


def _eperp(phi):
    return np.array([-math.sin(phi), math.cos(phi)])


def _points(p):
    """(mass, a, b) for every point mass at a·e(q1) + b·e(q1+q2)."""
    return [
        (p["m1"], p["lg1"], 0.0),            # link 1 centre of mass
        (p["mj2"], p["l1"], 0.0),            # joint-2 mass at l1
        (p["m2"], p["l1"], p["lg2"]),        # link 2 centre of mass
        (p["mp"], p["l1"], p["l2"]),         # payload at the tip
    ]


def _jac(a, b, q):
    """∂p/∂q (2x2) for p = a·e(q1) + b·e(q1+q2)."""
    q1, q12 = q[0], q[0] + q[1]
    return np.column_stack([a * _eperp(q1) + b * _eperp(q12), b * _eperp(q12)])


def _jdot_qdot(a, b, q, dq):
    """J̇·q̇ = the velocity-dependent part of the acceleration of p."""
    q1, q12 = q[0], q[0] + q[1]
    w1, w12 = dq[0], dq[0] + dq[1]
    return -a * w1 ** 2 * _e(q1) - b * w12 ** 2 * _e(q12)


def physical_M(p: dict, q, armature=(0.0, 0.0)) -> np.ndarray:
    """M(q) = Σ m Jᵀ J + rotational inertias (+ diag armature)."""
    M = np.zeros((2, 2))
    for m, a, b in _points(p):
        Jv = _jac(a, b, q)
        M += m * Jv.T @ Jv
    M += p["ig1"] * np.array([[1.0, 0.0], [0.0, 0.0]])   # ω1 = θ̇1
    M += p["ig2"] * np.array([[1.0, 1.0], [1.0, 1.0]])   # ω2 = θ̇1 + θ̇2
    return M + np.diag(np.asarray(armature, float))


def physical_h(p: dict, q, dq, friction: str = "none", eps: float = 1e-3) -> np.ndarray:
    """Coriolis/centrifugal Σ m Jᵀ J̇q̇ + gravity Σ m g Jᵀ ŷ + friction.

    gravity: g·ŷ in the plane for "vertical" (θ1 from the horizontal), none for "horizontal".
    friction: "none", "sign" (exact) or "tanh" (tanh(v/eps)).
    """
    g = p["g"] if p["plane"] == "vertical" else 0.0
    h = np.zeros(2)
    for m, a, b in _points(p):
        Jv = _jac(a, b, q)
        h += m * Jv.T @ _jdot_qdot(a, b, q, dq)
        h += m * g * Jv.T @ np.array([0.0, 1.0])
    f = {"none": lambda v: 0.0, "sign": lambda v: float(np.sign(v)),
         "tanh": lambda v: math.tanh(v / eps)}[friction]
    h[0] += p["cv1"] * dq[0] + p["cc1"] * f(dq[0])
    h[1] += p["cv2"] * dq[1] + p["cc2"] * f(dq[1])
    return h


def physical_energy(p: dict, q, dq, armature=(0.0, 0.0)) -> float:
    """½ Σ m |v|² + ½ Σ I ω² + ½ Ia θ̇² + Σ m g y."""
    g = p["g"] if p["plane"] == "vertical" else 0.0
    dq = np.asarray(dq, float)
    E = 0.0
    for m, a, b in _points(p):
        v = _jac(a, b, q) @ dq
        pos = a * _e(q[0]) + b * _e(q[0] + q[1])
        E += 0.5 * m * v @ v + m * g * pos[1]
    E += 0.5 * p["ig1"] * dq[0] ** 2 + 0.5 * p["ig2"] * (dq[0] + dq[1]) ** 2
    E += 0.5 * float(np.dot(np.asarray(armature, float), dq ** 2))
    return float(E)


# ----------------------------------------------------------------------------- arm, Eq. 4

def eq4_J(p: dict) -> np.ndarray:
    """J1..J9 exactly as listed under Eq. 4."""
    g = p["g"] if p["plane"] == "vertical" else 0.0
    m1, m2, mj2, mp = p["m1"], p["m2"], p["mj2"], p["mp"]
    l1, l2, lG1, lG2 = p["l1"], p["l2"], p["lg1"], p["lg2"]
    return np.array([
        m1 * lG1 ** 2 + (m2 + mj2 + mp) * l1 ** 2 + p["ig1"],
        m2 * lG2 ** 2 + mp * l2 ** 2 + p["ig2"],
        2 * m2 * l1 * lG2 + 2 * mp * l1 * l2,
        p["cv1"], p["cc1"], p["cv2"], p["cc2"],
        (m1 * lG1 + mj2 * l1 + m2 * l1 + mp * l1) * g,
        (m2 * lG2 + mp * l2) * g,
    ])


def eq4_M(J, q) -> np.ndarray:
    J1, J2, J3 = J[0], J[1], J[2]
    c2 = np.cos(q[1])
    return np.array([[J1 + J2 + J3 * c2, J2 + 0.5 * J3 * c2],
                     [J2 + 0.5 * J3 * c2, J2]])


def eq4_h(J, q, dq) -> np.ndarray:
    """All non-inertial terms of Eq. 4 with the exact sign()."""
    t1, t2 = q
    d1, d2 = dq
    cor = np.array([-0.5 * J[2] * d2 * (2 * d1 + d2) * np.sin(t2), 0.5 * J[2] * d1 ** 2 * np.sin(t2)])
    fr = np.array([J[3] * d1 + J[4] * np.sign(d1), J[5] * d2 + J[6] * np.sign(d2)])
    gr = np.array([J[7] * np.cos(t1) + J[8] * np.cos(t1 + t2), J[8] * np.cos(t1 + t2)])
    return cor + fr + gr


# ----------------------------------------------------------------------------- identification

def rls_eq10_11(sigma, P, Lam, tau, lam: float = 1.0):
    """One step of Eq. 11 then Eq. 10 with np.linalg.inv (λ = 1: the paper's equations).

    P_N = (P - PΛᵀ(λI + ΛPΛᵀ)⁻¹ΛP)/λ;  σ_N = σ - P_N Λᵀ (Λσ - τ).
    """
    m = Lam.shape[0]
    PN = (P - P @ Lam.T @ np.linalg.inv(lam * np.eye(m) + Lam @ P @ Lam.T) @ Lam @ P) / lam
    sN = sigma - PN @ Lam.T @ (Lam @ sigma - tau)   # P_N Λᵀ = K for any λ
    return sN, PN


def normal_equations_ls(Lams, taus, sigma0, P0, lam: float = 1.0) -> np.ndarray:
    """argmin Σ λ^{N-i}‖Λᵢσ-τᵢ‖² + λ^N (σ-σ0)ᵀP0⁻¹(σ-σ0) via its normal equations."""
    N = len(Lams)
    P0inv = np.linalg.inv(P0)
    A = lam ** N * P0inv
    b = lam ** N * P0inv @ sigma0
    for i in range(1, N + 1):
        w = lam ** (N - i)
        A = A + w * Lams[i - 1].T @ Lams[i - 1]
        b = b + w * Lams[i - 1].T @ taus[i - 1]
    return np.linalg.solve(A, b)


# ----------------------------------------------------------------------------- ESDS

def esds_euler(y, ur2, S, phi, dt, substeps=1, x1=0.0, x2=0.0, semi=False):
    """Eq. 2-3 by explicit (or symplectic) Euler, y held over each sample; returns x1, x2 per sample."""
    h = dt / substeps
    X1, X2 = [], []
    for yk in y:
        for _ in range(substeps):
            sigma = S * (x1 - yk) + x2
            sat = sigma / phi if abs(sigma) < phi else math.copysign(1.0, sigma)
            if semi:
                x2 = x2 - h * ur2 * sat
                x1 = x1 + h * x2
            else:
                x1, x2 = x1 + h * x2, x2 - h * ur2 * sat
        X1.append(x1)
        X2.append(x2)
    return np.array(X1), np.array(X2)


def esds_linear_matrices(ur2, S, phi, dt, substeps=1):
    """The 1-substep Euler recursion inside the boundary layer, x ← A x + B y, lifted to a sample."""
    K = ur2 / phi
    h = dt / substeps
    A = np.array([[1.0, h], [-h * K * S, 1.0 - h * K]])
    B = np.array([0.0, h * K * S])
    Ad = np.eye(2)
    Bd = np.zeros(2)
    for _ in range(substeps):
        Ad, Bd = A @ Ad, A @ Bd + B
    return Ad, Bd


# ----------------------------------------------------------------------------- PID, RK4, encoder

def pid_naive(es, des, kp, ki, kd, dt, integral="time"):
    I = 0.0
    out = []
    for e, de in zip(es, des):
        I += e * (dt if integral == "time" else 1.0)
        out.append(kp * e + ki * I + kd * de)
    return np.array(out)


def rk4(f, x, h, n):
    x = np.array(x, float)
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def quantize(q, res, mode="round"):
    q = np.asarray(q, float)
    if res <= 0:
        return q.copy()
    return res * (np.round(q / res) if mode == "round" else np.floor(q / res))


# ----------------------------------------------------------------------------- random arms

def random_physical(rng, plane="vertical", rotor=False) -> dict:
    """A random physically meaningful parameter set (keys as pidac.models.paper_arm.ArmParams fields)."""
    l1, l2 = rng.uniform(0.05, 0.5, 2)
    d = dict(
        m1=rng.uniform(0.01, 2.0), m2=rng.uniform(0.01, 2.0), mj2=rng.uniform(0.0, 2.0),
        mp=rng.uniform(0.0, 1.0), l1=l1, l2=l2, lg1=l1 * rng.uniform(0, 1), lg2=l2 * rng.uniform(0, 1),
        ig1=rng.uniform(1e-5, 1e-2), ig2=rng.uniform(1e-5, 1e-2), cv1=rng.uniform(0, 1e-2),
        cv2=rng.uniform(0, 1e-2), cc1=rng.uniform(0, 0.05), cc2=rng.uniform(0, 0.05),
        g=rng.uniform(1.0, 20.0), plane=plane)
    if rotor:
        d["rotor_inertia"] = tuple(float(v) for v in rng.uniform(0, 1e-3, 2))
    return d
