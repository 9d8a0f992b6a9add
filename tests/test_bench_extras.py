"""`pidac bench` on an install without an extra: its benchmarks are skipped and said so."""
from __future__ import annotations

import pidac.bench as bench


def test_a_benchmark_whose_extra_is_missing_is_skipped_not_failed(monkeypatch, capsys):
    monkeypatch.setitem(bench.NEEDS, "bench_analysis", ("nothere", ("no-such-distribution-pidac",)))
    doc = bench.run_bench(quick=True, only=("bench_analysis",))
    assert doc["skipped"] == {"bench_analysis": "needs pidac[nothere]"} and "bench_analysis" not in doc["results"]
    captured = capsys.readouterr()
    assert "bench_analysis skipped: it needs pip install 'pidac[nothere]'" in captured.err
    assert "skipped: bench_analysis (needs pidac[nothere])" in captured.out


def test_the_extras_of_this_install_are_found():
    assert bench._missing("bench_urdf") is None and bench._missing("bench_sweep") is None   # [test] has [all]
    assert bench._missing("bench_rls") is None


def test_the_urdf_real_time_rows_judge_misses_and_safe_stops():
    """bench_rt --large's UR5 / Panda rows: met only with <= 0.1 % missed and no safe stop."""
    def run(misses, stops):
        return {"deadline_miss_fraction": misses / 30000, "deadline_misses": misses, "samples": 30000,
                "period_error_p99": 1.5e-4, "safe_stops": stops}
    fifo = {"deadline_miss_fraction": 0.0, "deadline_misses": 0, "samples": 10, "period_error_p99": 1e-5}
    r = {"bench_rt": {"fifo": fifo, "urdf": {"ur5-pidac-si": run(3, 0), "panda-pidac-si": run(3, 1),
                                             "x": run(31, 0)}}}
    rows = {row["figure"]: row for row in bench._rows_rooms(r, quick=False)}
    assert rows["500 Hz over UDP, ur5-pidac-si, missed"]["ok"] is True
    assert rows["500 Hz over UDP, panda-pidac-si, missed"]["ok"] is False
    assert rows["500 Hz over UDP, x, missed"]["ok"] is False
    assert "p99 period error 0.150 ms, 1 safe stops" in rows["500 Hz over UDP, panda-pidac-si, missed"]["ratio"]
