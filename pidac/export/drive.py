"""A driver program around an exported controller: replay recorded angles, or time the step.

The driver (``c/drive.c.in``, stdio and time.h, not part of the exported library) is built
with the exported ``PREFIX.c`` into one executable, so the C step runs without Python around
it: for one run under AddressSanitizer and UndefinedBehaviorSanitizer (the tests), and to time
the step alone (``pidac bench``, :mod:`pidac.bench.bench_export`).
"""
from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .loader import STRICT_FLAGS, _meta, find_compiler
from .writer import ExportError, _TEMPLATES, _render

__all__ = ["build_driver", "replay", "bench"]


def build_driver(path, out_exe, *, extra=(), opt: str = "-O3", cc: str | None = None) -> Path:
    """Compile the driver with DIR's controller into ``out_exe`` (strict warnings on the library)."""
    path = Path(path)
    meta = _meta(path)
    name = meta["name"]
    cc = cc or find_compiler()
    if cc is None:
        raise ExportError("no C compiler found (set CC, or install gcc or clang)")
    drv = Path(out_exe).with_suffix(".drive.c")
    drv.write_text(_render((_TEMPLATES / "drive.c.in").read_text(), name, {}))
    srcs = meta.get("sources", [f"{name}.c"])
    objs = [Path(out_exe).with_suffix(f".{k}.o") for k in range(len(srcs))]
    steps = [[cc, *STRICT_FLAGS, opt, "-ffp-contract=off", *extra, "-I", str(path), "-c", str(path / f), "-o", str(o)]
             for f, o in zip(srcs, objs)]
    steps.append([cc, "-std=c99", opt, *extra, "-I", str(path), str(drv), *map(str, objs), "-o", str(out_exe), "-lm"])
    for cmd in steps:
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise ExportError(f"building the driver failed: {(r.stderr.strip().splitlines() or ['?'])[0]}")
    return Path(out_exe)


def _records(t, q) -> np.ndarray:
    return np.ascontiguousarray(np.column_stack([np.asarray(t, float), np.asarray(q, float)]))


def replay(exe, t, q, n: int, p: int, *, env=None, timeout: float = 120.0):
    """Run the driver over angles q (K, n) at times t (K,); returns (τ (K, n), σ̂ (K, p), flags (K,))."""
    with tempfile.TemporaryDirectory() as d:
        fin, fout = Path(d) / "in.bin", Path(d) / "out.bin"
        _records(t, q).tofile(fin)
        r = subprocess.run([str(exe), "replay", str(fin), str(fout)], capture_output=True, text=True,
                           env=env, timeout=timeout)
        if r.returncode != 0:
            raise ExportError(f"the driver failed ({r.returncode}): {r.stderr.strip()[:2000]}")
        a = np.fromfile(fout).reshape(-1, n + p + 1)
    return a[:, :n], a[:, n:n + p], a[:, n + p].astype(np.int64)


def bench(exe, t, q, calls: int = 100_000, k0: int = 0, timeout: float = 120.0) -> dict:
    """The driver's timing of ``calls`` steps over the angles from sample k0 on (cycled, each
    cycle from the state after samples 0..k0-1): median, p10, p90 per call [s]."""
    with tempfile.TemporaryDirectory() as d:
        fin = Path(d) / "in.bin"
        _records(t, q).tofile(fin)
        r = subprocess.run([str(exe), "bench", str(fin), str(int(calls)), str(int(k0))], capture_output=True, text=True,
                           timeout=timeout)
        if r.returncode != 0:
            raise ExportError(f"the driver failed ({r.returncode}): {r.stderr.strip()[:500]}")
    med, p10, p90, _ = (float(x) for x in r.stdout.split())
    return {"median": med * 1e-9, "p10": p10 * 1e-9, "p90": p90 * 1e-9, "calls": int(calls)}
