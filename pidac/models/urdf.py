"""Any arm from a URDF: :func:`from_urdf` builds a :class:`~pidac.models.urdf_model.UrdfModel`.

The URDF is read by Pinocchio (``pin`` on PyPI; Carpentier et al., "The Pinocchio C++
library", SII 2019). What is read, besides links, joints and inertials:

* ``<dynamics damping="c_v" friction="c_c">``: viscous [N m s/rad] and Coulomb [N m]
  friction per joint (Pinocchio's ``model.damping`` and ``model.friction``);
* ``<limit lower upper effort velocity>``: position [rad or m], effort [N m or N] and
  velocity [rad/s or m/s] limits. An effort of 0 (urdfdom's value when absent) means no limit;
* ``continuous`` joints become revolute joints without position limits (Pinocchio models a
  continuous joint by (cos q, sin q), which the n-joint interface q ∈ Rⁿ does not have);
* ``<mimic>`` joints must be locked (Pinocchio and MuJoCo treat them differently).

Fixed joints merge their child links into the parent body (Pinocchio's parser), so each of the
n actuated joints carries one body of 10 inertial parameters. ``locked_joints`` are fixed at
the given position (0 when given by name only) with ``pinocchio.buildReducedModel``.

Bad input raises :class:`UrdfError` (a ValueError) with a one-line message, and nothing else is
printed (urdfdom's own messages on stderr are silenced). Checked besides the XML: masses finite
and >= 0; each rotational inertia zero (a point mass) or positive definite with principal
moments obeying the triangle inequality; one root link; a serial chain after locking (each
actuated joint the child of the one before); the payload frame and locked joints exist.

Use::

    from pidac.models.urdf import from_urdf
    from pidac.models.robots import robot                   # or the ready arms
    from pidac.plants.pinocchio import PinocchioPlant
    from pidac.plants.mujoco_urdf import MujocoUrdfPlant

    model = from_urdf("arm.urdf", payload_frame="tool0", payload_mass=0.5)   # or robot("panda")
    plant = PinocchioPlant(model, dt=2e-3, substeps=20, friction="tanh")     # or MujocoUrdfPlant
    plant.reset(q0)
    Y = model.regressor(q, dq, ddq)      # (n, p) in base parameters; model.params() the nominal σ
    sigma_ok = model.project(sigma_hat)  # M̂ ≻ 0: model.inertia(q, sigma_ok) (crba, fast)
    plant.set_payload(1.2)               # run-time payload change; plant.true_model is the truth
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np

from .urdf_common import UrdfError, pinocchio_module
from .urdf_model import UrdfModel
from .urdf_standard import build_base

__all__ = ["UrdfError", "from_urdf", "pinocchio_module"]

_BIG = 1e300  # stands for an infinite position limit in the text given to urdfdom


def _read(path) -> tuple[str, ET.Element]:
    """The file's text and its parsed XML root; UrdfError if absent or not well-formed."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise UrdfError(f"URDF file not found: {path}")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f"malformed URDF {path}: {exc}") from None
    if root.tag != "robot":
        raise UrdfError(f"malformed URDF {path}: root element is <{root.tag}>, not <robot>")
    return text, root


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _check_inertials(root: ET.Element, path) -> None:
    """Every link's mass finite and >= 0; every rotational inertia finite and physical: zero (a
    point mass or a massless frame) or positive definite with principal moments obeying the
    triangle inequality I_1 <= I_2 + I_3 (relative tolerance 1e-9)."""
    for link in root.iter("link"):
        name = link.get("name", "?")
        for mass in link.iter("mass"):
            m = _number(mass.get("value", "nan"))
            if not (math.isfinite(m) and m >= 0.0):
                raise UrdfError(f"URDF {path}: link '{name}' has mass {mass.get('value')!r}; "
                                f"a mass must be finite and >= 0")
        for inertia in link.iter("inertia"):
            for k, v in inertia.attrib.items():
                if not math.isfinite(_number(v)):
                    raise UrdfError(f"URDF {path}: link '{name}' has inertia {k}={v!r}")
            g = lambda k: _number(inertia.get(k, "0"))    # noqa: E731
            ev = np.linalg.eigvalsh(np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")],
                                              [g("ixz"), g("iyz"), g("izz")]]))
            if not np.any(ev):
                continue
            tol = 1e-9 * float(np.max(np.abs(ev)))
            if ev[0] <= 0.0:
                raise UrdfError(f"URDF {path}: link '{name}' has an inertia that is not positive definite "
                                f"(principal moments {', '.join(f'{e:.4g}' for e in ev)} kg m²)")
            if ev[2] > ev[0] + ev[1] + tol:
                raise UrdfError(f"URDF {path}: link '{name}' has an inertia that breaks the triangle "
                                f"inequality ({ev[2]:.4g} > {ev[0]:.4g} + {ev[1]:.4g} kg m²)")


def _check_tree(root: ET.Element, path) -> None:
    """One root link, and every link the child of at most one joint (urdfdom's own message for
    these is two lines on stderr)."""
    links = [str(lk.get("name")) for lk in root.findall("link")]
    parent_of: dict = {}
    for j in root.findall("joint"):      # top-level joints (a <transmission> names joints too)
        c = j.find("child")
        child = None if c is None else c.get("link")
        if child in parent_of:
            raise UrdfError(f"URDF {path}: link '{child}' is the child of two joints ('{parent_of[child]}', "
                            f"'{j.get('name')}'): not a tree")
        parent_of[child] = j.get("name")
    roots = [lk for lk in links if lk not in parent_of]
    if len(roots) > 1:
        raise UrdfError(f"URDF {path} has {len(roots)} root links ({', '.join(roots[:4])}"
                        f"{', ...' if len(roots) > 4 else ''}): not a serial chain")


def _check_chain(model, path) -> None:
    """Each actuated joint hangs from the one before it (Pinocchio numbers a tree depth first)."""
    for i in range(2, model.njoints):
        if model.parents[i] != i - 1:
            raise UrdfError(f"URDF {path}: joints '{model.names[i - 1]}' and '{model.names[i]}' are on "
                            f"different branches: not a serial chain (lock the joints of all but one branch)")


@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 sent to /dev/null (urdfdom writes its parse errors there from C++)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):     # stderr replaced (e.g. captured by a test)
        fd = 2
    sys.stderr.flush()
    saved = os.dup(fd)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)


def _continuous_to_revolute(root: ET.Element) -> list[str | None]:
    """Rewrite continuous joints as revolute ones with ±_BIG limits (in place); their names."""
    names = []
    for j in root.iter("joint"):
        if j.get("type") != "continuous":
            continue
        j.set("type", "revolute")
        lim = j.find("limit")
        if lim is None:
            lim = ET.SubElement(j, "limit")
        lim.set("lower", repr(-_BIG))
        lim.set("upper", repr(_BIG))
        lim.set("effort", lim.get("effort", "0"))
        lim.set("velocity", lim.get("velocity", "0"))
        names.append(j.get("name"))
    return names


def _build(pin, root: ET.Element, path):
    try:
        with _quiet_stderr():
            return pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    except (ValueError, RuntimeError) as exc:
        raise UrdfError(f"malformed URDF {path}: {str(exc).splitlines()[0]}") from None


def _lock(pin, model, locked_joints, mimic: set, path):
    """The model with ``locked_joints`` fixed; also the {name: position} actually locked."""
    if isinstance(locked_joints, str):
        locked_joints = (locked_joints,)
    pos = dict(locked_joints) if isinstance(locked_joints, Mapping) else {n: 0.0 for n in locked_joints}
    q_ref = pin.neutral(model)
    ids = []
    for name, value in pos.items():
        if not model.existJointName(name):
            raise UrdfError(f"locked joint '{name}' is not a joint of {path}; joints: "
                            f"{', '.join(model.names[1:])}")
        jid = model.getJointId(name)
        jm = model.joints[jid]
        if jm.nq != 1:
            raise UrdfError(f"locked joint '{name}' has {jm.nq} coordinates; only 1-DoF joints can be locked")
        if not math.isfinite(float(value)):
            raise UrdfError(f"locked joint '{name}': position must be finite, got {value}")
        q_ref[jm.idx_q] = float(value)
        ids.append(jid)
    unlocked_mimic = sorted(mimic - set(pos))
    if unlocked_mimic:
        raise UrdfError(f"URDF {path}: joint '{unlocked_mimic[0]}' is a <mimic> joint; lock it "
                        f"(locked_joints) - mimic joints are not modelled")
    try:
        reduced = pin.buildReducedModel(model, ids, q_ref) if ids else model
    except (ValueError, RuntimeError) as exc:      # e.g. a joint and a link of the same name
        raise UrdfError(f"URDF {path}: Pinocchio cannot lock {', '.join(pos)}: "
                        f"{str(exc).splitlines()[0]}") from None
    return reduced, {k: float(v) for k, v in pos.items()}


def _vector(x, n, what, *, lo=0.0):
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < lo):
        raise UrdfError(f"{what} must be {n} finite values >= {lo}, got {x!r}")
    return a


def _payload_inertia(g) -> np.ndarray:
    """Inertia per kg of payload about its centre of mass, 3x3 [m²] (from 3 or 3x3 values)."""
    if g is None:
        return np.zeros((3, 3))
    a = np.asarray(g, dtype=float)
    G = np.diag(a) if a.shape == (3,) else a
    if G.shape != (3, 3) or not np.all(np.isfinite(G)) or not np.allclose(G, G.T, atol=0.0):
        raise UrdfError(f"payload_inertia must be 3 principal values or a symmetric 3x3 [m²], got {g!r}")
    ev = np.linalg.eigvalsh(G)
    if ev[0] < 0 or ev[2] > ev[0] + ev[1] + 1e-12 * max(ev[2], 1e-300):
        raise UrdfError(f"payload_inertia {g!r} is not a physical inertia (needs >= 0 and the triangle inequality)")
    return G


def from_urdf(path, *, payload_frame: str | None = None, payload_mass: float = 0.0,
              locked_joints=(), gravity=(0.0, 0.0, -9.81), payload_inertia=None,
              armature=None, identify_armature: bool = True, n_samples: int = 0, seed: int = 0):
    """A frozen :class:`~pidac.models.urdf_model.UrdfModel` (implements RobotModel) of a URDF arm.

    Parameters: ``payload_frame``, a frame (link) name carrying a point mass ``payload_mass``
    [kg] at its origin, optionally with ``payload_inertia`` per kg [m²] about that point (3
    principal values or 3x3, in the frame's axes: a body of fixed shape, so σ stays affine in
    the mass); ``locked_joints``, names (locked at 0) or {name: position}; ``gravity`` [m/s²]
    in the base frame; ``armature``, rotor inertia per joint [kg m²] (the URDF has none;
    default 0); ``identify_armature``: whether the armature is among the parameters (then
    :attr:`UrdfModel.armature` is 0); ``n_samples`` random states for the base parameters
    (0: 10·p / n + 20), ``seed`` their seed. See the module docstring for what is read.
    """
    pin = pinocchio_module()
    path = os.path.abspath(os.fspath(path))
    _, root = _read(path)
    _check_inertials(root, path)
    _check_tree(root, path)
    mimic = {j.get("name") for j in root.iter("joint") if j.find("mimic") is not None}
    continuous = _continuous_to_revolute(root)
    full = _build(pin, root, path)
    model, locked = _lock(pin, full, locked_joints, mimic, path)
    if model.nv == 0:
        raise UrdfError(f"URDF {path} has no actuated joint (after locking {sorted(locked) or 'none'})")
    for i in range(1, model.njoints):
        if model.joints[i].nq != 1 or model.joints[i].nv != 1:
            raise UrdfError(f"URDF {path}: joint '{model.names[i]}' ({model.joints[i].shortname()}) "
                            f"is not a 1-DoF revolute/prismatic joint")
    _check_chain(model, path)
    for i, name in enumerate(model.names[1:]):
        if name in continuous:
            model.lowerPositionLimit[i] = -math.inf
            model.upperPositionLimit[i] = math.inf
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise UrdfError(f"gravity must be 3 finite values [m/s²], got {gravity!r}")
    model.gravity = pin.Motion(g, np.zeros(3))
    n = model.nv
    model.armature = _vector(model.armature if armature is None else armature, n, "armature")
    eff = np.array(model.effortLimit, dtype=float)
    model.effortLimit = np.where(eff > 0, eff, math.inf)
    vel = np.array(model.velocityLimit, dtype=float)
    model.velocityLimit = np.where(vel > 0, vel, math.inf)
    if not (isinstance(payload_mass, (int, float)) and math.isfinite(payload_mass) and payload_mass >= 0):
        raise UrdfError(f"payload_mass must be finite and >= 0 [kg], got {payload_mass!r}")
    G = _payload_inertia(payload_inertia)
    if payload_frame is None:
        if payload_mass != 0.0:
            raise UrdfError("payload_mass given without payload_frame")
        frame = None
    else:
        if not model.existFrame(payload_frame):
            names = sorted({f.name for f in model.frames if f.type == pin.FrameType.BODY})
            raise UrdfError(f"payload_frame '{payload_frame}' is not a frame of {path}; links: {', '.join(names)}")
        frame = model.frames[model.getFrameId(payload_frame)]
        if frame.parentJoint == 0:
            raise UrdfError(f"payload_frame '{payload_frame}' is not moved by any joint")
    base = build_base(model, identify_armature, n_samples, seed)
    return UrdfModel(model, base=base, path=path, locked=locked, payload_frame=payload_frame,
                     payload_inertia=G, payload_mass=float(payload_mass),
                     identify_armature=identify_armature)
