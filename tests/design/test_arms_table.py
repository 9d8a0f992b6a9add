"""The table of arms: one row on the paper arm's URDF (short runs), its numbers recomputed from
the runs it reports; an unknown arm is one line."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from pidac.paper.arms_table import ARMS, arm_row, arms_markdown  # noqa: E402


def test_row_of_the_paper_arm(tmp_path):
    r = arm_row("paper", tmp_path, t_end=0.5)
    assert r["served"], r
    assert r["n"] == 2 and set(r["rms"]) == {"pid", "pidac", "pidac-si"}
    norm = {c: np.sqrt(np.mean(np.square(v))) for c, v in r["rms"].items()}
    assert r["pid_over_pidac"] == pytest.approx(norm["pid"] / norm["pidac"], rel=1e-12)
    assert r["si_over_pidac"] == pytest.approx(norm["pidac-si"] / norm["pidac"], rel=1e-12)
    assert r["si_worst"] == max(r["rms"]["pidac-si"]) and r["min_delay_margin"] >= 1.5
    md = arms_markdown([r, {"arm": "x", "served": False, "reason": "because"}])
    assert "| paper | 2 |" in md and "- x: because" in md


def test_unknown_arm_is_one_line(tmp_path, capsys):
    from pidac.cli import main
    assert main(["robots", "--arms", "nope", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pidac: error: ValueError: unknown arm 'nope'") and err.count("\n") == 1
    assert not (tmp_path / "o").exists() and "paper" in ARMS
