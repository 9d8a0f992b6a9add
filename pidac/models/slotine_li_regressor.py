"""The reference-velocity regressor Y(θ, θ̇, θ̇_r, θ̈_r) of the paper's 2-link arm, for Slotine-Li.

Slotine-Li adaptive control needs the dynamics evaluated at a *reference* velocity and
acceleration while the Coriolis matrix keeps the *actual* velocity:

    Y(θ, θ̇, θ̇_r, θ̈_r) σ = M(θ) θ̈_r + C(θ, θ̇) θ̇_r + g(θ) + c_v θ̇_r + c_c sgn(θ̇_r)

(J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators", IJRR 6(3),
1987; Applied Nonlinear Control, 1991, §9.2). This is *not* Y(θ, θ̇, θ̈) of Eq. 9 at θ̈_r:
the Coriolis part C(θ, θ̇) θ̇_r is bilinear in θ̇ and θ̇_r, with C the Christoffel form, so
that Ṁ - 2C is skew-symmetric (the property Slotine-Li's Lyapunov proof uses). For the
paper's arm (Eq. 4-6, σ = J1..J9) with k = ½ J3 sin θ2:

    C(θ, θ̇) = k · [[-θ̇2, -(θ̇1 + θ̇2)],
                    [ θ̇1,  0         ]]          so that C(θ, θ̇) θ̇ is h's Coriolis part (Eq. 4)

Friction is evaluated at θ̇_r (viscous c_v θ̇_r and Coulomb c_c sgn(θ̇_r)): the compensation
is as smooth as θ̇_r = θ̇_d + Λe, and the viscous mismatch c_v(θ̇ - θ̇_r) = c_v s is
dissipative; the Coulomb mismatch c_c(sgn θ̇ - sgn θ̇_r) is a bounded disturbance.

With θ̇_r = θ̇ and θ̈_r = θ̈ it reduces to Eq. 9 exactly (a test). Units: rad, rad/s, rad/s²
in; columns in the units that make Y σ a torque [N m] (σ as in Eq. 4). Rotor inertia is not
among J1..J9; a controller adds diag(Ia) θ̈_r itself.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .paper_arm import sgn

__all__ = ["coriolis_matrix", "slotine_li_regressor", "slotine_li_regressor_into"]


@njit
def slotine_li_regressor_into(q, dq, dq_r, ddq_r, out):
    """Y(θ, θ̇, θ̇_r, θ̈_r) (2, 9) of the module docstring into ``out``; inputs (2,) arrays."""
    c2 = math.cos(q[1])
    s2 = math.sin(q[1])
    c12 = math.cos(q[0] + q[1])
    a1, a2 = ddq_r[0], ddq_r[1]
    r1, r2 = dq_r[0], dq_r[1]
    v1, v2 = dq[0], dq[1]
    out[0, 0] = a1
    out[0, 1] = a1 + a2
    out[0, 2] = c2 * a1 + 0.5 * c2 * a2 - 0.5 * s2 * (v2 * r1 + (v1 + v2) * r2)
    out[0, 3] = r1
    out[0, 4] = sgn(r1)
    out[0, 5] = 0.0
    out[0, 6] = 0.0
    out[0, 7] = math.cos(q[0])
    out[0, 8] = c12
    out[1, 0] = 0.0
    out[1, 1] = a1 + a2
    out[1, 2] = 0.5 * c2 * a1 + 0.5 * s2 * v1 * r1
    out[1, 3] = 0.0
    out[1, 4] = 0.0
    out[1, 5] = r2
    out[1, 6] = sgn(r2)
    out[1, 7] = 0.0
    out[1, 8] = c12


def _vec2(v, name):
    a = np.asarray(v, dtype=float)
    if a.shape != (2,):
        raise ValueError(f"{name} must have shape (2,), got {a.shape}")
    return np.ascontiguousarray(a)


def slotine_li_regressor(q, dq, dq_r, ddq_r) -> np.ndarray:
    """Y(θ, θ̇, θ̇_r, θ̈_r), shape (2, 9): ``Y @ J == M θ̈_r + C(θ, θ̇) θ̇_r + g + c_v θ̇_r + c_c sgn θ̇_r``."""
    out = np.empty((2, 9))
    slotine_li_regressor_into(_vec2(q, "q"), _vec2(dq, "dq"), _vec2(dq_r, "dq_r"),
                              _vec2(ddq_r, "ddq_r"), out)
    return out


def coriolis_matrix(J, q, dq) -> np.ndarray:
    """C(θ, θ̇) (2, 2) of the module docstring (Christoffel form) for base parameters J (9,)."""
    J = np.asarray(J, dtype=float)
    if J.shape != (9,):
        raise ValueError(f"J must have shape (9,), got {J.shape}")
    k = 0.5 * J[2] * math.sin(float(q[1]))
    return k * np.array([[-float(dq[1]), -float(dq[0] + dq[1])], [float(dq[0]), 0.0]])
