"""What a worker does with a chunk of runs: build each point's scenario, run it, make its row.

The same function serves the local pool and Dask, so both give the same rows. A run that
raises (a point the scenario rejects, a check in ``simulate``) becomes an error row with the
one-line message; the chunk goes on.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING

__all__ = ["TAIL", "Job", "metric_columns", "run_chunk", "run_one", "warm_up"]

TAIL = ("diverged", "status", "error", "faults", "wall_s")   # always kept, last in the table
_MAX_MSG = 300


if TYPE_CHECKING:
    from ..sim.scenario import Scenario


@dataclass(frozen=True)
class Job:
    """What every run of a sweep shares: the base scenario (``set`` applied) and the metrics."""
    base: Scenario
    metrics: tuple[str, ...]


def _num(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def metric_columns(name: str, v) -> dict:
    """Columns of one ``summary()`` field: a number → ``name``; a list of numbers (per joint,
    or J1..J9) → ``name_1``, ``name_2``, ...; a list of words → one comma-joined text; a table →
    its JSON; ``None`` → no column (a null in the table)."""
    if v is None:
        return {}
    if isinstance(v, (bool, str)):
        return {name: v}
    if _num(v):
        return {name: float(v) if isinstance(v, float) else int(v)}
    if isinstance(v, (list, tuple)):
        if all(_num(x) for x in v):
            return {f"{name}_{i + 1}": float(x) for i, x in enumerate(v)}
        return {name: ",".join(map(str, v))}
    return {name: json.dumps(v, default=str, sort_keys=True)}


def _message(e: BaseException) -> str:
    """An exception as the error row's one line (at most 300 characters)."""
    from ..sim.scenario import ScenarioError
    text = str(e) if isinstance(e, ScenarioError) else f"{type(e).__name__}: {e}"
    line = (text.strip().splitlines() or [type(e).__name__])[0]
    return line if len(line) <= _MAX_MSG else line[:_MAX_MSG - 3] + "..."


def run_one(job: Job, run) -> dict:
    """The row of one run (``run``: a :class:`pidac.sweep.points.Run`)."""
    from ..sim.simulate import simulate
    row = {"run": run.run, **run.columns}
    t0 = time.perf_counter()
    try:
        s = simulate(job.base.with_(**run.updates)).summary()
    except Exception as e:   # noqa: BLE001 - any failure of one point is that point's row
        row.update(diverged=None, status="error", error=_message(e), faults=None)
    else:
        for m in job.metrics:
            row.update(metric_columns(m, s[m]))
        row.update(diverged=bool(s["diverged"]), status="diverged" if s["diverged"] else "ok",
                   error=None, faults=",".join(s["faults"]))
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_chunk(job: Job, runs: list) -> list[dict]:
    """Rows of a chunk of runs, in order (one task of the pool or of Dask)."""
    return [run_one(job, r) for r in runs]


def warm_up(scenario) -> dict:
    """Compile, or load from numba's cache, the loop in this process (one sample); returns
    the one-sample summary (its keys are the metrics a sweep may keep)."""
    from ..sim.simulate import simulate
    return simulate(scenario, t_end=scenario.simulation.dt).summary()
