"""The controller's fault and event flags (:class:`pidac.flags.Flag`), here for the controller's room."""
from __future__ import annotations

from ..flags import INPUT_FAULTS, Flag, describe_flags

__all__ = ["Flag", "INPUT_FAULTS", "describe_flags"]
