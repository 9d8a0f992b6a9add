"""What a result was computed with: package versions, the CPU's features, the BLAS kernel,
and a digest of a run's log, so that two runs can be compared bit for bit or told apart.

The closed loop is built to give the same bits whatever BLAS kernel the CPU selects (no BLAS
call in a sample or in a set-up step that feeds one). What can still change the bits
legitimately is another version of a compiled dependency (numba/llvmlite's code generation,
MuJoCo's solver, Pinocchio's kernels), another libm, or another CPU architecture: that is
what :func:`environment` records, and what the lock file (``constraints.txt``) pins.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import re
from importlib import metadata

import numpy as np

__all__ = ["PINNED", "environment", "environment_markdown", "log_digest", "blas_kernel", "cpu_features"]

# the packages whose version can change a log's bits (constraints.txt pins them with the rest)
PINNED = ("numpy", "scipy", "numba", "llvmlite", "mujoco", "pin", "example-robot-data", "casadi")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def cpu_features() -> list[str]:
    """The SIMD features NumPy detected on this CPU (e.g. AVX2, FMA3, AVX512F)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as f
    except ImportError:  # NumPy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as f  # type: ignore[no-redef]
    return sorted(k for k, v in f.items() if v)


def blas_kernel() -> str | None:
    """The OpenBLAS kernel this process runs (its core name, e.g. 'Haswell'), or None."""
    np.ones(2) @ np.ones(2)                    # make sure the BLAS library is loaded
    try:
        with open("/proc/self/maps") as f:
            libs = sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", f.read())))
    except OSError:
        return None
    for lib in libs:
        try:
            dll = ctypes.CDLL(lib)
        except OSError:
            continue
        for sym in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
                    "openblas_get_corename"):
            fn = getattr(dll, sym, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return fn().decode()
    return None


def c_compiler() -> str | None:
    """The C compiler the generated model code is built with and its version, or None."""
    import subprocess

    from ..codegen.build import find_compiler
    cc = find_compiler()
    if cc is None:
        return None
    try:
        out = subprocess.run([cc, "-dumpfullversion", "-dumpversion"], capture_output=True, text=True,
                             timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        out = "?"
    return f"{os.path.basename(cc)} {out}"


def environment() -> dict:
    """Python, the pinned packages' versions, the machine, its CPU features, BLAS kernel and C
    compiler."""
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "system": platform.system(),
        "packages": {name: _version(name) for name in PINNED},
        "cpu_features": cpu_features(),
        "blas_kernel": blas_kernel(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "c_compiler": c_compiler(),
    }


def log_digest(result) -> str:
    """SHA-256 of a run's logged θ, τ, fault flags and σ̂ (float64/int64 bytes, in name order)."""
    arrays = {"theta": result.theta, "tau": result.tau, "flags": result.flags}
    if result.sigma_hat is not None:
        arrays["sigma_hat"] = result.sigma_hat
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    return h.hexdigest()


def environment_markdown(env: dict | None = None) -> str:
    """A report section: the versions and the machine a run was made with."""
    env = environment() if env is None else env
    pk = ", ".join(f"{k} {v}" for k, v in env["packages"].items() if v)
    return "\n".join([
        "## Environment", "",
        "What this report was computed with. Logs are bit-identical across BLAS kernels; other versions "
        "of the packages below may change them in the last bits (constraints.txt pins the verified ones).",
        "",
        f"- Python {env['python']} on {env['system']} {env['machine']}",
        f"- packages: {pk}",
        f"- CPU features (NumPy): {', '.join(env['cpu_features'])}",
        f"- C compiler (generated model code): {env.get('c_compiler') or 'none'}",
        f"- BLAS kernel: {env['blas_kernel'] or 'unknown'}"
        + (f" (OPENBLAS_CORETYPE={env['OPENBLAS_CORETYPE']})" if env["OPENBLAS_CORETYPE"] else ""), ""])
