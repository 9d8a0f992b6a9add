"""Every built-in scenario gives the recorded log: bit for bit under the recorded versions,
within a stated tolerance under others.

tests/data/golden_logs.json (written by tests/data/record_golden_logs.py) holds, per built-in
scenario, the SHA-256 of its logged θ, τ, fault flags and σ̂ over the full run, its length, whether
it diverged and its RMS and max error per joint; and the environment the digests hold for: the
versions of the packages that can change a log's bits (``pidac.sim.provenance.PINNED``, pinned by
constraints.txt), the C compiler of the URDF arms' generated model code, the machine architecture, and
whether the CPU has AVX-512. AVX-512 is recorded but not a reason to leave the bit comparison:
measured, 31 digests recorded on an AVX2 machine without AVX-512 were reproduced bit for bit on an
AVX-512 one (AMD EPYC, 2026-12-24); the other 3 (the URDF arms' identification, whose RLS order
changed then) were recorded on the AVX-512 one. The loop's kernels are numba's without fastmath and the
generated C is built without -march=native or contraction, so the vector width does not enter.

- Same environment: the digest must match exactly. The loop uses no BLAS (``pidac.fixed_la``,
  ``pidac.blocks.zoh``), so the BLAS kernel the CPU selects does not enter; .ci/run runs this file
  again under the kernel OpenBLAS picks itself, ``Prescott`` and ``Haswell`` to check that.
- Another environment (another MuJoCo, numba, Pinocchio ..., another CPU architecture or libm):
  bits may legitimately differ, so the run is compared by its measures, with a warning naming
  what differs: same length and divergence, the RMS error of each joint within ``RMS_TOL`` and the
  max error within ``MAX_TOL`` (relative). Measured for the tolerance: MuJoCo 4.0.1 against 4.1.0
  moves the experiment scenarios' RMS by at most 0.32 % and their max error by at most 0.87 %.
"""
from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import pytest

import pidac
from pidac.sim.provenance import PINNED, environment, log_digest

GOLDEN = json.loads((Path(__file__).parent.parent / "data" / "golden_logs.json").read_text())
RMS_TOL = 0.02        # relative, per joint
MAX_TOL = 0.05        # relative, per joint


def _differences(names: list[str]) -> list[str]:
    """What differs from the recording among ``names`` (the packages a scenario depends on) and the
    machine architecture."""
    env, rec = environment(), GOLDEN["environment"]
    now, then = dict(env["packages"], c_compiler=env["c_compiler"]), dict(rec["packages"], c_compiler=rec["c_compiler"])
    diff = [f"{k} {now.get(k)} (recorded {then.get(k)})" for k in names if now.get(k) != then.get(k)]
    if env["machine"] != rec["machine"]:
        diff.append(f"machine {env['machine']} (recorded {rec['machine']})")
    return diff


def _close(a: float, b: float, tol: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol * max(abs(b), 1e-12)


@pytest.mark.parametrize("name", sorted(GOLDEN["scenarios"]))
def test_log_is_the_recorded_one(name):
    g = GOLDEN["scenarios"][name]
    r = pidac.simulate(name)
    assert r.t.size == g["n"] and bool(r.diverged) == g["diverged"], name
    diff = _differences(g["depends_on"])
    if not diff:
        assert log_digest(r) == g["sha256"], (
            f"{name}: the log differs from the one recorded under the same versions "
            f"({', '.join(f'{k} {v}' for k, v in GOLDEN['environment']['packages'].items() if v)})")
        return
    warnings.warn(f"{name}: compared within tolerance, not bit for bit: {'; '.join(diff)}", stacklevel=1)
    m = r.metrics()
    for j in range(r.n):
        assert _close(m["rms"][j], g["rms"][j], RMS_TOL), (name, j, m["rms"][j], g["rms"][j])
        assert _close(m["max"][j], g["max"][j], MAX_TOL), (name, j, m["max"][j], g["max"][j])


def test_every_builtin_has_a_recorded_log():
    assert set(pidac.builtin_names()) == set(GOLDEN["scenarios"])


def test_the_recorded_versions_are_the_locked_ones():
    """constraints.txt (the README's install) pins what the digests were recorded under."""
    lock = {}
    for line in (Path(__file__).parents[2] / "constraints.txt").read_text().splitlines():
        if "==" in line and not line.lstrip().startswith("#"):
            k, v = line.split(";")[0].strip().split("==")
            lock[k.strip().lower()] = v.strip()
    for k in PINNED:
        rec = GOLDEN["environment"]["packages"].get(k)
        assert lock.get(k) == rec, f"constraints.txt pins {k}=={lock.get(k)}, the digests are for {rec}"
