"""A URDF arm as a :class:`~pidac.models.protocol.RobotModel`, on Pinocchio's algorithms.

Standard parameters σ_s (p_s = 10 n + 2 n [+ n] entries, :attr:`UrdfModel.standard_names`):
per body i (the links moved by joint i, fixed children merged) Pinocchio's dynamic parameters
φ_i = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) [kg, kg m, kg m²] with I
about the joint frame's origin (linear in the body's mass distribution), then the viscous
c_v [N m s/rad] and Coulomb c_c [N m] coefficients per joint, then (``identify_armature``)
the rotor inertia I_a [kg m²] per joint. The regressor

    Y_s(q, q̇, q̈) = [Y_pin(q, q̇, q̈) | diag(q̇) | diag(sign q̇) | diag(q̈)]

with Y_pin = ``pinocchio.computeJointTorqueRegressor`` (Atkeson et al. 1986, in Pinocchio's
convention), so Y_s σ_s = M(q) q̈ + C(q, q̇) q̇ + g(q) + c_v q̇ + c_c sign q̇ + I_a q̈
(Pinocchio's ``rnea`` includes ``model.armature``, its regressor does not).

The model works in the base parameters σ_b = K σ_s (:mod:`pidac.models.base_params`):
``param_names``, ``params()``, ``regressor`` (Y_b = Y_s[:, P1]) and every ``sigma`` argument
are base; the standard ones stay reachable (``standard_params``, ``standard_regressor``,
``base``). With ``sigma=None`` M, h, g come from Pinocchio's crba, rnea and
computeGeneralizedGravity on the URDF's inertias (plus the payload); with a ``sigma``,
M = Σ_i J_iᵀ S(φ_i) J_i + diag(I_a) from the joints' LOCAL Jacobians J_i and the 6x6 spatial
inertia S(φ) (Featherstone 2008, Eq. 2.63) of a standard vector reproducing σ_b (linear in σ,
valid for any σ, physical or not), and h, g from Y_b.

Not thread-safe: one Pinocchio ``Data`` per model is the work space of every call.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..fixed_la import congruence_sum, matvec, rows_times
from .base_params import BaseParameters
from .urdf_common import UrdfError, pinocchio_module
from .urdf_standard import INERTIAL_KEYS, build_base, spatial_inertia

__all__ = ["INERTIAL_KEYS", "UrdfModel", "build_base"]


class UrdfModel:
    """An n-joint URDF arm (see the module docstring); built by :func:`pidac.models.urdf.from_urdf`.

    Frozen: no method changes it (:meth:`with_payload` returns a new model).
    """

    __slots__ = ("_pin", "_arm", "_pm", "_data", "base", "urdf_path", "locked", "payload_frame",
                 "payload_mass", "_G", "identify_armature", "n", "param_names", "standard_names",
                 "joint_names", "_sigma_s", "_sigma_b", "_dir_s", "_dir_b", "_rotor", "_fi",
                 "_ind", "_Ys", "_flat", "_Sb", "_il", "_cache", "_frozen", "_pm0", "_data0",
                 "_gpin", "_gw")
    n: int
    param_names: tuple[str, ...]
    standard_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    base: BaseParameters
    urdf_path: str
    locked: dict
    payload_frame: str | None
    payload_mass: float
    identify_armature: bool
    _pin: Any
    _arm: Any              # the Pinocchio model of the arm without payload (never changed)
    _pm: Any               # ... with the payload and σ's friction: the nominal model
    _data: Any
    _G: np.ndarray
    _sigma_s: np.ndarray
    _sigma_b: np.ndarray
    _dir_s: np.ndarray
    _dir_b: np.ndarray
    _rotor: np.ndarray
    _fi: np.ndarray
    _ind: np.ndarray
    _Ys: np.ndarray
    _flat: tuple
    _Sb: np.ndarray
    _il: tuple
    _cache: dict           # projections (a cache: results do not depend on it)
    _frozen: bool
    _pm0: Any              # the kinematics without gravity, for the dynamic columns
    _data0: Any
    _gpin: np.ndarray      # Pinocchio's columns among the base ones (for g of an estimate)
    _gw: np.ndarray

    def __init__(self, arm_model, *, base: BaseParameters, path: str, locked: dict,
                 payload_frame: str | None, payload_inertia, payload_mass: float,
                 identify_armature: bool):
        pin = pinocchio_module()
        s = object.__setattr__
        n = arm_model.nv
        s(self, "_pin", pin)
        s(self, "_arm", arm_model)
        s(self, "base", base)
        s(self, "urdf_path", path)
        s(self, "locked", dict(locked))
        s(self, "payload_frame", payload_frame)
        s(self, "payload_mass", float(payload_mass))
        s(self, "_G", np.array(payload_inertia, float))
        s(self, "identify_armature", bool(identify_armature))
        s(self, "n", n)
        s(self, "standard_names", base.standard_names)
        s(self, "param_names", base.names)
        s(self, "joint_names", tuple(arm_model.names[1:]))
        s(self, "_rotor", np.array(arm_model.armature, float))
        dir_s = np.zeros(len(base.standard_names))
        if payload_frame is not None:
            f = arm_model.frames[arm_model.getFrameId(payload_frame)]
            R, p = f.placement.rotation, f.placement.translation
            j = f.parentJoint - 1
            dir_s[10 * j:10 * j + 10] = pin.Inertia(1.0, p, R @ self._G @ R.T).toDynamicParameters()
        s(self, "_dir_s", dir_s)
        s(self, "_dir_b", base.to_base(dir_s))
        arm_phi = np.concatenate([arm_model.inertias[i].toDynamicParameters() for i in range(1, n + 1)])
        extra = [arm_model.damping, arm_model.friction] + ([self._rotor] if identify_armature else [])
        sig = np.concatenate([arm_phi] + [np.asarray(e, float) for e in extra]) + payload_mass * dir_s
        s(self, "_sigma_s", sig)
        s(self, "_sigma_b", base.to_base(sig))
        s(self, "_pm", self._pin_model(sig, armature=identify_armature))
        s(self, "_data", self._pm.createData())
        pm0 = pin.Model(arm_model)          # the kinematics without gravity: the dynamic columns
        pm0.gravity.linear = np.zeros(3)
        s(self, "_pm0", pm0)
        s(self, "_data0", pm0.createData())
        s(self, "_fi", self._friction_index())
        s(self, "_ind", base.independent)
        # g(q; σ_b) = Y_pin(q, 0, 0) w with w the σ_b entries of Pinocchio's columns put back in
        # place (Y_b σ_b = Y_s σ_s for σ_s = σ_b on the independent columns, 0 elsewhere)
        s(self, "_gpin", base.independent[base.independent < 10 * n].copy())
        s(self, "_gw", np.zeros(10 * n))
        s(self, "_Ys", np.zeros((n, len(base.standard_names))))   # work space of the regressors
        r, p_s = np.arange(n), len(base.standard_names)
        s(self, "_flat", tuple(r * p_s + k * n + r for k in (10, 11, 12)))   # diagonals of Y_s
        s(self, "_Sb", np.stack([spatial_inertia(e) for e in np.eye(10)]).reshape(10, 36))
        s(self, "_il", np.tril_indices(n, -1))
        s(self, "_cache", {})
        for a in (self._sigma_s, self._sigma_b, self._dir_s, self._dir_b, self._fi, self._rotor, self._G):
            a.setflags(write=False)
        s(self, "_frozen", True)

    def __setattr__(self, name, value):
        raise AttributeError(f"UrdfModel is frozen: cannot set {name!r}")

    def __repr__(self) -> str:
        return (f"UrdfModel({self.urdf_path!r}, n={self.n}, base={self.base.rank}/"
                f"{len(self.standard_names)}, payload {self.payload_mass} kg at {self.payload_frame!r})")

    # ------------------------------------------------------------------ construction helpers
    def _pin_model(self, sigma_s, *, armature: bool):
        """A copy of the arm's Pinocchio model with the inertias (and friction) of ``sigma_s``;
        ``armature``: with the rotor inertia (from σ_s if identified, else the true one)."""
        pin, n = self._pin, self.n
        m = pin.Model(self._arm)
        for i in range(n):
            phi = np.asarray(sigma_s[10 * i:10 * i + 10], float)
            m.inertias[i + 1] = pin.Inertia.FromDynamicParameters(phi) if phi[0] > 0 else pin.Inertia.Zero()
        m.damping = np.asarray(sigma_s[10 * n:11 * n], float)
        m.friction = np.asarray(sigma_s[11 * n:12 * n], float)
        if self.identify_armature:
            m.armature = np.asarray(sigma_s[12 * n:13 * n], float) if armature else np.zeros(n)
        else:
            m.armature = self._rotor.copy() if armature else np.zeros(n)
        return m

    def _friction_index(self) -> np.ndarray:
        """(n, 2) base indices of the viscous and Coulomb columns (always independent columns:
        no other column is linear in q̇ or in sign q̇ alone)."""
        n, pos = self.n, {int(k): b for b, k in enumerate(self.base.independent)}
        fi = np.array([[pos.get(10 * n + j, -1), pos.get(11 * n + j, -1)] for j in range(n)])
        if np.any(fi < 0):  # pragma: no cover - see the docstring
            raise UrdfError("a friction column is not among the base columns")
        return fi

    def _vec(self, x, what) -> np.ndarray:
        """x as a float array of shape (n,), or a one-line ValueError naming ``what``."""
        a = np.asarray(x, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"{what} must have shape ({self.n},), got {a.shape}")
        return a

    # ------------------------------------------------------------------ RobotModel
    def params(self) -> np.ndarray:
        """Nominal base parameters σ_b = K σ_s (URDF inertias, payload, friction), shape (p,)."""
        return self._sigma_b.copy()

    def standard_params(self) -> np.ndarray:
        """Nominal standard parameters σ_s (module docstring), shape (p_s,)."""
        return self._sigma_s.copy()

    def _standard_into(self, q, dq, ddq, fv, fc, ia, gravity: bool = True) -> np.ndarray:
        """Y_s in the work space: Pinocchio's columns (without gravity unless ``gravity``), then
        the friction/armature diagonals."""
        m, d = (self._pm, self._data) if gravity else (self._pm0, self._data0)
        return self._fill_standard(self._pin.computeJointTorqueRegressor(m, d, q, dq, ddq), fv, fc, ia)

    def _fill_standard(self, Ypin, fv, fc, ia) -> np.ndarray:
        """Y_s in the work space from Pinocchio's columns and the friction/armature diagonals."""
        Ys = self._Ys
        Ys[:, :10 * self.n] = Ypin
        flat = Ys.reshape(-1)
        flat[self._flat[0]] = fv
        flat[self._flat[1]] = fc
        if self.identify_armature:
            flat[self._flat[2]] = ia
        return Ys

    def standard_regressor(self, q, dq, ddq) -> np.ndarray:
        """Y_s(q, q̇, q̈), shape (n, p_s): Y_s σ_s = M q̈ + h (with the armature if identified)."""
        q, dq, ddq = self._vec(q, "q"), self._vec(dq, "dq"), self._vec(ddq, "ddq")
        return self._standard_into(q, dq, ddq, dq, np.sign(dq), ddq).copy()

    def regressor(self, q, dq, ddq) -> np.ndarray:
        """Base regressor Y_b(q, q̇, q̈) = Y_s[:, P1], shape (n, p): Y_b σ_b = M q̈ + h."""
        q, dq, ddq = self._vec(q, "q"), self._vec(dq, "dq"), self._vec(ddq, "ddq")
        return self._standard_into(q, dq, ddq, dq, np.sign(dq), ddq).take(self._ind, axis=1)

    def static_regressor(self, q, dq) -> np.ndarray:
        """Gravity and Coulomb columns: Y_b(q, 0, 0) + the sign(q̇) entries, shape (n, p)."""
        q, dq = self._vec(q, "q"), self._vec(dq, "dq")
        z = np.zeros(self.n)
        return self._standard_into(q, z, z, 0.0, np.sign(dq), 0.0).take(self._ind, axis=1)

    def dynamic_regressor(self, q, dq, ddq) -> np.ndarray:
        """The inertial, Coriolis, viscous (and armature) columns, regressor - static_regressor
        in one Pinocchio call (its regressor with zero gravity), shape (n, p)."""
        q, dq, ddq = self._vec(q, "q"), self._vec(dq, "dq"), self._vec(ddq, "ddq")
        return self._standard_into(q, dq, ddq, dq, 0.0, ddq, gravity=False).take(self._ind, axis=1)

    def reference_regressor(self, q, dq, dq_r, ddq_r) -> np.ndarray:
        """Slotine-Li's Y(θ, θ̇, θ̇_r, θ̈_r) (n, p): Y σ = M θ̈_r + C(θ, θ̇) θ̇_r + g + c_v θ̇_r
        + c_c sgn(θ̇_r) (+ I_a θ̈_r if identified), with C the Christoffel form (Slotine and Li,
        IJRR 1987; :mod:`pidac.models.slotine_li_regressor` for the paper's arm).

        C(θ, a) b is symmetric and bilinear in (a, b) and C(θ, v) v is the velocity part Q(v)
        of the inverse dynamics, so C(θ, θ̇) θ̇_r = ¼ [Q(θ̇ + θ̇_r) - Q(θ̇ - θ̇_r)]: three
        Pinocchio regressor calls (the second and third without gravity)."""
        q, dq = self._vec(q, "q"), self._vec(dq, "dq")
        dq_r, ddq_r = self._vec(dq_r, "dq_r"), self._vec(ddq_r, "ddq_r")
        pin, z = self._pin, np.zeros(self.n)
        Yp = pin.computeJointTorqueRegressor(self._pm, self._data, q, z, ddq_r).copy()
        Yp += 0.25 * pin.computeJointTorqueRegressor(self._pm0, self._data0, q, dq + dq_r, z)
        Yp -= 0.25 * pin.computeJointTorqueRegressor(self._pm0, self._data0, q, dq - dq_r, z)
        return self._fill_standard(Yp, dq_r, np.sign(dq_r), ddq_r).take(self._ind, axis=1)

    def _cached(self, sigma):
        """(Pinocchio model, data) holding σ: the nominal one, one made by :meth:`project`, or (None, None)."""
        if sigma is None:
            return self._pm, self._data
        hit = self._cache.get("models", {}).get(np.asarray(sigma, float).tobytes())
        return hit if hit is not None else (None, None)

    def inertia(self, q, sigma=None) -> np.ndarray:
        """M(q; σ) [kg m²], (n, n), with the armature if it is among the parameters."""
        q = self._vec(q, "q")
        m, d = self._cached(sigma)
        if m is not None:
            M = self._pin.crba(m, d, q).copy()
            M[self._il] = M.T[self._il]
            return M
        return self._inertia_general(q, self._sigma(sigma))

    def _inertia_general(self, q, sigma_b) -> np.ndarray:
        """Σ_i J_iᵀ S(φ_i) J_i + diag(I_a), φ = a standard vector with K φ = σ_b (any σ_b)."""
        pin, n = self._pin, self.n
        phi = self.base.lift(sigma_b)
        pin.computeJointJacobians(self._pm, self._data, q)
        local = pin.ReferenceFrame.LOCAL
        # (6, n) each; Pinocchio hands a one-column matrix back as a vector, hence the reshape
        J = np.stack([np.asarray(pin.getJointJacobian(self._pm, self._data, i, local)).reshape(6, n)
                      for i in range(1, n + 1)])
        # fixed-order products (pidac.fixed_la): M̂ of an estimate feeds the loop bit for bit
        S = rows_times(np.ascontiguousarray(phi[:10 * n].reshape(n, 10)), self._Sb, np.empty((n, 36)))
        M = congruence_sum(J, S.reshape(n, 6, 6), np.empty((n, n)))
        if self.identify_armature:
            M[np.diag_indices(n)] += phi[12 * n:13 * n]
        return 0.5 * (M + M.T)

    def _sigma(self, sigma) -> np.ndarray:
        """sigma as base parameters (p,), or a one-line ValueError."""
        s = np.asarray(sigma, dtype=float)
        if s.shape != (self.base.rank,):
            raise ValueError(f"sigma must have shape ({self.base.rank},) (base parameters), got {s.shape}")
        return s

    def bias(self, q, dq, sigma=None) -> np.ndarray:
        """h(q, q̇; σ) = C q̇ + g + c_v q̇ + c_c sign(q̇) [N m], (n,) (exact sign)."""
        q, dq = self._vec(q, "q"), self._vec(dq, "dq")
        m, d = self._cached(sigma)
        if m is None:
            return matvec(self.regressor(q, dq, np.zeros(self.n)), self._sigma(sigma), np.empty(self.n))
        return self._pin.rnea(m, d, q, dq, np.zeros(self.n)) + m.damping * dq + m.friction * np.sign(dq)

    def gravity(self, q, sigma=None) -> np.ndarray:
        """g(q; σ) [N m], (n,)."""
        q = self._vec(q, "q")
        m, d = self._cached(sigma)
        if m is None:
            z, w = np.zeros(self.n), self._gw
            w[self._gpin] = self._sigma(sigma)[:self._gpin.size]
            return matvec(self._pin.computeJointTorqueRegressor(self._pm, self._data, q, z, z), w, np.empty(self.n))
        return self._pin.computeGeneralizedGravity(m, d, q).copy()

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia not among the parameters [kg m²]: 0 if identified, else the given one."""
        return np.zeros(self.n) if self.identify_armature else self._rotor.copy()

    @property
    def friction_index(self) -> np.ndarray:
        """(n, 2): base indices of joint j's viscous and Coulomb coefficients."""
        return self._fi.copy()

    def payload_direction(self) -> np.ndarray:
        """∂σ_b/∂m of the payload (point mass, and inertia per kg, at ``payload_frame``), (p,)."""
        return self._dir_b.copy()

    def payload_direction_standard(self) -> np.ndarray:
        """∂σ_s/∂m of the payload, (p_s,)."""
        return self._dir_s.copy()

    def with_payload(self, mass: float) -> UrdfModel:
        """The same arm carrying ``mass`` [kg] at ``payload_frame``."""
        if self.payload_frame is None:
            raise UrdfError("this model has no payload_frame")
        if not (isinstance(mass, (int, float, np.floating)) and math.isfinite(mass) and mass >= 0):
            raise UrdfError(f"payload mass must be finite and >= 0 [kg], got {mass!r}")
        return UrdfModel(self._arm, base=self.base, path=self.urdf_path, locked=self.locked,
                         payload_frame=self.payload_frame, payload_inertia=self._G,
                         payload_mass=float(mass), identify_armature=self.identify_armature)

    def mass_is_pd(self, sigma, q) -> bool:
        """Whether M(q; σ) + diag(armature) is positive definite at q (n,) or at every row of q
        (k, n); True at once for a σ returned by :meth:`project` (consistent: ≻ 0 for every q)."""
        if sigma is not None and self._cached(sigma)[0] is not None:
            return True
        for qi in np.atleast_2d(np.asarray(q, float)):
            try:
                np.linalg.cholesky(self.inertia(qi, sigma) + np.diag(self.armature))
            except np.linalg.LinAlgError:
                return False
        return True

    def project(self, sigma, P=None) -> np.ndarray:
        """Base parameters of the physically consistent standard parameters nearest the nominal
        ones that reproduce ``sigma`` (:func:`pidac.models.consistent.nearest_consistent`); M̂ of the result is positive definite for every q, and
        :meth:`inertia`, :meth:`bias`, :meth:`gravity` with it run Pinocchio's crba/rnea on the
        consistent parameters. Returns a new array (p,)."""
        sig_s = self.project_standard(sigma, P)
        return self.base.to_base(sig_s)

    def project_standard(self, sigma, P=None) -> np.ndarray:
        """The consistent standard parameters σ_s behind :meth:`project`, (p_s,)."""
        from .consistent import nearest_consistent
        sigma = self._sigma(sigma)
        if not np.all(np.isfinite(sigma)):
            raise ValueError("sigma has non-finite entries: nothing to project")
        sig_s, info = nearest_consistent(self, sigma, P)
        self._cache["info"] = info
        out = self.base.to_base(sig_s)
        models = self._cache.setdefault("models", {})
        if len(models) >= 8:
            models.clear()
        m = self._pin_model(sig_s, armature=self.identify_armature)
        models[out.tobytes()] = (m, m.createData())
        return sig_s

    @property
    def last_projection(self) -> dict:
        """What the last :meth:`project` did: ``newton_steps``, ``converged``, ``objective``,
        ``torque_rms`` [N m] (empty before the first call)."""
        return dict(self._cache.get("info", {}))

    def _projection(self):
        """The fixed data of the projection (built on first use)."""
        if "projection" not in self._cache:
            from .consistent import Projection
            self._cache["projection"] = Projection(self)
        return self._cache["projection"]

    # ------------------------------------------------------------------ URDF facts
    @property
    def position_limits(self) -> np.ndarray:
        """(n, 2) lower and upper joint positions [rad or m] (±inf: none)."""
        return np.column_stack([self._arm.lowerPositionLimit, self._arm.upperPositionLimit])

    @property
    def velocity_limit(self) -> np.ndarray:
        """(n,) joint speed limits [rad/s or m/s] (inf: none)."""
        return np.array(self._arm.velocityLimit, float)

    @property
    def effort_limit(self) -> np.ndarray:
        """(n,) actuator torque (force) limits [N m or N] (inf: none)."""
        return np.array(self._arm.effortLimit, float)

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity in the base frame [m/s²], (3,)."""
        return np.array(self._arm.gravity.linear, float)

    @property
    def payload_inertia(self) -> np.ndarray:
        """Payload inertia per kg about its point, in the payload frame's axes [m²], (3, 3)."""
        return self._G.copy()

    def payload_placement(self):
        """(joint index j, R (3, 3), p (3,) [m]): the payload frame in the frame of joint j
        (0-based among the n joints), or None without a payload frame."""
        if self.payload_frame is None:
            return None
        f = self._arm.frames[self._arm.getFrameId(self.payload_frame)]
        return f.parentJoint - 1, np.array(f.placement.rotation), np.array(f.placement.translation)

    @property
    def rotor_inertia(self) -> np.ndarray:
        """The true rotor inertia per joint [kg m²] (whether identified or not)."""
        return self._rotor.copy()

    def pinocchio_model(self):
        """A copy of the Pinocchio model of the physical arm: current payload, friction, and
        ``model.armature`` = the true rotor inertia (for plants)."""
        return self._pin_model(self._sigma_s, armature=True)
