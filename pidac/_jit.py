"""One place that decides how kernels are compiled.

Every hot kernel in pidac is decorated with :func:`njit` from here: numba's
``njit(cache=True)``, so compiled code is reused between runs. With
``NUMBA_DISABLE_JIT=1`` numba turns the decorator into a no-op and the very same
source runs as plain Python (the readable path the tests compare against).
"""
from __future__ import annotations

import numba

__all__ = ["njit", "JIT_DISABLED"]

JIT_DISABLED = bool(numba.config.DISABLE_JIT)


def njit(fn=None, **kw):
    """``numba.njit`` with ``cache=True`` and ``fastmath=False`` (bit-reproducible)."""
    kw.setdefault("cache", True)
    kw.setdefault("fastmath", False)
    if fn is None:
        return lambda f: numba.njit(f, **kw)
    return numba.njit(fn, **kw)
