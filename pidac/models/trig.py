"""``sincos(x) -> (sin x, cos x)`` for compiled kernels: one call to the C library's ``sincos``.

The compiler pairs ``math.sin(x)`` and ``math.cos(x)`` into one ``sincos`` call only when both
stay in one basic block; an option's branch in between (the plant's ``angle_sum``) splits the
pair, and the derivative of the paper arm's plant, called 80 times per sample, then paid for a
``sin`` and a ``cos`` of θ2 on top of θ1's ``sincos``. This asks for the pair explicitly.

The values are those of ``math.sin`` and ``math.cos``: glibc computes all three with the same
routines, and the compiler already turns such pairs into this very call. Where the C library
has no ``sincos`` (not glibc, musl or BSD's), it is the two calls.
"""
from __future__ import annotations

import ctypes
import math

from .._jit import JIT_DISABLED, njit

__all__ = ["sincos"]


def _has_sincos() -> bool:
    try:
        return hasattr(ctypes.CDLL(None), "sincos")
    except (OSError, TypeError):        # TypeError: Windows has no CDLL(None)
        return False


@njit(inline="always")
def _two_calls(x):
    return math.sin(x), math.cos(x)


def _make_sincos():
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def sincos(typingctx, x):
        if not isinstance(x, types.Float):
            return None
        sig = types.UniTuple(types.float64, 2)(types.float64)

        def codegen(context, builder, sig_, args):
            d = ir.DoubleType()
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [d, d.as_pointer(),
                                                                                             d.as_pointer()]),
                                                "sincos")
            s, c = cgutils.alloca_once(builder, d), cgutils.alloca_once(builder, d)
            builder.call(fn, [context.cast(builder, args[0], sig_.args[0], types.float64), s, c])
            return context.make_tuple(builder, sig_.return_type, [builder.load(s), builder.load(c)])
        return sig, codegen
    return sincos


sincos = _two_calls if JIT_DISABLED or not _has_sincos() else _make_sincos()
sincos.__doc__ = """``(sin x, cos x)`` of a float x [rad], in compiled code one ``sincos`` call of the C
library (the module docstring); the same values as ``math.sin(x), math.cos(x)``."""
