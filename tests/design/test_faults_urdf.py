"""The fault table on URDF scenarios (`pidac faults --scenario FILE`): per-joint errors and bounds,
the torque-limit faults set in the paper arm's N m left out and said so."""
from __future__ import annotations

import math

import pytest

pytest.importorskip("pinocchio")

from pidac.paper.fault_table import PAPER_ARM_ONLY, fault_rows, markdown_table  # noqa: E402

from .test_urdf_checks import scenario  # noqa: E402
from .small_arm import arm_urdf  # noqa: E402


def test_fault_rows_on_a_urdf_arm(tmp_path):
    p = scenario(tmp_path, arm_urdf())
    rows = fault_rows(t_end=0.6, seeds=1, scenarios={"pid": str(p)},
                      faults=["delay-1", "payload-dropped", "saturation", "actuator-limit"])
    assert [r["fault"] for r in rows] == ["none", "delay-1", "payload-dropped"]
    ref = rows[0]
    for r in rows:
        assert len(r["rms_error"]) == len(r["max_error"]) == len(r["error_bound"]) == 4
        assert r["error_bound"] == [2.0 * v for v in ref["max_error"]]
        kept = r["diverged"] == 0 and all(m <= b for m, b in zip(r["max_error"], r["error_bound"]))
        assert r["bound_kept"] == kept and all(math.isfinite(v) for v in r["rms_error"])
    md = markdown_table(rows)
    assert "**pid** keeps the bound under:" in md and all(f in md for f in PAPER_ARM_ONLY)
