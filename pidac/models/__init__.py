"""Robot models: the interface (:class:`~pidac.models.protocol.RobotModel`) and its implementations.

- :class:`~pidac.models.paper_arm.ArmParams`: the paper's 2-link arm (Eq. 4-9, Table 1), compiled.
- :func:`from_urdf` (:mod:`pidac.models.urdf`): any arm from a URDF, with Pinocchio, in base
  parameters (:mod:`pidac.models.base_params`), physically consistent M̂
  (:mod:`pidac.models.consistent`).
- :func:`robot` (:mod:`pidac.models.robots`): the UR5 and the Panda of ``example-robot-data``.

Pinocchio is imported on first use of the URDF functions.
"""
from __future__ import annotations

from .paper_arm import ArmParams
from .protocol import RobotModel

__all__ = ["ArmParams", "RobotModel", "from_urdf", "robot"]


def from_urdf(path, **kw):
    """A model from a URDF file (see :func:`pidac.models.urdf.from_urdf`)."""
    from .urdf import from_urdf as _f
    return _f(path, **kw)


def robot(name: str, **kw):
    """A built-in robot, "ur5" or "panda" (see :func:`pidac.models.robots.robot`)."""
    from .robots import robot as _r
    return _r(name, **kw)
