"""One place that decides how kernels are compiled.

Every hot kernel in pidac is decorated with :func:`njit` from here: numba's
``njit(cache=True)``, so compiled code is reused between runs. With
``NUMBA_DISABLE_JIT=1`` numba turns the decorator into a no-op and the very same
source runs as plain Python (the readable path the tests compare against).

Cache safety: numba keys a cached function on its own source file only, but the closed loop
inlines kernels from other modules (the controller, the blocks). After an edit of, say,
``controller.py`` the cached loop would silently run the old controller. So the cache lives
in a folder named by a hash of the sources of every package that holds kernels
(:data:`KERNEL_PACKAGES`): any change to any of them compiles afresh. The base folder is ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/pidac/numba``
(``~/.cache/pidac/numba``); folders of other source versions unused for a day are pruned.

No global side effect: numba picks a function's cache folder from ``numba.config.CACHE_DIR``
when the function is decorated, so :func:`njit` sets it only for that moment and puts the
previous value back. Other code in the process keeps numba's configuration as it was.
"""
from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numba

__all__ = ["njit", "JIT_DISABLED", "CACHE_DIR", "compiled_entry", "borrowed", "carve"]

JIT_DISABLED = bool(numba.config.DISABLE_JIT)


#: the parts of pidac that hold compiled kernels (an edit elsewhere needs no recompile)
KERNEL_PACKAGES = ("models", "blocks", "control", "plants", "sim", "codegen")


def _source_hash() -> str:
    h = hashlib.sha1()
    here = Path(__file__).parent
    files = [here / "_jit.py", here / "params.py", here / "flags.py"]
    for pkg in KERNEL_PACKAGES:
        files += sorted((here / pkg).rglob("*.py"))
    for f in files:
        h.update(str(f.relative_to(here)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "pidac", "numba")
    name = "src-" + _source_hash()
    for root in (base, os.path.join(tempfile.gettempdir(), f"pidac-numba-{os.getuid()}")):
        path = os.path.join(root, name)
        try:
            os.makedirs(path, exist_ok=True)
            if os.access(path, os.W_OK):
                os.utime(path)                          # in use: not pruned by another version
                for old in Path(root).glob("src-*"):   # other versions, unused for a day
                    if old.name != name and time.time() - old.stat().st_mtime > 86400:
                        shutil.rmtree(old, ignore_errors=True)
                return path
        except OSError:
            continue
    return ""


CACHE_DIR = _cache_dir()


def _decorate(fn, kw):
    if not kw.get("cache"):
        return numba.njit(fn, **kw)
    old = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR      # read once, by the dispatcher's cache locator
    try:
        return numba.njit(fn, **kw)
    finally:
        numba.config.CACHE_DIR = old


def njit(fn=None, **kw):
    """``numba.njit`` with ``cache=True``, ``fastmath=False`` (bit-reproducible) and NumPy's error
    model (x/0 gives inf/NaN as in IEEE arithmetic, which the callers check, instead of a branch
    per division that raises)."""
    kw.setdefault("cache", bool(CACHE_DIR))
    kw.setdefault("fastmath", False)
    kw.setdefault("error_model", "numpy")   # IEEE results for x/0, no per-division branch
    if fn is None:
        return lambda f: _decorate(f, kw)
    return _decorate(fn, kw)


def compiled_entry(kernel, args):
    """The compiled function of ``kernel`` for these arguments' types, without the dispatcher's
    per-call type resolution (compiled or loaded from numba's cache once); the plain function
    when JIT is disabled. For thin classes that call one kernel many times from Python."""
    get = getattr(kernel, "get_overload", None)
    if get is None:
        return kernel
    sig = tuple(numba.typeof(a) for a in args)
    if sig not in kernel.overloads:
        kernel.compile(sig)
    return get(sig)


def _borrowed_python(x):
    return x


def _make_borrowed():
    """The compiled :func:`borrowed` (an intrinsic: it builds the array structs itself)."""
    from numba.core import types
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array

    def borrowable(ty) -> bool:
        if isinstance(ty, types.Array):
            return True
        return isinstance(ty, types.BaseTuple) and any(borrowable(t) for t in ty.types)

    def lower(context, builder, ty, val):
        if isinstance(ty, types.Array):
            src = make_array(ty)(context, builder, value=val)
            out = make_array(ty)(context, builder)
            populate_array(out, data=src.data, shape=src.shape, strides=src.strides,
                           itemsize=src.itemsize, meminfo=None)
            return out._getvalue()
        if isinstance(ty, types.BaseTuple) and borrowable(ty):
            items = [lower(context, builder, t, builder.extract_value(val, i)) for i, t in enumerate(ty.types)]
            return context.make_tuple(builder, ty, items)
        context.nrt.incref(builder, ty, val)        # returned as a new reference, like the rest
        return val

    @intrinsic
    def borrowed(typingctx, x):
        if not borrowable(x):
            return None
        return x(x), lambda context, builder, sig, args: lower(context, builder, sig.args[0], args[0])
    return borrowed


#: ``borrowed(x)`` in compiled code: the array ``x`` (or every array in the tuple or named tuple
#: ``x``, nested ones too) as a view that holds no reference to its memory, so that the views
#: taken of it (``wk[W.QM]``, a row of a state matrix) cost no reference count. numba counts
#: references to every view it makes with an atomic add and subtract (``NRT_incref`` and
#: ``NRT_decref``); a controller sample makes about a hundred views of its state rows, and on
#: the paper arm these counts were most of the sample's time. The contract: borrow only the
#: arguments of a compiled function (its caller holds them for the call), never an array the
#: function allocates (numba frees that after its last use, and the borrowed view would
#: dangle); a borrowed array is never returned, stored or boxed. Values and arithmetic are unchanged. With
#: ``NUMBA_DISABLE_JIT=1`` it is the identity.
borrowed = _borrowed_python if JIT_DISABLED else _make_borrowed()


def _carve_python(buf, start, shape):
    shape = tuple(int(s) for s in shape) if isinstance(shape, tuple) else (int(shape),)   # np.int64 offsets too
    return buf[int(start):int(start) + math.prod(shape)].reshape(shape)


def _make_carve():
    """The compiled :func:`carve` (an intrinsic: it builds the array struct itself)."""
    from numba.core import cgutils, types
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array

    @intrinsic
    def carve(typingctx, buf, start, shape):
        if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"
                and isinstance(start, types.Integer)):
            return None
        if isinstance(shape, types.Integer):
            nd = 1
        elif isinstance(shape, types.BaseTuple) and all(isinstance(t, types.Integer) for t in shape.types):
            nd = len(shape.types)
        else:
            return None
        ret = types.Array(buf.dtype, nd, "C", readonly=not buf.mutable, aligned=buf.aligned)

        def codegen(context, builder, sig, args):
            bty, sty, shty = sig.args
            intp = context.get_value_type(types.intp)
            if nd == 1 and isinstance(shty, types.Integer):
                dims = [context.cast(builder, args[2], shty, types.intp)]
            else:
                dims = [context.cast(builder, builder.extract_value(args[2], i), shty.types[i], types.intp)
                        for i in range(nd)]
            src = make_array(bty)(context, builder, value=args[0])
            data = builder.gep(src.data, [context.cast(builder, args[1], sty, types.intp)])
            itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(bty.dtype)))
            strides, acc = [None] * nd, itemsize
            for i in range(nd - 1, -1, -1):          # C order
                strides[i] = acc
                acc = builder.mul(acc, dims[i])
            out = make_array(ret)(context, builder)
            populate_array(out, data=data, shape=cgutils.pack_array(builder, dims, intp),
                           strides=cgutils.pack_array(builder, strides, intp), itemsize=itemsize, meminfo=None)
            return out._getvalue()
        return ret(buf, start, shape), codegen
    return carve


#: ``carve(buf, start, shape)`` in compiled code: the C-ordered array of ``shape`` (an int or a
#: tuple of ints) whose first element is ``buf[start]``, for a flat C-contiguous ``buf``, as a
#: borrowed view (:func:`borrowed`'s contract). It is ``buf[start:start + size].reshape(shape)``
#: without the slice's bounds arithmetic, numba's reshape helper call and the reference count:
#: the entry of ``Controller.step`` carves its twenty-odd arrays out of two buffers on every
#: call. Nothing is checked: the offsets must come from :func:`pidac.control.layout.flatten`.
#: With ``NUMBA_DISABLE_JIT=1`` it is that slice and reshape.
carve = _carve_python if JIT_DISABLED else _make_carve()
