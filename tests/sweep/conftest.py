"""Shared helpers of the sweep tests: sweep files in tmp folders, tables compared NaN-aware."""
from __future__ import annotations

import math
import textwrap

import pytest


def write_sweep(folder, text: str, name: str = "sweep.toml"):
    """A sweep file in ``folder``; returns its path."""
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def rows_of(table, drop=("wall_s",)) -> list[dict]:
    """The table's rows as dicts, without ``drop`` columns, NaN spelled "nan" (so equal rows compare
    equal), sorted by run."""
    def fix(v):
        return "nan" if isinstance(v, float) and math.isnan(v) else v
    t = table.drop_columns([c for c in drop if c in table.column_names])
    return sorted(({k: fix(v) for k, v in r.items()} for r in t.to_pylist()), key=lambda r: r["run"])


SMALL = """
    base = "fig7-pidac-vertical"
    seeds = [0, 1]
    metrics = ["rms_error", "max_error", "rms_error_after_change"]
    [set.simulation]
    t_end = 0.6
    initial_perturbation = 1e-5
    [[grid]]
    key = "controller.kd"
    values = [1.0, 1.5, 3.0]
    [[grid]]
    key = "controller"
    values = [{ kind = "pid", lpf_position = "none" }, { kind = "pidac" }]
    labels = ["pid", "pidac"]
"""


@pytest.fixture
def small_sweep(tmp_path):
    """12 runs of 0.6 s: Kd × controller × 2 seeds; Kd = 3 diverges (T·Kd/λ_min > 2)."""
    return write_sweep(tmp_path, SMALL)
