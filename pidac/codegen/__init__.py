"""Code generation: symbolic models (CasADi), their C code, compiled and called from numba.

``model_functions(model)`` gives the CasADi Functions of an arm (:mod:`.functions`),
``generate_c`` their C source and ``compile_and_load`` a loaded library whose function
pointers compiled code calls (:mod:`.build`, :func:`.ccall.call3`). Needs the ``codegen``
extra (casadi, cffi) and, to compile, a C compiler.
"""
from __future__ import annotations

__all__ = ["model_functions", "generate_c", "compile_and_load", "ModelFunctions", "CompiledModel"]


def __getattr__(name):
    if name in ("model_functions", "ModelFunctions"):
        from . import functions
        return getattr(functions, name)
    if name in ("generate_c", "compile_and_load", "CompiledModel"):
        from . import build
        return getattr(build, name)
    raise AttributeError(name)
