"""Helpers of the export tests: a Python run's measured angles and outputs, recorded per sample,
and the exported C built and loaded once per scenario and option set."""
from __future__ import annotations

import importlib.util
import tempfile
from pathlib import Path

import numpy as np
import pytest

from pidac.export import export_c, load
from pidac.export.loader import find_compiler

NO_CC = find_compiler() is None
NO_CFFI = importlib.util.find_spec("cffi") is None
needs_c = pytest.mark.skipif(NO_CC or NO_CFFI, reason="no C compiler (cc, gcc or clang) on the PATH" if NO_CC
                             else "no cffi to load the C (pip install 'pidac[codegen]')")

_TMP = Path(tempfile.mkdtemp(prefix="pidac-export-tests-"))
_CACHE: dict = {}


def exported(sc, real="double", name="pidac_ctl"):
    """(folder, loaded CController) of scenario ``sc`` (a name or a Scenario), built once per
    test process; the controller is reset each time it is handed out."""
    key = (sc if isinstance(sc, str) else sc.model_dump_json(), real, name)
    if key not in _CACHE:
        d = _TMP / f"x{len(_CACHE)}"
        export_c(sc, out=d, real=real, name=name)
        _CACHE[key] = (d, load(d))
    _CACHE[key][1].reset()
    return _CACHE[key]


def record(sc, t_end=None):
    """A closed-loop run of the Python controller (pidac's Python loop on the scenario's plant)
    with what its controller saw and did each sample: dict of t (K,), q measured (K, n),
    ref (K, 3, n), tau (K, n), flags (K,), sigma (K, p)."""
    from pidac.sim.setup import resolve, setup_run
    from pidac.sim.simulate import Execution
    sc = resolve(sc)
    if t_end is not None:
        sc = sc.with_(simulation={"t_end": t_end})
    run = setup_run(sc)
    py = run.controller
    rows = []

    class Recorder:
        _compiled = False        # the Python loop (it calls step_with_reference every sample)
        _lib = None

        def __getattr__(self, k):
            return getattr(py, k)

        def step_with_reference(self, q, t, ref, out):
            f = py.step_with_reference(q, t, ref, out)
            rows.append((t, q.copy(), ref.copy(), out.copy(), f, py.state.sigma.copy()))
            return f

    run.controller = Recorder()
    Execution(run, stride=1, log_sigma=True).advance(run.n_samples)
    t, q, ref, tau, f, sig = zip(*rows)
    return {"t": np.array(t), "q": np.array(q), "ref": np.array(ref), "tau": np.array(tau),
            "flags": np.array(f, dtype=np.int64), "sigma": np.array(sig)}


def assert_rel(a, b, rtol, what):
    """|a - b| <= rtol·|b| elementwise (so where b is 0, a must be 0); the message names the worst sample."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    bad = ~(np.abs(a - b) <= rtol * np.abs(b))
    if bad.any():
        k = np.argwhere(bad)[0]
        raise AssertionError(f"{what}: {bad.sum()} values off by more than {rtol:g} relative; first at "
                             f"sample {k[0]}: {a[tuple(k)]!r} vs {b[tuple(k)]!r}")
