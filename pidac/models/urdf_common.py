"""What the URDF modules share: their error type and the Pinocchio import.

:mod:`pidac.models.urdf` (reading a URDF), :mod:`pidac.models.urdf_standard` (standard and base
parameters) and :mod:`pidac.models.urdf_model` (the model) all raise :class:`UrdfError` and
import Pinocchio through :func:`pinocchio_module`; kept here, below all three, so that their
imports go one way (urdf → urdf_model → urdf_standard → urdf_common).
"""
from __future__ import annotations

__all__ = ["UrdfError", "pinocchio_module"]


class UrdfError(ValueError):
    """A URDF, or an option of :func:`pidac.models.urdf.from_urdf`, that cannot give a model
    (one-line message)."""


def pinocchio_module():
    """``import pinocchio``, or an ImportError saying how to install it."""
    try:
        import pinocchio
    except ImportError as exc:  # pragma: no cover - exercised only without pin
        raise ImportError("Pinocchio is not installed: pip install 'pidac[urdf]' (PyPI 'pin')") from exc
    return pinocchio
