"""The compiled model library of an arm, built once per process and kept.

:func:`library_for` returns the :class:`~pidac.codegen.build.CompiledModel` of a model (a
URDF arm or the paper arm), or None with one notice line on stderr when it cannot be built (the
``codegen`` extra not installed, no C compiler): the caller then keeps the Python path. The
generated code depends on the kinematics, gravity, the base-parameter map, whether the
armature is identified and the known armature, not on the payload or any σ, so models that
differ only in payload share one library (the key of :func:`model_key`).
"""
from __future__ import annotations

import sys

import numpy as np

__all__ = ["library_for", "model_key", "plant_key", "plant_library_for", "unavailable_reason"]

_LIBS: dict = {}
_NOTICED: set = set()


def model_key(model) -> tuple:
    """What the generated code of ``model`` depends on (module docstring), hashable."""
    from ..models.paper_arm import ArmParams
    if isinstance(model, ArmParams):
        return ("paper", tuple(model.armature))
    return ("urdf", model.urdf_path, tuple(sorted(model.locked.items())), tuple(model.gravity_vector),
            bool(model.identify_armature), tuple(int(i) for i in model.base.independent),
            tuple(np.asarray(model.armature, float)), tuple(model.joint_names))


def unavailable_reason() -> str | None:
    """Why no library can be built in this process (a missing package), or None."""
    for mod in ("casadi", "cffi"):
        try:
            __import__(mod)
        except ImportError:
            return f"{mod} is not installed (pip install 'pidac[codegen]')"
    return None


def _notice(msg: str) -> None:
    if msg not in _NOTICED:
        _NOTICED.add(msg)
        print(f"pidac: notice: {msg}; the model runs on the Python path", file=sys.stderr)


def _memoized(key, functions: str, model, prefix: str):
    """The CompiledModel of ``pidac.codegen.functions.<functions>(model)`` under ``key`` (built and
    loaded once a process), or None with one notice where the codegen extra or a compiler is missing."""
    if key in _LIBS:
        return _LIBS[key]
    why = unavailable_reason()
    if why is not None:
        _notice(why)
        return None
    from .build import compile_and_load, find_compiler
    if find_compiler() is None:
        _notice("no C compiler found")
        _LIBS[key] = None
        return None
    from . import functions as fn          # imports casadi: only once it is known to be there
    lib = compile_and_load(getattr(fn, functions)(model), prefix)
    _LIBS[key] = lib
    return lib


def library_for(model):
    """The CompiledModel of ``model`` (memoized by :func:`model_key`), or None (one notice)."""
    key = model_key(model)
    return _memoized(key, "model_functions", model, "pidac_" + ("paper" if key[0] == "paper" else "urdf"))


def plant_key(model) -> tuple:
    """What the generated plant code of a UrdfModel depends on (not the payload mass)."""
    return model_key(model) + (model.payload_frame, tuple(np.asarray(model.payload_inertia, float).ravel()),
                               tuple(np.asarray(model.rotor_inertia, float)))


def plant_library_for(model):
    """The CompiledModel of :func:`pidac.codegen.functions.plant_functions` (memoized), or None."""
    return _memoized(("plant",) + plant_key(model), "plant_functions", model, "pidac_plant")
