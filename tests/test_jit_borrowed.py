"""``pidac._jit.borrowed`` and ``carve``: views of an argument without reference counts, same values.

The views a borrowed array gives have no memory owner (a NULL meminfo, so numba's atomic
reference counts on them are skipped), they read and write the caller's memory, and tuples and
named tuples (nested, with members that are not arrays) are borrowed member by member. That the
controller and the loops give the same logs bit for bit with it is
``tests/sim/test_same_logs_as_before.py``'s check.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from pidac._jit import JIT_DISABLED, borrowed, carve, njit

pytestmark = pytest.mark.skipif(JIT_DISABLED, reason="borrowed is the identity without the JIT")


class _Pair(NamedTuple):
    a: np.ndarray
    b: np.ndarray


def _owner_probe():
    from numba.core import types
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array

    @intrinsic
    def has_owner(typingctx, a):
        def codegen(context, builder, sig, args):
            mi = make_array(a)(context, builder, value=args[0]).meminfo
            return builder.icmp_unsigned("!=", mi, mi.type(None))
        return types.boolean(a), codegen
    return has_owner


_has_owner = _owner_probe() if not JIT_DISABLED else None


@njit(cache=False)
def _owners(wk):
    b = borrowed(wk)
    return _has_owner(wk[1]), _has_owner(b[1]), _has_owner(b[1:, 0:2])


@njit(cache=False)
def _fill_rows(wk, tup):
    """Row r of wk ← r + the sum of the tuple's arrays, through views; returns the tuple's int."""
    pair, k, v = tup
    for r in range(wk.shape[0]):
        row = wk[r]
        for j in range(row.shape[0]):
            row[j] = r + pair.a[j] + pair.b[j] + v[j]
    return k


@njit(cache=False)
def _fill_rows_borrowed(wk, tup):
    return _fill_rows(borrowed(wk), borrowed(tup))


def test_views_of_a_borrowed_array_have_no_owner_and_others_do():
    own_plain, own_row, own_block = _owners(np.zeros((3, 4)))
    assert own_plain                 # numba counts references on an ordinary view
    assert not own_row and not own_block


def test_borrowed_arrays_and_tuples_read_and_write_the_callers_memory():
    rng = np.random.default_rng(3)
    pair = _Pair(rng.normal(size=4), rng.normal(size=4))
    v = rng.normal(size=4)
    want, got = np.zeros((5, 4)), np.zeros((5, 4))
    assert _fill_rows(want, (pair, 7, v)) == 7
    assert _fill_rows_borrowed(got, (pair, 7, v)) == 7
    assert np.array_equal(got, want)
    assert np.array_equal(got[2], 2 + pair.a + pair.b + v)


@njit(cache=False)
def _carved(buf):
    a = carve(buf, 3, 5)
    b = carve(buf, 8, (3, 4))
    c = carve(buf, 20, (2, 3, 2))
    b[1, 2] = -1.0                      # writes the caller's buffer
    return a.copy(), b.copy(), c.copy(), _has_owner(b)


def test_carve_is_slice_and_reshape_without_an_owner():
    buf = np.arange(40.0)
    a, b, c, owned = _carved(buf)
    want = np.arange(40.0)
    want[8 + 1 * 4 + 2] = -1.0
    assert np.array_equal(buf, want)
    assert np.array_equal(a, want[3:8])
    assert np.array_equal(b, want[8:20].reshape(3, 4))
    assert np.array_equal(c, want[20:32].reshape(2, 3, 2))
    assert not owned
