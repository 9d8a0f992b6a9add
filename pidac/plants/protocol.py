"""The plant interface: what the closed loop needs of a simulated arm.

A plant holds the arm's continuous state and advances it by one sample period under a torque
held constant over the sample (zero-order hold), saturated at the actuator's limit. Units: SI.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Plant"]


@runtime_checkable
class Plant(Protocol):
    """A sampled arm: n joints, sample period dt [s]."""

    n: int
    dt: float
    t: float

    @property
    def q(self) -> np.ndarray:
        """Joint angles [rad] (a copy)."""
        ...

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s] (a copy)."""
        ...

    @property
    def true_model(self):
        """The arm as it is now (a RobotModel with the current payload)."""
        ...

    def reset(self, q0, dq0, t0: float = 0.0) -> None:
        """Start at rest or in motion at (q0, dq0) at time t0."""
        ...

    def step(self, tau) -> np.ndarray:
        """Hold ``tau`` [N m] (saturated) for one sample; returns the torque applied."""
        ...

    def set_payload(self, mass: float) -> None:
        """The payload is ``mass`` [kg] from now on."""
        ...
