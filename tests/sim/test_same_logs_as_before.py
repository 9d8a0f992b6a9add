"""Every built-in scenario gives the same log as before the n-joint restructure, bit for bit.

tests/data/golden_logs.json holds, per built-in scenario, the SHA-256 of its logged θ, τ, fault
flags and σ̂ (float64/int64 bytes, arrays in name order) over the full 15 s run, recorded from
the 2-joint code of commit 81be51e (before the restructure) on the native plant or MuJoCo as the
scenario says. The arithmetic of the controller, the plant and the loop did not change, so the
hashes must match exactly.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import pidac

GOLDEN = json.loads((Path(__file__).parent.parent / "data" / "golden_logs.json").read_text())


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_log_is_bit_identical_to_the_recorded_one(name):
    r = pidac.simulate(name)
    arrays = {"theta": r.theta, "tau": r.tau, "flags": r.flags}
    if r.sigma_hat is not None:
        arrays["sigma_hat"] = r.sigma_hat
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    assert r.t.size == GOLDEN[name]["n"] and bool(r.diverged) == GOLDEN[name]["diverged"]
    assert h.hexdigest() == GOLDEN[name]["sha256"], name


def test_every_builtin_has_a_recorded_log_or_is_new_since():
    new_since = {"fig7-pidac-vertical-tuned", "fig8-pidac-si-vertical-tuned"}
    missing = set(pidac.builtin_names()) - set(GOLDEN) - new_since
    assert not {m for m in missing if not m.startswith(("ur5-", "panda-", "compare-"))}, missing
