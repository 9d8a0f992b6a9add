"""C code of the model functions, compiled into a shared library and loaded, callable from numba.

:func:`generate_c` writes the CasADi Functions of a :class:`~pidac.codegen.functions.ModelFunctions`
as one dependency-free C file (``casadi.CodeGenerator``, options ``with_header`` and
``casadi_real``) plus, per function NAME, a fixed-signature wrapper

    int <prefix>_NAME_call(const real *a0, const real *a1, const real *a2, real *out)

that takes the inputs in order (unused ones may be any pointer) and writes the dense output
(column-major) with its work space on the stack: no allocation, no global state, thread-safe.

:func:`compile_and_load` compiles that source with the system C compiler (``gcc -O2 -fPIC
-shared -ffp-contract=off``, or ``$CC``) into a cache folder keyed by the SHA-256 of the source and flags
(``$PIDAC_CACHE_DIR``, default ``~/.cache/pidac/codegen``), loads it with cffi (ABI mode) and
returns a :class:`CompiledModel`: ``addresses`` the wrappers' function pointers as integers,
for :func:`pidac.codegen.ccall.call3` inside ``@njit`` code, and ``call(name, *inputs)`` from Python. With no C
compiler it returns None after one notice line on stderr, so the caller keeps the Python path.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass

import numpy as np

__all__ = ["CompiledModel", "compile_and_load", "generate_c", "find_compiler"]

# no -march=native, no fused multiply-add: the same bits on every x86-64 or ARM machine
_CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off")


def _wrapper(prefix: str, name: str, f, real: str) -> tuple[str, str]:
    """(declaration, definition) of the fixed-signature wrapper of casadi Function f."""
    sig = f"int {prefix}_{name}_call(const {real} *a0, const {real} *a1, const {real} *a2, {real} *out)"
    n_in, n_res = f.n_in(), f.n_out()
    body = [sig + " {",
            f"  const {real} *arg[{max(f.sz_arg(), 3)}] = {{0}};",
            f"  {real} *res[{max(f.sz_res(), 1)}] = {{0}};",
            f"  casadi_int iw[{max(f.sz_iw(), 1)}];",
            f"  {real} w[{max(f.sz_w(), 1)}];",
            "  const " + real + " *in[3] = {a0, a1, a2};",
            f"  for (int i = 0; i < {n_in}; ++i) arg[i] = in[i];",
            "  res[0] = out;",
            f"  (void) {n_res};",
            f"  return {prefix}_{name}(arg, res, iw, w, 0);",
            "}"]
    return sig + ";", "\n".join(body)


def generate_c(funcs, prefix: str, real: str = "double", *, cse: bool = True) -> dict:
    """{file name: text}: ``<prefix>.c`` and ``<prefix>.h`` with the functions of ``funcs``
    named ``<prefix>_<NAME>`` (CasADi's calling convention) and ``<prefix>_<NAME>_call``
    (module docstring). ``real``: ``"double"`` or ``"float"`` (casadi_real). ``cse``: common
    subexpressions merged before writing (smaller, faster code)."""
    import casadi as ca
    if real not in ("double", "float"):
        raise ValueError(f"real must be 'double' or 'float', got {real!r}")
    if not prefix.isidentifier():
        raise ValueError(f"prefix must be a C identifier, got {prefix!r}")
    opts = {"with_header": True, "casadi_real": real, "prefix": f"{prefix}_", "verbose": False}
    with tempfile.TemporaryDirectory() as tmp:
        cfile = f"{prefix}.c"
        cg = ca.CodeGenerator(cfile, opts)
        for name, f in funcs.functions().items():
            outs = f.call(f.sx_in())
            if cse:
                outs = [ca.cse(e) for e in outs]
            f = ca.Function(f"{prefix}_{name}", f.sx_in(), outs, f.name_in(), f.name_out())
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = open(os.path.join(tmp, cfile)).read()
        hdr = open(os.path.join(tmp, f"{prefix}.h")).read()
    decls, defs = zip(*[_wrapper(prefix, name, f, real) for name, f in funcs.functions().items()])
    src += "\n/* fixed-signature wrappers: inputs in order, dense column-major output, stack work space */\n"
    src += "\n\n".join(defs) + "\n"
    guard = hdr.rfind("#ifdef __cplusplus")
    extra = "\n".join(decls) + "\n\n"
    hdr = hdr[:guard] + extra + hdr[guard:] if guard > 0 else hdr + extra
    return {f"{prefix}.c": src, f"{prefix}.h": hdr}


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else gcc, cc or clang on the PATH, or None (the one lookup for the
    generated model code and the C export)."""
    for c in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if c and shutil.which(c):
            return shutil.which(c)
    return None


def cache_dir() -> str:
    """Where compiled libraries are kept: ``$PIDAC_CACHE_DIR`` or ``~/.cache/pidac/codegen``."""
    return os.environ.get("PIDAC_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "pidac", "codegen")


@dataclass(frozen=True)
class CompiledModel:
    """A loaded library of model functions (module docstring). ``addresses``: {NAME: int}
    function pointers of the wrappers; ``shapes``: {NAME: (rows, cols)} of each output;
    ``path``: the shared library; ``real``: its floating type."""

    lib: object
    ffi: object
    addresses: dict
    shapes: dict
    path: str
    real: str
    n: int
    p: int

    def call(self, name: str, *inputs) -> np.ndarray:
        """NAME(inputs) from Python (tests, checks): a new (rows, cols) array."""
        dt = np.float64 if self.real == "double" else np.float32
        args = [np.ascontiguousarray(np.asarray(a, dt)) for a in inputs]
        while len(args) < 3:
            args.append(np.zeros(1, dt))
        r, c = self.shapes[name]
        out = np.zeros(r * c, dt)
        ptr = f"{self.real} *"
        fn = getattr(self.lib, f"{self._prefix}_{name}_call")
        rc = fn(*[self.ffi.cast(ptr, self.ffi.from_buffer(a)) for a in args],
                self.ffi.cast(ptr, self.ffi.from_buffer(out)))
        if rc != 0:
            raise RuntimeError(f"{name} returned {rc}")
        return out.reshape(c, r).T.copy()

    @property
    def _prefix(self) -> str:
        return os.path.basename(self.path).split(".")[0]


def compile_and_load(funcs, prefix: str = "pidac_model", real: str = "double",
                     *, quiet: bool = False) -> CompiledModel | None:
    """Generate, compile (cached by source hash) and load the model functions; None, after a
    one-line notice on stderr (unless ``quiet``), when no C compiler is found or it fails."""
    cc = find_compiler()
    if cc is None:
        if not quiet:
            print("pidac: notice: no C compiler found; the model runs on the Python path", file=sys.stderr)
        return None
    files = generate_c(funcs, prefix, real)
    src = files[f"{prefix}.c"]
    key = hashlib.sha256((src + " ".join(_CFLAGS) + cc).encode()).hexdigest()[:20]
    folder = os.path.join(cache_dir(), key)
    so = os.path.join(folder, f"{prefix}.so")
    if not os.path.isfile(so):
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            for fname, text in files.items():
                with open(os.path.join(tmp, fname), "w") as fh:
                    fh.write(text)
            out = os.path.join(tmp, f"{prefix}.so")
            r = subprocess.run([cc, *_CFLAGS, "-o", out, os.path.join(tmp, f"{prefix}.c"), "-lm"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                if not quiet:
                    line = (r.stderr.strip().splitlines() or ["(no message)"])[0]
                    print(f"pidac: notice: the C compiler failed ({line}); the model runs on the Python path",
                          file=sys.stderr)
                return None
            for fname in files:
                shutil.copy(os.path.join(tmp, fname), os.path.join(folder, fname))
            os.replace(out, so)          # atomic: a concurrent builder never loads half a file
    import cffi
    ffi = cffi.FFI()
    decls = []
    for name in funcs.functions():
        decls.append(f"int {prefix}_{name}_call(const {real} *a0, const {real} *a1, const {real} *a2, "
                     f"{real} *out);")
    ffi.cdef("\n".join(decls))
    lib = ffi.dlopen(so)
    addresses, shapes = {}, {}
    for name, f in funcs.functions().items():
        addresses[name] = int(ffi.cast("uintptr_t", getattr(lib, f"{prefix}_{name}_call")))
        shapes[name] = (int(f.size1_out(0)), int(f.size2_out(0)))
    return CompiledModel(lib=lib, ffi=ffi, addresses=addresses, shapes=shapes, path=so, real=real,
                         n=funcs.n, p=int(getattr(funcs, "p", 0)))

