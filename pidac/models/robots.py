"""Ready arms: the UR5 and the Franka Panda of ``example-robot-data``, and the paper's arm.

``example-robot-data`` (PyPI, a cmeel wheel) has no Python module: its URDFs and meshes are
data files under ``cmeel.prefix/share/example-robot-data/robots/``, found here through the
installed distribution's file list (``importlib.metadata``).

=========  ===========================================  ======================  ===========
name       URDF                                         locked                  payload at
=========  ===========================================  ======================  ===========
``ur5``    ur_description/urdf/ur5_robot.urdf           -                       ``tool0`` (flange)
``panda``  panda_description/urdf/panda.urdf            both fingers (at 0 m)   ``panda_link8`` (flange)
``paper``  pidac/models/data/paper_arm.urdf (Table 1)   -                       ``payload`` (tip)
=========  ===========================================  ======================  ===========

The paper arm's default payload is Table 1's m_p = 0.100 kg; the others carry none (0 kg).
"""
from __future__ import annotations

import importlib.metadata
import os
from functools import lru_cache

from .urdf import UrdfError, from_urdf

__all__ = ["PAPER_ARM_URDF", "ROBOTS", "RobotDataMissing", "robot", "robot_urdf", "robots_dir"]

PAPER_ARM_URDF = os.path.join(os.path.dirname(__file__), "data", "paper_arm.urdf")
_ERD = "example-robot-data"
_PREFIX = "cmeel.prefix/share/example-robot-data/robots/"

#: name -> (URDF path relative to the robots folder, or None for the paper arm; from_urdf defaults)
ROBOTS: dict[str, tuple[str | None, dict]] = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", {"payload_frame": "tool0"}),
    "panda": ("panda_description/urdf/panda.urdf",
              {"payload_frame": "panda_link8",
               "locked_joints": ("panda_finger_joint1", "panda_finger_joint2")}),
    "paper": (None, {"payload_frame": "payload", "payload_mass": 0.100}),
}


class RobotDataMissing(UrdfError):
    """example-robot-data is not installed (a ValueError, so the CLI answers in one line)."""


@lru_cache(maxsize=1)
def robots_dir() -> str:
    """The folder of example-robot-data's robots [path]; RobotDataMissing if not installed."""
    try:
        dist = importlib.metadata.distribution(_ERD)
    except importlib.metadata.PackageNotFoundError:
        raise RobotDataMissing(f"{_ERD} is not installed: pip install 'pidac[urdf]'") from None
    for f in dist.files or ():
        s = str(f).replace("\\", "/")
        if s.startswith(_PREFIX):
            return str(dist.locate_file(_PREFIX))
    raise RobotDataMissing(f"{_ERD} {dist.version} has no {_PREFIX} folder")


def robot_urdf(name: str) -> str:
    """Path of the URDF of a ready arm (:data:`ROBOTS`)."""
    if name not in ROBOTS:
        raise UrdfError(f"unknown robot {name!r}; choose from {sorted(ROBOTS)}")
    rel = ROBOTS[name][0]
    if rel is None:
        return PAPER_ARM_URDF
    path = os.path.join(robots_dir(), rel)
    if not os.path.isfile(path):
        raise RobotDataMissing(f"{_ERD} has no {rel}")
    return path


def robot(name: str, **options):
    """The model of a ready arm: :func:`~pidac.models.urdf.from_urdf` with the table's defaults
    (``options`` override them, e.g. ``robot("panda", payload_mass=1.0)``)."""
    path = robot_urdf(name)
    return from_urdf(path, **{**ROBOTS[name][1], **options})
