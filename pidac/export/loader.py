"""``load(DIR)``: an exported C controller built with the system's C compiler and loaded with cffi.

The object has the :class:`~pidac.control.controller.Controller` interface: ``step(q, t, out=)
-> τ``, ``step_with_reference(q, t, ref, out) -> flags``, ``flags``, ``sigma``, ``reset()``,
``reference(t)``, ``n``, ``dt``; the closed loop (:func:`simulate_with`, ``pidac run
--controller-from DIR``) and the real-time client drive the plant with it.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..codegen.build import find_compiler
from ..flags import Flag
from .writer import ExportError

__all__ = ["CController", "load", "load_for", "build_shared", "find_compiler", "STRICT_FLAGS", "simulate_with"]

#: the warnings the exported C is held to (it must compile clean with them)
STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")


def _meta(path: Path) -> dict:
    f = path / "export.json"
    if not f.is_file():
        raise ExportError(f"{path}: not an exported controller (no export.json; write one with `pidac export c`)")
    try:
        return json.loads(f.read_text())
    except (OSError, ValueError) as e:
        raise ExportError(f"{f}: unreadable ({e})") from None


def build_shared(path, *, cc: str | None = None, extra=(), opt: str = "-O3") -> Path:
    """Compile DIR/{name}.c into a shared library (strict warnings, no fused multiply-add);
    returns its path (in a cache folder named by the source's hash, under the system's temp)."""
    path = Path(path)
    meta = _meta(path)
    srcs = [path / f for f in meta.get("sources", [f"{meta['name']}.c"])]
    cc = cc or find_compiler()
    if cc is None:
        raise ExportError("no C compiler found (set CC, or install gcc or clang)")
    flags = [*STRICT_FLAGS, opt, "-ffp-contract=off", "-fPIC", "-shared", "-Wl,-Bsymbolic", *extra]
    h = hashlib.sha1("\0".join([cc, *flags]).encode())
    for f in sorted(path.glob("*.[ch]")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    out_dir = Path(tempfile.gettempdir()) / f"pidac-export-{os.getuid()}"
    out_dir.mkdir(exist_ok=True)
    so = out_dir / f"{meta['name']}-{h.hexdigest()[:16]}.so"
    if not so.is_file():
        tmp = so.with_suffix(f".{os.getpid()}.tmp")
        r = subprocess.run([cc, *flags, "-I", str(path), *map(str, srcs), "-o", str(tmp), "-lm"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            first = (r.stderr.strip().splitlines() or ["(no output)"])[0]
            raise ExportError(f"the C compiler failed on {path}: {first}")
        os.replace(tmp, so)
    return so


class CController:
    """The exported C step behind the Controller interface (see the module docstring)."""

    def __init__(self, path, *, cc: str | None = None, extra=(), opt: str = "-O3"):
        try:
            import cffi
        except ImportError:
            raise ImportError("loading exported C needs cffi: pip install 'pidac[codegen]'") from None
        self.path = Path(path)
        self.meta = _meta(self.path)
        m = self.meta
        self.n, self.p, self.dt, self.real = int(m["n"]), int(m["p"]), float(m["dt"]), m["real"]
        self.name, self.scenario = m["name"], m["scenario"]
        self.so = build_shared(self.path, cc=cc, extra=extra, opt=opt)
        r, nm = self.real, self.name
        ffi = cffi.FFI()
        ffi.cdef(f"""
            size_t {nm}_state_size(void);
            void {nm}_init(void *s);
            void {nm}_reset(void *s);
            uint32_t {nm}_step(void *s, const {r} *q, {r} t, {r} *tau);
            uint32_t {nm}_step_ref(void *s, const {r} *q, {r} t, const {r} *qd, const {r} *dqd,
                                   const {r} *ddqd, {r} *tau);
            void {nm}_reference({r} t, {r} *qd, {r} *dqd, {r} *ddqd);
            void {nm}_sigma(const void *s, {r} *out);
        """)
        # local binding: two exports loaded in one process have the same symbol names
        self._ffi, self._lib = ffi, ffi.dlopen(str(self.so), ffi.RTLD_NOW | ffi.RTLD_LOCAL)
        lib = self._lib
        self._step = getattr(lib, f"{nm}_step")
        self._step_ref = getattr(lib, f"{nm}_step_ref")
        self._sigma_fn = getattr(lib, f"{nm}_sigma")
        self._reset_fn = getattr(lib, f"{nm}_reset")
        self._ref_fn = getattr(lib, f"{nm}_reference")
        self.state_size = int(getattr(lib, f"{nm}_state_size")())
        self._state = ffi.new("char[]", self.state_size)
        getattr(lib, f"{nm}_init")(self._state)
        dt = np.float64 if r == "double" else np.float32
        n = self.n

        def buf(k):
            c = ffi.new(f"{r}[]", k)
            return c, np.frombuffer(ffi.buffer(c), dtype=dt)
        self._q, self._qv = buf(n)
        self._tau, self._tauv = buf(n)
        self._r = [buf(n) for _ in range(3)]
        self._sig, self._sigv = buf(self.p)
        self._flags = 0

    # ---- the Controller interface
    @property
    def flags(self) -> Flag:
        """What the last sample saw."""
        return Flag(self._flags)

    @property
    def sigma(self) -> np.ndarray:
        """The current estimate σ̂ (a float64 copy)."""
        self._sigma_fn(self._state, self._sig)
        return self._sigv.astype(np.float64)

    def reset(self) -> None:
        """Back to the state at construction."""
        self._reset_fn(self._state)
        self._flags = 0

    def reference(self, t: float) -> np.ndarray:
        """[θ_d, θ̇_d, θ̈_d] at t (3, n), from the C."""
        (a, av), (b, bv), (c, cv) = self._r
        self._ref_fn(float(t), a, b, c)
        return np.vstack([av, bv, cv]).astype(np.float64)

    def step(self, q_measured, t: float, out=None) -> np.ndarray:
        """One sample of the C step: angles θ [rad] at t [s] in, τ [N m] out (a new array, or into out)."""
        self._qv[:] = q_measured
        self._flags = int(self._step(self._state, self._q, float(t), self._tau))
        if out is None:
            return self._tauv.astype(np.float64)
        out[:] = self._tauv
        return out

    def step_with_reference(self, q, t: float, ref, out) -> int:
        """One sample with the reference ref (3, n) from the caller, τ into out; returns the flags."""
        self._qv[:] = q
        for (c, v), row in zip(self._r, ref):
            v[:] = row
        self._flags = int(self._step_ref(self._state, self._q, float(t), self._r[0][0], self._r[1][0],
                                         self._r[2][0], self._tau))
        out[:] = self._tauv
        return self._flags


def load(path, *, cc: str | None = None, extra=(), opt: str = "-O3") -> CController:
    """Build (cached by the source's hash) and load the exported controller in folder ``path``.

    ``extra``: more compiler flags (e.g. sanitizers); ``cc``: the compiler (default $CC, cc, gcc,
    clang). Raises :class:`~pidac.export.writer.ExportError` for a folder that is not an export
    or a compiler that fails.
    """
    return CController(path, cc=cc, extra=extra, opt=opt)


class _SimAdapter:
    """The Python controller of the scenario (its state and logs, for the loop) with the C step
    doing the work; σ̂ copied back after each sample so the log shows the C's estimate."""

    _compiled = False
    _lib = None               # not the compiled URDF loop either: the loop must call this step

    def __init__(self, py, c):
        self._py, self._c = py, c

    def __getattr__(self, k):
        return getattr(self._py, k)

    def step_with_reference(self, q, t, ref, out) -> int:
        f = self._c.step_with_reference(q, t, ref, out)
        self._py.state.sigma[:] = self._c.sigma
        return f


def load_for(path, scenario, **kw) -> CController:
    """:func:`load`, checked to be the export of ``scenario``'s controller (the same packed
    parameters and reference); :class:`ExportError` otherwise."""
    from ..sim.setup import controller_from_scenario, resolve
    from .writer import params_fingerprint
    path = Path(path)
    meta = _meta(path)
    sc = resolve(scenario)
    try:
        fp = params_fingerprint(controller_from_scenario(sc))
    except ValueError as e:
        raise ExportError(str(e)) from None
    if meta.get("params_sha1") != fp:
        raise ExportError(f"{path} holds the controller of scenario '{meta.get('scenario')}', not of "
                          f"'{sc.name}' (its parameters differ): export this scenario first")
    return load(path, **kw)


def simulate_with(scenario, controller, *, t_end: float | None = None, seed: int | None = None,
                  plant: str | None = None):
    """A closed-loop run of ``scenario`` (:func:`pidac.simulate`'s Python loop) with
    ``controller`` (e.g. a :class:`CController`) stepping instead of the scenario's own; returns
    the :class:`~pidac.sim.result.SimResult`. The controller must be of this scenario's arm."""
    from ..sim.setup import setup_run
    from ..sim.simulate import Execution, resolve
    sc = resolve(scenario)
    over = {k: v for k, v in (("t_end", t_end), ("seed", seed), ("plant", plant)) if v is not None}
    if over:
        sc = sc.with_(simulation=over)
    run = setup_run(sc)
    if getattr(controller, "n", None) != run.controller.n:
        raise ExportError(f"the controller has {getattr(controller, 'n', '?')} joints, scenario "
                          f"{sc.name} {run.controller.n}")
    run.controller = _SimAdapter(run.controller, controller)
    ex = Execution(run, stride=sc.simulation.log_stride, log_sigma=sc.controller.identification.enabled)
    ex.advance(run.n_samples)
    return ex.result()
