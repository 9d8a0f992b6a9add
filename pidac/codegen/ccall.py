"""Calling a compiled model function from numba through its address.

``call3(address, a0, a1, a2, out)`` calls ``int f(const double*, const double*, const double*,
double*)`` at the integer ``address`` (:attr:`pidac.codegen.build.CompiledModel.addresses`) with
the data pointers of four contiguous float64 arrays, inside ``@njit`` code: no Python, no
allocation. The address is a run-time value, so kernels that use it compile once for every arm
and can be cached.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["call3"]


@intrinsic
def call3(typingctx, address, a0, a1, a2, out):
    """f(a0.data, a1.data, a2.data, out.data) for f at ``address`` (int64); returns f's int."""
    for a in (a0, a1, a2, out):
        if not isinstance(a, types.Array) or a.dtype != types.float64:
            return None
    if not isinstance(address, types.Integer):
        return None
    sig = types.int32(address, a0, a1, a2, out)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [dbl, dbl, dbl, dbl])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())
        ptrs = []
        for aty, val in zip(signature.args[1:], args[1:]):
            arr = context.make_array(aty)(context, builder, val)
            ptrs.append(builder.bitcast(arr.data, dbl))
        return builder.call(fptr, ptrs)

    return sig, codegen
