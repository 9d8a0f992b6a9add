"""The model functions of an arm as CasADi Functions: what compiled code and the C export call.

:func:`model_functions` builds, from :mod:`pidac.codegen.symbolic`, a frozen
:class:`ModelFunctions` of ``casadi.Function`` objects with n joints and p base parameters:

=========  ======================  ========  ===============================================
name       inputs                  output    what
=========  ======================  ========  ===============================================
``Y``      q, q̇, q̈  (n,) each      (n, p)    base regressor, Y σ = M q̈ + h (model's ``regressor``)
``Ys``     q, q̇                    (n, p)    gravity and Coulomb columns (``static_regressor``)
``Yd``     q, q̇, q̈                 (n, p)    Y - Ys (``dynamic_regressor``)
``Yg``     q                       (n, p)    gravity regressor Y(q, 0, 0), g = Yg σ
``M``      q, σ (p,)               (n, n)    M(q; σ) + diag(armature): the whole mass matrix the
                                             model knows (the known rotor inertia included)
``M0``     q, σ                    (n, n)    M(q; σ) as the model's ``inertia`` (no known armature)
``g``      q, σ                    (n,)      g(q; σ) [N m] as the model's ``gravity``
=========  ======================  ========  ===============================================

Units: q [rad or m], q̇ [/s], q̈ [/s²], σ in the model's base parameters (``param_names``),
torques [N m or N]. Every output is dense; matrices are column-major, as CasADi stores them
(the C code writes Y[i, k] at index i + n k). For a URDF arm σ_b enters through the standard
vector σ_s with σ_b on the independent entries and 0 elsewhere (``base.lift``), so M and g are
valid for any σ (physical or not), as :meth:`pidac.models.urdf_model.UrdfModel.inertia`.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from .symbolic import paper_inertia_sx, paper_lambda_sx, urdf_torque_sx

__all__ = ["ModelFunctions", "model_functions", "FUNCTION_NAMES"]

FUNCTION_NAMES = ("Y", "Ys", "Yd", "Yg", "M", "M0", "g")


@dataclass(frozen=True)
class ModelFunctions:
    """CasADi Functions of one arm (module docstring); ``n`` joints, ``p`` base parameters,
    ``param_names`` their order, ``kind`` ``"urdf"`` or ``"paper"``."""

    Y: ca.Function
    Ys: ca.Function
    Yd: ca.Function
    Yg: ca.Function
    M: ca.Function
    M0: ca.Function
    g: ca.Function
    n: int
    p: int
    param_names: tuple
    kind: str

    def functions(self) -> dict:
        """{name: casadi.Function} in :data:`FUNCTION_NAMES` order."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name in FUNCTION_NAMES}


def _lift(model, sigma_b):
    """σ_s (SX) with σ_b on the model's independent entries and 0 elsewhere."""
    ind = [int(i) for i in model.base.independent]
    pos = {k: b for b, k in enumerate(ind)}
    zero = ca.SX(0)
    return ca.vertcat(*[sigma_b[pos[k]] if k in pos else zero for k in range(len(model.standard_names))])


def _function(name, ins, names, out):
    return ca.Function(name, ins, [ca.densify(out)], names, [name])


def _urdf(model) -> ModelFunctions:
    n, p = model.n, model.base.rank
    q, dq, ddq = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
    sig = ca.SX.sym("sigma", p)
    sig_s = ca.SX.sym("sigma_s", len(model.standard_names))
    z = ca.SX.zeros(n)
    ind = [int(i) for i in model.base.independent]

    def reg(expr):       # τ_s is linear in σ_s: its Jacobian is Y_s; the base columns are Y_b
        return ca.jacobian(expr, sig_s)[:, ind]

    Y = reg(urdf_torque_sx(model, q, dq, ddq, sig_s))
    Ys = reg(urdf_torque_sx(model, q, z, z, sig_s, coulomb=dq))
    Yd = reg(urdf_torque_sx(model, q, dq, ddq, sig_s, gravity=False, coulomb=False))
    Yg = reg(urdf_torque_sx(model, q, z, z, sig_s, coulomb=False))
    lifted = _lift(model, sig)
    M0 = ca.jacobian(urdf_torque_sx(model, q, z, ddq, lifted, gravity=False, coulomb=False), ddq)
    M0 = 0.5 * (M0 + M0.T)            # exactly symmetric, as the model's inertia
    M = M0 + ca.diag(ca.DM(np.asarray(model.armature, float)))
    g = urdf_torque_sx(model, q, z, z, lifted, coulomb=False)
    return _pack(model, q, dq, ddq, sig, Y, Ys, Yd, Yg, M, M0, g, "urdf")


def _paper(arm) -> ModelFunctions:
    q, dq, ddq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("ddq", 2)
    sig = ca.SX.sym("sigma", 9)
    z = ca.SX.zeros(2)
    Y = paper_lambda_sx(q, dq, ddq)
    Ys = paper_lambda_sx(q, dq, z)
    Ys[:, [0, 1, 2, 3, 5]] = 0           # the columns that depend on θ and sgn θ̇ only stay
    Yd = Y - Ys
    Yg = paper_lambda_sx(q, z, z)
    M0 = paper_inertia_sx(q, sig)
    M = M0 + ca.diag(ca.DM(np.asarray(arm.armature, float)))
    g = ca.mtimes(Yg, sig)
    return _pack(arm, q, dq, ddq, sig, Y, Ys, Yd, Yg, M, M0, g, "paper")


def _pack(model, q, dq, ddq, sig, Y, Ys, Yd, Yg, M, M0, g, kind) -> ModelFunctions:
    f = {
        "Y": _function("Y", [q, dq, ddq], ["q", "dq", "ddq"], Y),
        "Ys": _function("Ys", [q, dq], ["q", "dq"], Ys),
        "Yd": _function("Yd", [q, dq, ddq], ["q", "dq", "ddq"], Yd),
        "Yg": _function("Yg", [q], ["q"], Yg),
        "M": _function("M", [q, sig], ["q", "sigma"], M),
        "M0": _function("M0", [q, sig], ["q", "sigma"], M0),
        "g": _function("g", [q, sig], ["q", "sigma"], g),
    }
    return ModelFunctions(**f, n=int(model.n), p=int(sig.numel()), param_names=tuple(model.param_names), kind=kind)


def model_functions(model) -> ModelFunctions:
    """The :class:`ModelFunctions` of a UrdfModel or of the paper's ArmParams."""
    from ..models.paper_arm import ArmParams
    if isinstance(model, ArmParams):
        return _paper(model)
    if hasattr(model, "base") and hasattr(model, "_arm"):
        return _urdf(model)
    raise TypeError(f"no symbolic model for {type(model).__name__}: a UrdfModel or ArmParams is needed")


@dataclass(frozen=True)
class PlantFunctions:
    """The forward dynamics of a URDF arm's plant: ``fd(x, τ, m_p) -> q̈`` (n,) with x = [q; q̇]
    (2n,), τ the torque given to the ABA [N m] (n,) and m_p (1,) the payload [kg] at the
    model's payload frame: Featherstone's articulated-body algorithm
    (:func:`pidac.codegen.symbolic.aba_sx`) on the URDF's inertias plus m_p times the payload's
    direction (σ is affine in m_p), with the true rotor inertia on the diagonal. The inertias
    are constants of the code, so only the payload's body carries symbols (about half the
    operations of symbolic inertias)."""

    fd: ca.Function
    n: int

    def functions(self) -> dict:
        """{name: casadi.Function}."""
        return {"fd": self.fd}


def plant_functions(model) -> PlantFunctions:
    """The :class:`PlantFunctions` of a UrdfModel (its kinematics, gravity, inertias, payload
    frame and rotor inertia)."""
    from .symbolic import aba_sx, joint_chain
    n = model.n
    x, tau, mp = ca.SX.sym("x", 2 * n), ca.SX.sym("tau", n), ca.SX.sym("mp", 1)
    arm = model._arm
    phi0 = np.concatenate([np.asarray(arm.inertias[i].toDynamicParameters(), float) for i in range(1, n + 1)])
    d = np.asarray(model.payload_direction_standard(), float)[:10 * n]
    phi = [ca.SX(float(phi0[k])) + (mp[0] * float(d[k]) if d[k] != 0.0 else 0.0) for k in range(10 * n)]
    rotor = [float(r) for r in model.rotor_inertia]
    ddq = aba_sx(joint_chain(arm), model.gravity_vector, [x[i] for i in range(n)], [x[n + i] for i in range(n)],
                 [tau[i] for i in range(n)], ca.vertcat(*phi), rotor)
    return PlantFunctions(fd=ca.Function("fd", [x, tau, mp], [ca.densify(ddq)], ["x", "tau", "mp"], ["ddq"]), n=n)
