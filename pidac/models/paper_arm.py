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
paper's model does not know it (:attr:`ArmParams.armature`).

Coulomb friction sgn(θ̇) is discontinuous. The plant offers three treatments (``friction``):
``"tanh"`` (default): J5·tanh(θ̇/ε), ε = ``friction_eps`` = 1e-3 rad/s, smooth so fixed-step
RK4 keeps its order; ``"sign"``: the exact discontinuous sign (chatters around θ̇ = 0);
``"none"``. The regressor and :func:`bias` use the exact sign, as the paper does.

:class:`ArmParams` is the frozen description of the arm and implements the robot-model
interface (:class:`pidac.models.protocol.RobotModel`) with σ = J1..J9; the compiled kernels
below are what the closed loop calls.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .trig import sincos
from ..params import check, param

__all__ = [
    "ArmParams", "inertia", "bias", "regressor", "forward_dynamics", "energy",
    "FRICTION_CODES", "ANGLE_SUM_CODES", "gravity_torque", "PARAM_NAMES",
]

FRICTION_CODES = {"none": 0, "tanh": 1, "sign": 2}
#: how :func:`accel` gets cos(θ1 + θ2): ``identity`` = c1·c2 − s1·s2 from one sin/cos of θ1 and
#: of θ2 (which the compiler pairs into one ``sincos`` call each: 2 libm calls per
#: derivative), ``libm`` = its own cos call, as pidac 0.2 did (3 calls, the old logs bit for bit)
ANGLE_SUM_CODES = {"identity": 0, "libm": 1}
PARAM_NAMES = ("J1", "J2", "J3", "J4", "J5", "J6", "J7", "J8", "J9")
_T1 = "Table 1"


@dataclass(frozen=True)
class ArmParams:
    """Physical parameters of the arm (Table 1), SI units, frozen and validated.

    ``plane="horizontal"`` puts gravity normal to the plane of motion, so J8 = J9 = 0;
    ``"vertical"`` puts it in the plane (g = 9.81 m/s², Fig. 3).
    """

    m1: float = param(0.112, doc="mass of link 1", unit="kg", ge=0, le=1e3, source=_T1)
    m2: float = param(0.150, doc="mass of link 2", unit="kg", ge=0, le=1e3, source=_T1)
    mj2: float = param(0.410, doc="mass of joint 2, point mass at l1", unit="kg", ge=0, le=1e3, source=_T1)
    mp: float = param(0.100, doc="payload, point mass at the tip of link 2", unit="kg", ge=0, le=1e3,
                      source=_T1)
    l1: float = param(0.14, doc="length of link 1", unit="m", gt=0, le=10.0, source=_T1)
    l2: float = param(0.150, doc="length of link 2", unit="m", gt=0, le=10.0, source=_T1)
    lg1: float = param(0.0625, doc="joint 1 to centre of mass of link 1", unit="m", ge=0, le=10.0, source=_T1)
    lg2: float = param(0.0750, doc="joint 2 to centre of mass of link 2", unit="m", ge=0, le=10.0, source=_T1)
    ig1: float = param(5.56e-4, doc="inertia of link 1 about its centre of mass", unit="kg m²", gt=0,
                       le=1e3, source=_T1)
    ig2: float = param(2.81e-4, doc="inertia of link 2 about its centre of mass", unit="kg m²", gt=0,
                       le=1e3, source=_T1)
    cv1: float = param(1.22e-4, doc="viscous friction, joint 1", unit="N m s/rad", ge=0, le=1e3, source=_T1)
    cv2: float = param(1.22e-4, doc="viscous friction, joint 2", unit="N m s/rad", ge=0, le=1e3, source=_T1)
    cc1: float = param(1.20e-2, doc="Coulomb friction, joint 1", unit="N m", ge=0, le=1e3,
                       source="Table 1 'C_e1'")
    cc2: float = param(1.20e-2, doc="Coulomb friction, joint 2", unit="N m", ge=0, le=1e3,
                       source="Table 1 'C_e2'")
    g: float = param(9.81, doc="gravitational acceleration", unit="m/s²", ge=0, le=100.0)
    plane: str = param("vertical", doc="vertical: gravity in the plane of motion; horizontal: normal to it",
                       choices=("vertical", "horizontal"), source="Fig. 3")
    rotor_inertia: tuple[float, ...] = param((0.0, 0.0), doc="rotor (armature) inertia reflected to each "
                                             "joint; not in the paper", unit="kg m²", ge=0, le=1e3)
    torque_limit: tuple[float, ...] | None = param(None, doc="actuator torque limit per joint; None = "
                                                   "unlimited (the paper)", unit="N m", gt=0)

    n = 2                       # joints (a class constant, not a parameter)
    param_names = PARAM_NAMES

    def __post_init__(self):
        object.__setattr__(self, "rotor_inertia", tuple(float(v) for v in self.rotor_inertia))
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit", tuple(float(v) for v in self.torque_limit))
        check(self)
        for name in ("rotor_inertia", "torque_limit"):
            v = getattr(self, name)
            if v is not None and len(v) != 2:
                raise ValueError(f"{name} needs one value per joint (2), got {list(v)}")
        if self.lg1 > self.l1:
            raise ValueError(f"lg1 = {self.lg1} m lies outside link 1 (l1 = {self.l1} m)")
        if self.lg2 > self.l2:
            raise ValueError(f"lg2 = {self.lg2} m lies outside link 2 (l2 = {self.l2} m)")
        if not all(math.isfinite(v) for v in self.base_params()):
            raise ValueError("the arm parameters give non-finite J1..J9 (values too large)")

    @classmethod
    def paper(cls, plane: str = "vertical", **changes) -> "ArmParams":
        """Table 1 with m_p = 0.100 kg and g = 9.81 m/s² (``changes`` override any field)."""
        return cls(plane=plane, **changes)

    def replace(self, **changes) -> "ArmParams":
        """A validated copy with some fields changed (e.g. ``replace(mp=0.25)``)."""
        return dataclasses.replace(self, **changes)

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

    def lambda_min(self) -> float:
        """Smallest eigenvalue of M(θ) + diag(Ia) over θ2 [kg m²] (closed form per θ2, 1° grid)."""
        J = self.base_params()
        Ia = self.armature
        c2 = np.cos(np.linspace(0.0, np.pi, 181))     # M depends on θ2 through cos θ2 only
        a, b, d = J[0] + J[1] + J[2] * c2 + Ia[0], J[1] + 0.5 * J[2] * c2, J[1] + Ia[1]
        return float(np.min(0.5 * (a + d) - np.sqrt(0.25 * (a - d) ** 2 + b * b)))

    # ---- the robot-model interface (pidac.models.protocol.RobotModel), σ = J1..J9
    def params(self) -> np.ndarray:
        """σ = J1..J9 (Eq. 4)."""
        return self.base_params()

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia per joint [kg m²] (not among J1..J9)."""
        return np.asarray(self.rotor_inertia, dtype=float)

    @property
    def friction_index(self) -> np.ndarray:
        """Viscous, Coulomb parameter of each joint: (J4, J5), (J6, J7)."""
        return np.array([[3, 4], [5, 6]], dtype=np.int64)

    def _sigma(self, sigma):
        return self.base_params() if sigma is None else _J(sigma)

    def inertia(self, q, sigma=None) -> np.ndarray:
        """M(θ; σ) of Eq. 6, (2, 2)."""
        return inertia(self._sigma(sigma), q)

    def bias(self, q, dq, sigma=None) -> np.ndarray:
        """h(θ, θ̇; σ) of Eq. 5 with the exact sign, (2,)."""
        return bias(self._sigma(sigma), q, dq)

    def gravity(self, q, sigma=None) -> np.ndarray:
        """The gravity part of h, (2,)."""
        return gravity_torque(self._sigma(sigma), q)

    def regressor(self, q, dq, ddq) -> np.ndarray:
        """Λ of Eq. 9, (2, 9)."""
        return regressor(q, dq, ddq)

    def static_regressor(self, q, dq) -> np.ndarray:
        """The gravity (J8, J9) and Coulomb (J5, J7) columns of Λ, (2, 9)."""
        out = np.empty((2, 9))
        static_regressor_into(float(q[0]), float(q[1]), float(dq[0]), float(dq[1]), out)
        return out

    def payload_direction(self) -> np.ndarray:
        """∂σ/∂m_p: σ is affine in m_p, so one unit step gives it exactly."""
        return self.replace(mp=self.mp + 1.0).base_params() - self.base_params()

    def with_payload(self, mass: float) -> "ArmParams":
        """A copy with payload mass m_p = ``mass`` (kg)."""
        return self.replace(mp=float(mass))

    def mass_is_pd(self, sigma, q=None) -> bool:
        """M(θ; σ) ≻ 0 for every θ2 (closed form, :func:`inertia_is_pd`)."""
        return bool(inertia_is_pd(_J(sigma)))

    def project(self, sigma, P=None, *, jmin: float = 1e-5, margin: float = 0.05) -> np.ndarray:
        """Clamp J1-J3 (:func:`project_inertia`); with P, also shift the others by their
        regression on J1-J3 under P (:func:`project_consistent`)."""
        s = _J(sigma).copy()
        if P is None:
            project_inertia(s, jmin, margin)
        else:
            project_consistent(s, np.asarray(P, float), jmin, margin, True)
        return s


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
def accel(J, arm, fmode, eps, q1, q2, dq1, dq2, tau1, tau2, angle_sum=0):
    """Forward dynamics θ̈ = (M + diag(Ia))⁻¹ (τ - h) (Eq. 4-6 with rotor inertia Ia):
    returns (θ̈1, θ̈2) [rad/s²]. ``angle_sum`` (:data:`ANGLE_SUM_CODES`): cos(θ1 + θ2) from
    the angle-sum identity (0, default) or from its own libm call (1, the old arithmetic); the
    two differ by rounding only (a few ulp of cos(θ1 + θ2))."""
    s1, c1 = sincos(q1)          # one libm call per angle (pidac.models.trig)
    s2, c2 = sincos(q2)
    if angle_sum == 1:
        c12 = math.cos(q1 + q2)
    else:
        c12 = c1 * c2 - s1 * s2
    m11 = J[0] + J[1] + J[2] * c2 + arm[0]
    m12 = J[1] + 0.5 * J[2] * c2
    m22 = J[1] + arm[1]
    h1 = (-0.5 * J[2] * dq2 * (2.0 * dq1 + dq2) * s2 + J[3] * dq1
          + J[4] * _fric(dq1, fmode, eps) + J[7] * c1 + J[8] * c12)
    h2 = (0.5 * J[2] * dq1 * dq1 * s2 + J[5] * dq2
          + J[6] * _fric(dq2, fmode, eps) + J[8] * c12)
    r1 = tau1 - h1
    r2 = tau2 - h2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det



@njit
def static_regressor_into(q1, q2, dq1, dq2, out):
    """The part of Λ (Eq. 9) that depends on θ and sgn θ̇ only: columns J5, J7 (Coulomb) and
    J8, J9 (gravity); every other entry 0. Into ``out`` (2, 9)."""
    for a in range(2):
        for k in range(9):
            out[a, k] = 0.0
    c12 = math.cos(q1 + q2)
    out[0, 4] = sgn(dq1)
    out[0, 7] = math.cos(q1)
    out[0, 8] = c12
    out[1, 6] = sgn(dq2)
    out[1, 8] = c12


@njit
def gravity_into(J, q1, q2, out):
    """The gravity part of h: [J8 cos θ1 + J9 cos(θ1 + θ2), J9 cos(θ1 + θ2)] into ``out`` (2,)."""
    c12 = math.cos(q1 + q2)
    out[0] = J[7] * math.cos(q1) + J[8] * c12
    out[1] = J[8] * c12


@njit
def project_inertia(sigma, jmin, margin):
    """Project J1, J2, J3 (σ[0:3]) so M̂ ≻ 0 for all θ2; friction and gravity terms untouched.

    With c = cos θ2, det M = J1·J2 - J3²c²/4, so M ≻ 0 ∀θ2 ⇔ J1 > 0, J2 > 0, J3² < 4·J1·J2:
    J1, J2 ← max(J, jmin);  |J3| ← min(|J3|, 2·sqrt((1 - margin)·J1·J2)). Returns True if changed.
    """
    changed = False
    if sigma[0] < jmin:
        sigma[0] = jmin
        changed = True
    if sigma[1] < jmin:
        sigma[1] = jmin
        changed = True
    b = 2.0 * math.sqrt((1.0 - margin) * sigma[0] * sigma[1])
    # margin = 0 puts |J3| on the boundary J3² = 4·J1·J2 (M̂ singular at θ2 = 0) and rounding
    # can land it outside: shrink by a few ulps until strictly inside, so M̂ ≻ 0 as promised.
    while b > 0.0 and b * b >= 4.0 * sigma[0] * sigma[1]:
        b *= 1.0 - 2.0 ** -52
    if sigma[2] > b:
        sigma[2] = b
        changed = True
    elif sigma[2] < -b:
        sigma[2] = -b
        changed = True
    return changed


@njit
def inertia_is_pd(sigma):
    """True if M̂(θ) built from σ is positive definite for every θ2."""
    return sigma[0] > 0.0 and sigma[1] > 0.0 and sigma[2] * sigma[2] < 4.0 * sigma[0] * sigma[1]


@njit
def project_consistent(sigma, P, jmin, margin, shift):
    """Keep M̂ ≻ 0: clamp J1-J3 (:func:`project_inertia`); with ``shift``, then move the other
    parameters by their regression on J1-J3 under P (σ_r += P_rI P_II⁻¹ Δσ_I), so the change
    stays the least-squares-consistent one instead of a bare clamp. P is left as it is."""
    o0, o1, o2 = sigma[0], sigma[1], sigma[2]
    if not project_inertia(sigma, jmin, margin) or not shift:
        return
    d0, d1, d2 = sigma[0] - o0, sigma[1] - o1, sigma[2] - o2
    # x = P_II⁻¹ d (3x3, Cramer's rule; P_II ≻ 0)
    a, b, c = P[0, 0], P[0, 1], P[0, 2]
    e, f, g = P[1, 1], P[1, 2], P[2, 2]
    det = a * (e * g - f * f) - b * (b * g - f * c) + c * (b * f - e * c)
    if not det > 0.0:
        return
    x0 = ((e * g - f * f) * d0 + (c * f - b * g) * d1 + (b * f - c * e) * d2) / det
    x1 = ((c * f - b * g) * d0 + (a * g - c * c) * d1 + (b * c - a * f) * d2) / det
    x2 = ((b * f - c * e) * d0 + (b * c - a * f) * d1 + (a * e - b * b) * d2) / det
    for r in range(3, 9):
        sigma[r] += P[r, 0] * x0 + P[r, 1] * x1 + P[r, 2] * x2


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
    out = np.empty(2)
    gravity_into(_J(J), float(q[0]), float(q[1]), out)
    return out


def forward_dynamics(J, q, dq, tau, armature=(0.0, 0.0), friction: str = "tanh",
                     eps: float = 1e-3, angle_sum: str = "identity") -> np.ndarray:
    """θ̈ from θ, θ̇, τ with rotor inertia ``armature``, the chosen friction treatment and the
    way cos(θ1 + θ2) is computed (:data:`ANGLE_SUM_CODES`)."""
    a = accel(_J(J), np.asarray(armature, dtype=float), FRICTION_CODES[friction], float(eps),
              float(q[0]), float(q[1]), float(dq[0]), float(dq[1]), float(tau[0]), float(tau[1]),
              ANGLE_SUM_CODES[angle_sum])
    return np.array(a)


def energy(J, q, dq, armature=(0.0, 0.0)) -> float:
    """Kinetic + potential energy ½θ̇ᵀ(M + diag Ia)θ̇ + J8 sin θ1 + J9 sin(θ1+θ2) [J]."""
    J = _J(J)
    M = inertia(J, q) + np.diag(np.asarray(armature, dtype=float))
    dq = np.asarray(dq, dtype=float)
    return float(0.5 * dq @ M @ dq + J[7] * math.sin(q[0]) + J[8] * math.sin(q[0] + q[1]))
