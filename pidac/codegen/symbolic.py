"""Symbolic models in CasADi SX: the recursive Newton-Euler algorithm of a URDF arm with its
inertial parameters symbolic, and the paper arm's closed form.

URDF arm (:class:`~pidac.models.urdf_model.UrdfModel`, n 1-DoF joints in a chain or a tree).
Per joint i, in Pinocchio's conventions (motion = (v, ω), force = (f, n), body frames at the
joint frames, Featherstone 2008, Table 5.1 and Eq. 5.7-5.10):

    ⁱX_λ(q_i) = (jointPlacements[i] · J_i(q_i))⁻¹           (J_i: rotation or translation along the axis)
    v_i = ⁱX_λ v_λ + s_i q̇_i,    a_i = ⁱX_λ a_λ + s_i q̈_i + v_i × s_i q̇_i,    a_0 = -g
    f_i = S(φ_i) a_i + v_i ×* S(φ_i) v_i,    τ_i = s_iᵀ f_i,    f_λ += ⁱX_λᵀ f_i

with S(φ) the 6x6 spatial inertia of Pinocchio's dynamic parameters φ_i = (m, m c, I_o)
[kg, kg m, kg m²] (:func:`pidac.models.urdf_standard.spatial_inertia`). Then

    τ_s(q, q̇, q̈; σ_s) = RNEA(q, q̇, q̈; φ) + c_v q̇ + c_c sgn(q̇) [+ I_a q̈]

is linear in the standard parameters σ_s, Y_s = ∂τ_s/∂σ_s (its Jacobian), and the base regressor
is Y_b = Y_s[:, P1] (the model's :class:`~pidac.models.base_params.BaseParameters`), so the
columns are exactly the model's ``param_names``. sgn is the exact sign (0 at 0), as the model's
regressor uses.

The joint placements' entries within 1e-15 of 0 or ±1 are taken as exactly that (:func:`_snap`).

Paper arm (:class:`~pidac.models.paper_arm.ArmParams`): Λ of Eq. 9 and M of Eq. 6 from the same
closed form as :mod:`pidac.models.paper_arm`.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["JointKind", "joint_chain", "rnea_sx", "urdf_torque_sx", "paper_lambda_sx", "paper_inertia_sx"]


@dataclass(frozen=True)
class JointKind:
    """One joint of the chain: ``parent`` (0-based joint index, -1 for the base), ``revolute``,
    unit ``axis`` (3,) in the joint frame, ``R``, ``p``: its placement in the parent joint frame."""

    parent: int
    revolute: bool
    axis: tuple
    R: tuple
    p: tuple


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_SNAP = 1e-15


def _snap(a):
    """Entries within 1e-15 of 0 or ±1 set to it: a URDF rpy of ±π/2 gives cos = 6e-17, and an
    exact 0 or 1 lets the expression drop or skip the product (a 1e-16 relative change)."""
    a = np.array(a, float)
    for v in (0.0, 1.0, -1.0):
        a[np.abs(a - v) < _SNAP] = v
    return tuple(a) if a.ndim == 1 else a


def joint_chain(pin_model) -> tuple[JointKind, ...]:
    """The joints of a Pinocchio model (1-DoF revolute or prismatic, aligned or not)."""
    out = []
    for i in range(1, pin_model.njoints):
        jm = pin_model.joints[i]
        name = jm.shortname()           # JointModelRX, JointModelPY, JointModelRevoluteUnaligned, ...
        if name.startswith("JointModelR"):
            revolute = True
        elif name.startswith("JointModelP"):
            revolute = False
        else:
            raise ValueError(f"joint {pin_model.names[i]!r} ({name}) is not revolute or prismatic")
        if name[-1] in _AXES and ("Unaligned" not in name):
            axis = _AXES[name[-1]]
        else:
            axis = tuple(float(a) for a in np.asarray(jm.extract().axis, float))
        pl = pin_model.jointPlacements[i]
        out.append(JointKind(parent=int(pin_model.parents[i]) - 1, revolute=revolute, axis=_snap(axis),
                             R=tuple(map(tuple, _snap(np.asarray(pl.rotation, float)))),
                             p=tuple(_snap(np.asarray(pl.translation, float)))))
    return tuple(out)


# ---- 3-vector helpers on lists of SX scalars (explicit, so the expression graph stays small)
def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _add(a, b):
    return [x + y for x, y in zip(a, b)]


def _sub(a, b):
    return [x - y for x, y in zip(a, b)]


def _scale(a, s):
    return [x * s for x in a]


def _mat(R, v):
    return [R[r][0] * v[0] + R[r][1] * v[1] + R[r][2] * v[2] for r in range(3)]


def _matT(R, v):
    return [R[0][r] * v[0] + R[1][r] * v[1] + R[2][r] * v[2] for r in range(3)]


def _axis_rotation(axis, c, s):
    """Rotation by angle (cos c, sin s) about the unit ``axis`` (Rodrigues), entries SX or float."""
    x, y, z = axis
    C = 1 - c
    return [[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C]]


def _compose(R0, p0, R1, p1):
    """(R0, p0) · (R1, p1) as SE(3) placements."""
    R = [[sum(R0[r][k] * R1[k][c] for k in range(3)) for c in range(3)] for r in range(3)]
    return R, _add(_mat(R0, p1), list(p0))


def _placement(jk: JointKind, qi):
    """The joint frame i in its parent's frame at position q_i: jointPlacement · J(q_i)."""
    R0 = [list(r) for r in jk.R]
    if jk.revolute:
        a = jk.axis
        if a in _AXES.values():        # aligned: only the two entries that move are symbolic
            k = a.index(1.0)
            c, s = ca.cos(qi), ca.sin(qi)
            R1 = [[1.0 if r == c_ else 0.0 for c_ in range(3)] for r in range(3)]
            i1, i2 = (k + 1) % 3, (k + 2) % 3
            R1[i1][i1], R1[i1][i2], R1[i2][i1], R1[i2][i2] = c, -s, s, c
        else:
            R1 = _axis_rotation(a, ca.cos(qi), ca.sin(qi))
        return _compose(R0, jk.p, R1, [0.0, 0.0, 0.0])
    return _compose(R0, jk.p, [[1.0 if r == c_ else 0.0 for c_ in range(3)] for r in range(3)],
                    [jk.axis[0] * qi, jk.axis[1] * qi, jk.axis[2] * qi])


def _inertia_times(phi, v, w):
    """S(φ) [v; ω] = (m v - h × ω, h × v + I_o ω) with φ = (m, h, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)."""
    m, h = phi[0], [phi[1], phi[2], phi[3]]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = phi[4], phi[5], phi[6], phi[7], phi[8], phi[9]
    Iw = [Ixx * w[0] + Ixy * w[1] + Ixz * w[2], Ixy * w[0] + Iyy * w[1] + Iyz * w[2],
          Ixz * w[0] + Iyz * w[1] + Izz * w[2]]
    return _sub(_scale(v, m), _cross(h, w)), _add(_cross(h, v), Iw)


def rnea_sx(chain, gravity, q, dq, ddq, phi):
    """τ = RNEA(q, q̇, q̈; φ) (module docstring) as a list of n SX scalars; ``phi`` (10 n,) SX
    or floats, ``gravity`` (3,) [m/s²] in the base frame (floats)."""
    n = len(chain)
    vs, ws, avs, aws, X = [], [], [], [], []
    for i, jk in enumerate(chain):
        R, p = _placement(jk, q[i])
        s = list(jk.axis)
        if jk.parent < 0:
            v, w = [0.0] * 3, [0.0] * 3
            av, aw = [-float(g) for g in gravity], [0.0] * 3
        else:
            v, w, av, aw = vs[jk.parent], ws[jk.parent], avs[jk.parent], aws[jk.parent]
        # ⁱX_λ m: ω' = Rᵀ ω, v' = Rᵀ (v - p × ω)
        w_i = _matT(R, w)
        v_i = _matT(R, _sub(v, _cross(p, w)))
        aw_i = _matT(R, aw)
        av_i = _matT(R, _sub(av, _cross(p, aw)))
        if jk.revolute:
            w_i = _add(w_i, _scale(s, dq[i]))
            aw_i = _add(aw_i, _scale(s, ddq[i]))
            # + v_i × s q̇ (motion cross: (ω × s_v + v × s_ω, ω × s_ω)) with s = (0, axis)
            sd = _scale(s, dq[i])
            av_i = _add(av_i, _cross(v_i, sd))
            aw_i = _add(aw_i, _cross(w_i, sd))
        else:
            v_i = _add(v_i, _scale(s, dq[i]))
            av_i = _add(av_i, _scale(s, ddq[i]))
            av_i = _add(av_i, _cross(w_i, _scale(s, dq[i])))
        vs.append(v_i)
        ws.append(w_i)
        avs.append(av_i)
        aws.append(aw_i)
        X.append((R, p))
    fs, ns = [], []
    for i in range(n):
        ph = phi[10 * i:10 * i + 10]
        f, t = _inertia_times(ph, avs[i], aws[i])
        hv, hw = _inertia_times(ph, vs[i], ws[i])
        # v ×* f: (ω × f, ω × n + v × f)
        f = _add(f, _cross(ws[i], hv))
        t = _add(t, _add(_cross(ws[i], hw), _cross(vs[i], hv)))
        fs.append(f)
        ns.append(t)
    tau = [None] * n
    for i in reversed(range(n)):
        s = chain[i].axis
        f, t = fs[i], ns[i]
        tau[i] = (s[0] * t[0] + s[1] * t[1] + s[2] * t[2]) if chain[i].revolute else \
            (s[0] * f[0] + s[1] * f[1] + s[2] * f[2])
        par = chain[i].parent
        if par >= 0:
            R, p = X[i]
            fp = _mat(R, f)                       # ⁱX_λᵀ f: f' = R f, n' = R n + p × f'
            tp = _add(_mat(R, t), _cross(p, fp))
            fs[par] = _add(fs[par], fp)
            ns[par] = _add(ns[par], tp)
    return tau


def urdf_torque_sx(model, q, dq, ddq, sigma_s, *, gravity: bool = True, coulomb=True):
    """τ_s(q, q̇, q̈; σ_s) of the module docstring as an SX column (n,) for a UrdfModel: the
    RNEA on the arm's kinematics, plus viscous, Coulomb c_c sgn(v) and, if identified, armature
    terms. ``coulomb``: True (v = q̇), False (none) or the SX v to take the sign of;
    ``gravity=False``: the kinematics without gravity. ``q``, ``dq``, ``ddq`` index like SX (n,)."""
    n = model.n
    chain = joint_chain(model._arm)
    g = model.gravity_vector if gravity else np.zeros(3)
    tau = rnea_sx(chain, g, [q[i] for i in range(n)], [dq[i] for i in range(n)],
                  [ddq[i] for i in range(n)], [sigma_s[k] for k in range(10 * n)])
    out = []
    for j in range(n):
        t = tau[j] + sigma_s[10 * n + j] * dq[j]
        if coulomb is not False:
            v = dq if coulomb is True else coulomb
            t = t + sigma_s[11 * n + j] * ca.sign(v[j])
        if model.identify_armature:
            t = t + sigma_s[12 * n + j] * ddq[j]
        out.append(t)
    return ca.vertcat(*out)


def paper_lambda_sx(q, dq, ddq):
    """Λ(θ, θ̇, θ̈) of Eq. 9, (2, 9) SX, the closed form of :func:`pidac.models.paper_arm.regressor_into`."""
    c2, s2, c12 = ca.cos(q[1]), ca.sin(q[1]), ca.cos(q[0] + q[1])
    z = ca.SX(0)
    r0 = [ddq[0], ddq[0] + ddq[1], c2 * ddq[0] + 0.5 * c2 * ddq[1] - 0.5 * dq[1] * (2.0 * dq[0] + dq[1]) * s2,
          dq[0], ca.sign(dq[0]), z, z, ca.cos(q[0]), c12]
    r1 = [z, ddq[0] + ddq[1], 0.5 * c2 * ddq[0] + 0.5 * dq[0] * dq[0] * s2, z, z, dq[1], ca.sign(dq[1]), z, c12]
    return ca.vertcat(ca.horzcat(*r0), ca.horzcat(*r1))


def paper_inertia_sx(q, J):
    """M(θ; J) of Eq. 6, (2, 2) SX, the closed form of :func:`pidac.models.paper_arm.inertia_into`."""
    c2 = ca.cos(q[1])
    m12 = J[1] + 0.5 * J[2] * c2
    return ca.vertcat(ca.horzcat(J[0] + J[1] + J[2] * c2, m12), ca.horzcat(m12, J[1]))


# ---- forward dynamics: the articulated-body algorithm (Featherstone 2008, Table 7.1)
def _xform(R, p):
    """The 6x6 motion transform ⁱX_λ (Pinocchio's (v, ω) order) of the placement (R, p) of i in λ:
    [[Rᵀ, -Rᵀ[p]×], [0, Rᵀ]]."""
    RT = ca.SX(3, 3)
    for r in range(3):
        for c in range(3):
            RT[r, c] = R[c][r]
    px = ca.SX(3, 3)
    px[0, 1], px[0, 2], px[1, 0], px[1, 2], px[2, 0], px[2, 1] = -p[2], p[1], p[2], -p[0], -p[1], p[0]
    X = ca.SX(6, 6)
    X[0:3, 0:3] = RT
    X[0:3, 3:6] = -ca.mtimes(RT, px)
    X[3:6, 3:6] = RT
    return X


def _spatial_inertia_sx(phi):
    """S(φ) (6x6 SX, (v, ω) order): [[m 1, -[h]×], [[h]×, I_o]]."""
    m, h = phi[0], phi[1:4]
    hx = ca.SX(3, 3)
    hx[0, 1], hx[0, 2], hx[1, 0], hx[1, 2], hx[2, 0], hx[2, 1] = -h[2], h[1], h[2], -h[0], -h[1], h[0]
    I = ca.SX(3, 3)
    I[0, 0], I[1, 1], I[2, 2] = phi[4], phi[6], phi[9]
    I[0, 1] = I[1, 0] = phi[5]
    I[0, 2] = I[2, 0] = phi[7]
    I[1, 2] = I[2, 1] = phi[8]
    S = ca.SX(6, 6)
    S[0:3, 0:3] = m * ca.SX.eye(3)
    S[0:3, 3:6] = -hx
    S[3:6, 0:3] = hx
    S[3:6, 3:6] = I
    return S


def _crm(v):
    """v× for a motion v = (v, ω) (6x6): [[ω×, v×], [0, ω×]]."""
    def sk(a):
        S = ca.SX(3, 3)
        S[0, 1], S[0, 2], S[1, 0], S[1, 2], S[2, 0], S[2, 1] = -a[2], a[1], a[2], -a[0], -a[1], a[0]
        return S
    C = ca.SX(6, 6)
    C[0:3, 0:3] = sk(v[3:6])
    C[0:3, 3:6] = sk(v[0:3])
    C[3:6, 3:6] = sk(v[3:6])
    return C


def aba_sx(chain, gravity, q, dq, tau, phi, armature):
    """q̈ = FD(q, q̇, τ; φ, I_a) by the articulated-body algorithm, SX (n,): the joint space
    inertia includes the rotor inertia I_a on its diagonal (D_i = s_iᵀ U_i + I_a,i, as
    Pinocchio's ``aba`` with ``model.armature``). ``gravity`` (3,) [m/s²] floats."""
    n = len(chain)
    X, S, v, c, IA, pA = [], [], [], [], [], []
    for i, jk in enumerate(chain):
        R, p = _placement(jk, q[i])
        Xi = _xform(R, p)
        s = ca.SX(6, 1)
        if jk.revolute:
            s[3:6] = ca.DM(jk.axis)
        else:
            s[0:3] = ca.DM(jk.axis)
        vi = s * dq[i] if jk.parent < 0 else ca.mtimes(Xi, v[jk.parent]) + s * dq[i]
        ci = ca.mtimes(_crm(vi), s * dq[i])
        Ii = _spatial_inertia_sx(phi[10 * i:10 * i + 10])
        Iv = ca.mtimes(Ii, vi)
        # v ×* (I v) = -(v×)ᵀ I v
        pi = -ca.mtimes(_crm(vi).T, Iv)
        X.append(Xi)
        S.append(s)
        v.append(vi)
        c.append(ci)
        IA.append(Ii)
        pA.append(pi)
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i] = ca.mtimes(IA[i], S[i])
        D[i] = ca.mtimes(S[i].T, U[i]) + armature[i]
        u[i] = tau[i] - ca.mtimes(S[i].T, pA[i])
        par = chain[i].parent
        if par >= 0:
            Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
            pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * (u[i] / D[i])
            IA[par] = IA[par] + ca.mtimes(ca.mtimes(X[i].T, Ia), X[i])
            pA[par] = pA[par] + ca.mtimes(X[i].T, pa)
    a, ddq = [None] * n, [None] * n
    a0 = ca.SX(6, 1)
    a0[0:3] = ca.DM([-float(g) for g in gravity])
    for i, jk in enumerate(chain):
        ap = ca.mtimes(X[i], a0 if jk.parent < 0 else a[jk.parent]) + c[i]
        ddq[i] = (u[i] - ca.mtimes(U[i].T, ap)) / D[i]
        a[i] = ap + S[i] * ddq[i]
    return ca.vertcat(*ddq)
