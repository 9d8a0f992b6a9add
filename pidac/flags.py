"""Fault and event flags raised by a controller sample: one :class:`enum.IntFlag` used everywhere.

A sample's flags are the OR of the events it saw. The compiled kernels return plain integers
with these bit values (module constants taken from :class:`Flag`, so there is one definition);
Python code sees :class:`Flag`. It lives at the top of the package because blocks (the
identifier) and the controller both raise flags.
"""
from __future__ import annotations

import enum

__all__ = ["Flag", "INPUT_FAULTS", "describe_flags"]


class Flag(enum.IntFlag):
    """Bits of a controller sample's flags."""
    NONE = 0
    NONFINITE_INPUT = 1      #: a NaN/inf reading: the previous torque is held
    GLITCH = 2               #: a jump above ``glitch_threshold`` or a reading outside ``angle_limit``: held
    MHAT_NOT_PD = 4          #: M̂ from the estimates was not positive definite (fallback used)
    SATURATED = 8            #: the torque hit the controller's ``torque_limit``
    NONFINITE_OUTPUT = 16    #: the computed torque was not finite: the previous one is held
    COVARIANCE_RESET = 32    #: change detection reset the identifier's covariance
    DROPPED_SAMPLE = 64      #: the sample was dropped (loop fault): the actuator kept its command
    RESYNC = 128             #: a persistent jump was accepted as the new level; differentiators restarted
    IDENTIFIER_RESTART = 256  #: a non-finite identifier update: restarted at σ0, P0
    LAW_ESTIMATE_RESET = 512  #: a baseline law's own estimate was reset or its update skipped (INDI: Ĝ
                              #: non-finite or singular, back to G0; Slotine-Li: a non-finite σ̂ update)
    LAW_PROJECTED = 1024     #: Slotine-Li: a parameter estimate was clamped to its projection box
    STALE = 2048             #: the reading has not changed for longer than the motion allows (``stale_counts``):
                             #: the angle is predicted, the identifier pauses (not in the paper)
    STALE_LIMIT = 4096       #: stale for longer than ``stale_limit``: the safe output (``stale_action``)


#: bits that mean a bad signal or a lost sample (not saturation, resets or the M̂ fallback)
INPUT_FAULTS = (Flag.NONFINITE_INPUT | Flag.GLITCH | Flag.NONFINITE_OUTPUT | Flag.DROPPED_SAMPLE
                | Flag.RESYNC | Flag.STALE | Flag.STALE_LIMIT)


def describe_flags(flags: int) -> list[str]:
    """The names (lower case) of the bits set in ``flags``, in bit order."""
    return [f.name.lower() for f in Flag if f.value and int(flags) & f.value]  # type: ignore[union-attr]
