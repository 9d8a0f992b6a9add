"""The report's pool (pidac.paper.parallel): every part's result under its key, the same from
2 workers as from 1, a progress line per part; the stability analysis's rows put back in order."""
from __future__ import annotations

import os

from pidac.analysis.validate import interleave
from pidac.paper.parallel import Part, run_parts


def _square_and_pid(x):
    return x * x, os.getpid()


def test_pool_results_equal_serial_and_each_part_reports():
    parts = [Part(("sq", i), f"square {i}", _square_and_pid, (i,)) for i in range(7)]
    lines = []
    serial = run_parts(parts, progress=lines.append, workers=1)
    pooled = run_parts(parts, progress=lines.append, workers=2)
    assert {k: v[0] for k, v in serial.items()} == {k: v[0] for k, v in pooled.items()} == \
        {("sq", i): i * i for i in range(7)}
    assert {v[1] for v in serial.values()} == {os.getpid()}          # workers=1: this process
    assert os.getpid() not in {v[1] for v in pooled.values()}        # 2 workers: not this one
    assert len(lines) == 14 and all(line.startswith("done square ") for line in lines)


def test_interleave_restores_the_order_of_one_pass():
    for n in (0, 1, 5, 52):
        items = list(range(n))
        for k in (1, 3, 4):
            assert interleave([items[i::k] for i in range(k)]) == items


def test_tuned_designs_joined_equal_one_section(monkeypatch):
    """tuned_section(both) == tuned_markdown([tuned_section([a]), tuned_section([b])]), on
    stand-ins for the runs (the join is about the text, not the numbers)."""
    import types

    import pidac.sim.simulate as sim
    from pidac.analysis import tuned_check
    from pidac.paper.studies_parts import TUNED, tuned_markdown

    row = {"fault": "none", "rms_after_worst": [1e-3, 2e-3], "kept": True, "diverged": 0, "runs": 1,
           "max_error": [1e-3, 1e-3], "bound": [2e-3, 2e-3]}
    lost = dict(row, fault="delay-1", kept=False)
    monkeypatch.setattr(tuned_check, "_predictions", lambda sc: {"delay-1": True})
    monkeypatch.setattr(tuned_check, "fault_check", lambda sc, seeds: {"rows": [row, lost]})
    monkeypatch.setattr(sim, "simulate", lambda *a, **k: types.SimpleNamespace(
        summary=lambda: {"rms_error_after_change": [1e-3, 1.5e-3]}))
    whole = tuned_check.tuned_section(list(TUNED), seeds=2)["markdown"]
    parts = [tuned_check.tuned_section([n], seeds=2)["markdown"] for n in TUNED]
    assert whole.count("\n### `") == 2
    assert tuned_markdown(parts) == whole
