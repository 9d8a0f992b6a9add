"""The plant of a URDF arm by name: ``"native"`` (Pinocchio's ABA, RK4), ``"compiled"`` (the
same on the generated ABA) or ``"mujoco"``.

The two names are those of the scenario key ``[simulation] plant``; options are passed on
(``dt`` [s], ``substeps``, ``friction``, ``friction_eps`` [rad/s], ``torque_limit``, and for
MuJoCo ``integrator``).
"""
from __future__ import annotations

__all__ = ["make_urdf_plant", "URDF_PLANTS"]

URDF_PLANTS = ("native", "mujoco")


def make_urdf_plant(model, plant: str = "native", **options):
    """A :class:`~pidac.plants.pinocchio.PinocchioPlant` or a
    :class:`~pidac.plants.mujoco_urdf.MujocoUrdfPlant` of ``model`` (a UrdfModel), at rest at q = 0
    until ``reset``."""
    if plant == "native":
        from .pinocchio import PinocchioPlant
        return PinocchioPlant(model, **options)
    if plant == "compiled":             # the same equations on the generated ABA (pidac.codegen)
        from .compiled_urdf import CompiledUrdfPlant
        return CompiledUrdfPlant(model, **options)
    if plant == "mujoco":
        from .mujoco_urdf import MujocoUrdfPlant
        return MujocoUrdfPlant(model, **options)
    raise ValueError(f"unknown plant {plant!r} for a URDF arm; choose from {URDF_PLANTS}")
