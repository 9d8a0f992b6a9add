"""The standard parameters of a Pinocchio arm model: names, regressor, base parameters.

σ_s per body i is Pinocchio's φ_i = (m, m c, I_o about the joint frame) (:data:`INERTIAL_KEYS`),
then the viscous and Coulomb coefficients per joint, then (optionally) the rotor inertia:
Y_s(q, q̇, q̈) = [Y_pin | diag(q̇) | diag(sign q̇) | diag(q̈)] (:mod:`pidac.models.urdf_model`).
The base parameters come from :func:`pidac.models.base_params.numerical_base` over sampled
states; :func:`spatial_inertia` is Featherstone's 6x6 S(φ) (2008, Eq. 2.63).
"""
from __future__ import annotations

import numpy as np

from .base_params import BaseParameters, numerical_base, sample_states
from .urdf_common import pinocchio_module

__all__ = ["INERTIAL_KEYS", "build_base", "spatial_inertia", "standard_names", "standard_regressor"]

INERTIAL_KEYS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def _body_names(pin, model) -> list[str]:
    """Name of the first link moved by each joint (the joint's child link)."""
    out = []
    for j in range(1, model.njoints):
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        out.append(links[0] if links else model.names[j])
    return out


def standard_names(pin, model, identify_armature: bool) -> tuple[str, ...]:
    """Names of σ_s: ``<key>.<body>`` per body (:data:`INERTIAL_KEYS`), then ``fv.<joint>``,
    ``fc.<joint>`` (and ``Ia.<joint>``)."""
    names = [f"{k}.{b}" for b in _body_names(pin, model) for k in INERTIAL_KEYS]
    kinds = ("fv", "fc", "Ia") if identify_armature else ("fv", "fc")
    names += [f"{k}.{j}" for k in kinds for j in model.names[1:]]
    return tuple(names)


def standard_regressor(pin, model, data, n, ia: bool, q, dq, ddq) -> np.ndarray:
    """Y_s(q, q̇, q̈) of the module docstring, shape (n, 12n) or (n, 13n)."""
    out = np.zeros((n, (13 if ia else 12) * n))
    out[:, :10 * n] = pin.computeJointTorqueRegressor(model, data, q, dq, ddq)
    r = np.arange(n)
    out[r, 10 * n + r] = dq
    out[r, 11 * n + r] = np.sign(dq)
    if ia:
        out[r, 12 * n + r] = ddq
    return out


def build_base(model, identify_armature: bool, n_samples: int = 0, seed: int = 0) -> BaseParameters:
    """Base parameters of ``model`` (Pinocchio, gravity set) by :func:`numerical_base`."""
    pin = pinocchio_module()
    n = model.nv
    names = standard_names(pin, model, identify_armature)
    data = model.createData()
    prismatic = [model.joints[i].shortname().startswith("JointModelP") for i in range(1, model.njoints)]
    limits = np.column_stack([model.lowerPositionLimit, model.upperPositionLimit])
    ns = int(n_samples) if n_samples else 10 * len(names) // n + 20
    states = sample_states(n, ns, prismatic, limits, seed)
    return numerical_base(
        lambda q, dq, ddq: standard_regressor(pin, model, data, n, identify_armature, q, dq, ddq),
        names, states, groups={"inertial": np.arange(len(names)) < 10 * n})


def spatial_inertia(phi) -> np.ndarray:
    """S(φ) (6x6, Pinocchio's [linear; angular] order) of φ = (m, h, I_o): [[m 1, -[h]×], [[h]×, I_o]]."""
    m, h = phi[0], phi[1:4]
    I = np.array([[phi[4], phi[5], phi[7]], [phi[5], phi[6], phi[8]], [phi[7], phi[8], phi[9]]])
    hx = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
    S = np.zeros((6, 6))
    S[:3, :3] = m * np.eye(3)
    S[:3, 3:] = -hx
    S[3:, :3] = hx
    S[3:, 3:] = I
    return S
