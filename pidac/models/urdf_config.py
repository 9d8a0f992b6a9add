"""``[arm]`` for an arm described by a URDF: ``robot = "ur5" | "panda" | "paper"`` or ``urdf = "path"``.

:class:`UrdfArmConfig` is the frozen, validated description; :func:`urdf_model` builds the
:class:`~pidac.models.urdf_model.UrdfModel` it describes (Pinocchio; base parameters by pivoted
QR, :mod:`pidac.models.base_params`) once per distinct configuration (an LRU cache: building
a 7-joint model samples and factorises a stacked regressor). The scenario section
(:class:`pidac.sim.scenario.UrdfArm`) answers for that model, as the paper arm's section
answers for :class:`~pidac.models.paper_arm.ArmParams`: ``sc.arm.n``, ``sc.arm.runtime()``,
``sc.arm.with_payload(mp)``.

Keys (issue 11, item 6): ``robot`` (a ready arm, :data:`pidac.models.robots.ROBOTS`) or
``urdf`` (a file; in a scenario relative to the scenario file), ``payload_frame`` (default:
the robot's flange), ``mp`` [kg] the initial payload point mass at that frame,
``locked_joints`` / ``locked_positions``, ``gravity`` [m/s²], ``rotor_inertia`` [kg m²] per
joint (the URDF has none), ``identify_armature``, ``seed`` of the base-parameter states.

:func:`check_reference_limits` checks sampled θ_d, θ̇_d against the URDF's position and
velocity limits (issue 11, item 7) with a one-line message naming the joint.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..params import check, param

__all__ = ["ROBOT_CHOICES", "UrdfArmConfig", "check_posture", "check_reference_limits", "urdf_model"]

ROBOT_CHOICES = ("", "ur5", "panda", "paper")


@dataclass(frozen=True)
class UrdfArmConfig:
    """A URDF arm with its payload point (see the module docstring); SI units, frozen."""
    robot: str = param("", doc="a ready arm (example-robot-data's UR5 or Panda, or the paper's arm as a "
                       "URDF); '' = use urdf", choices=ROBOT_CHOICES, source="issue 11")
    urdf: str = param("", doc="path of a URDF file (relative to the scenario file); '' = use robot")
    payload_frame: str = param("", doc="frame (link) carrying the payload point mass; '' = the robot's "
                               "flange (none for a bare urdf)")
    mp: float = param(0.0, doc="initial payload, a point mass at payload_frame", unit="kg", ge=0, le=100)
    locked_joints: tuple[str, ...] | None = param(None, doc="joints fixed at locked_positions; None = the "
                                                  "robot's default (Panda: both fingers); [] = none",
                                                  empty=True)
    locked_positions: tuple[float, ...] | None = param(None, doc="positions of locked_joints; None = 0",
                                                       unit="rad or m", ge=-1e3, le=1e3, empty=True)
    gravity: tuple[float, float, float] = param((0.0, 0.0, -9.81), doc="gravity in the base frame",
                                                unit="m/s²", ge=-100, le=100)
    rotor_inertia: tuple[float, ...] | None = param(None, doc="rotor (armature) inertia per joint, not in "
                                                    "the URDF; None = 0", unit="kg m²", ge=0, le=100)
    identify_armature: bool = param(True, doc="the rotor inertia is among the identified parameters")
    seed: int = param(0, doc="seed of the random states that find the base parameters", ge=0)

    def __post_init__(self):
        for name in ("locked_joints", "locked_positions", "rotor_inertia", "gravity"):
            v = getattr(self, name)
            if isinstance(v, list):
                object.__setattr__(self, name, tuple(v))
        check(self, "arm.")
        if bool(self.robot) == bool(self.urdf):
            raise ValueError("give exactly one of robot = 'ur5' | 'panda' | 'paper' or urdf = 'file.urdf'")
        lj, lp = self.locked_joints, self.locked_positions
        if lp is not None and (lj is None or len(lp) != len(lj)):
            raise ValueError(f"arm.locked_positions needs one value per locked joint "
                             f"({0 if lj is None else len(lj)}), got {list(lp)}")
        urdf_model(self)        # a config exists only if its model can be built (cached)

    def options(self) -> dict:
        """The keyword arguments of :func:`pidac.models.urdf.from_urdf` (robot defaults applied)."""
        from .robots import ROBOTS
        opts = dict(ROBOTS[self.robot][1]) if self.robot else {}
        opts.pop("payload_mass", None)
        if self.payload_frame:
            opts["payload_frame"] = self.payload_frame
        if self.locked_joints is not None:
            pos = self.locked_positions or (0.0,) * len(self.locked_joints)
            opts["locked_joints"] = dict(zip(self.locked_joints, pos))
        opts.update(payload_mass=self.mp, gravity=self.gravity, armature=self.rotor_inertia,
                    identify_armature=self.identify_armature, seed=self.seed)
        return opts

    def path(self) -> str:
        """The URDF file: the robot's from example-robot-data, or ``urdf``."""
        from .robots import robot_urdf
        return robot_urdf(self.robot) if self.robot else self.urdf


@lru_cache(maxsize=16)
def urdf_model(cfg: UrdfArmConfig):
    """The :class:`~pidac.models.urdf_model.UrdfModel` of ``cfg`` (built once per configuration;
    a URDF edited on disk afterwards is not re-read in the same process). Raises UrdfError
    (a ValueError, one line) for a malformed URDF, no actuated joint, an unknown frame or joint."""
    from .urdf import UrdfError, from_urdf
    model = from_urdf(cfg.path(), **cfg.options())
    if cfg.rotor_inertia is not None and len(cfg.rotor_inertia) != model.n:
        raise UrdfError(f"arm.rotor_inertia needs one value per joint ({model.n}), got {list(cfg.rotor_inertia)}")
    return model


def check_reference_limits(model, q_d, dq_d, what: str = "reference") -> None:
    """ValueError (one line) if θ_d (N, n) leaves the URDF's position limits or |θ̇_d| (N, n)
    exceeds its velocity limits [rad, rad/s] on any joint (the first violation is named)."""
    lim, vel = model.position_limits, model.velocity_limit
    names = getattr(model, "joint_names", tuple(f"joint{j + 1}" for j in range(model.n)))
    lo, hi, vmax = q_d.min(axis=0), q_d.max(axis=0), np.abs(dq_d).max(axis=0)
    for j in range(model.n):
        tag = f"{what}: joint {j + 1} ({names[j]})"
        if lo[j] < lim[j, 0]:
            raise ValueError(f"{tag} goes to {lo[j]:.4g} rad, below its URDF lower limit {lim[j, 0]:.4g} rad")
        if hi[j] > lim[j, 1]:
            raise ValueError(f"{tag} goes to {hi[j]:.4g} rad, above its URDF upper limit {lim[j, 1]:.4g} rad")
        if vmax[j] > vel[j]:
            raise ValueError(f"{tag} moves at {vmax[j]:.4g} rad/s, above its URDF velocity limit "
                             f"{vel[j]:.4g} rad/s")


def check_posture(model, q, what: str = "simulation.initial_angle") -> None:
    """ValueError (one line) if posture q (n,) [rad or m] lies outside the URDF's position limits
    (the first joint outside is named)."""
    lim = model.position_limits
    names = getattr(model, "joint_names", tuple(f"joint{j + 1}" for j in range(model.n)))
    for j, v in enumerate(q):
        if not lim[j, 0] <= v <= lim[j, 1]:
            raise ValueError(f"{what}: joint {j + 1} ({names[j]}) at {v:.4g} rad is outside its URDF limits "
                             f"[{lim[j, 0]:.4g}, {lim[j, 1]:.4g}] rad")
