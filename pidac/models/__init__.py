"""Robot models: the interface (:class:`~pidac.models.protocol.RobotModel`) and its implementations.

- :class:`~pidac.models.paper_arm.ArmParams`: the paper's 2-link arm (Eq. 4-9, Table 1), compiled.
"""
from __future__ import annotations

from .paper_arm import ArmParams
from .protocol import RobotModel

__all__ = ["ArmParams", "RobotModel"]
