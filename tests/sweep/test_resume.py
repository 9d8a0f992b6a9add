"""A subprocess sweep killed at about half (Ctrl-C to its process group; kill -9 of the parent alone)
keeps its finished rows, leaves no worker behind, and a rerun finishes only the rest with a final
table equal to an uninterrupted run's."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

import pidac
from pidac.sweep import read_results, run_sweep
from pidac.sweep.store import PARTS, RESULTS

from .conftest import rows_of, write_sweep

N_RUNS = 32          # 16 chunks of 2 runs; each run ~25 ms (1 s at 400 RK4 sub-steps per sample)
SWEEP = """
    base = "fig7-pidac-vertical"
    seeds = 2
    metrics = ["rms_error", "max_error"]
    [set.simulation]
    t_end = 1.0
    substeps = 400
    initial_perturbation = 1e-5
    [[grid]]
    key = "controller.kd"
    values = [1.0, 1.2, 1.4, 3.0]
    [[grid]]
    key = "controller.ki"
    values = [0.0, 0.05, 0.1, 0.2]
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    return write_sweep(tmp_path_factory.mktemp("resume"), SWEEP)


@pytest.fixture(scope="module")
def reference(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    run_sweep(sweep_file, out, workers=2, progress=False, figures=False)
    t = read_results(out)[0]
    assert t.num_rows == N_RUNS
    return rows_of(t)


def _finished(out) -> int:
    """Rows on disk now: merged ones (from the file's metadata row count) plus the parts' (2 each)."""
    n = 0
    if (out / RESULTS).is_file():
        import pyarrow.parquet as pq
        try:
            n = pq.read_metadata(out / RESULTS).num_rows
        except OSError:
            n = 0
    p = out / PARTS
    return n + (2 * sum(1 for f in p.iterdir() if f.name.endswith(".parquet")) if p.is_dir() else 0)


def _start_and_kill(sweep_file, out, sig, group: bool):
    env = {**os.environ, "PYTHONPATH": str(Path(pidac.__file__).parents[1])}
    proc = subprocess.Popen([sys.executable, "-m", "pidac", "sweep", str(sweep_file), "--out", str(out),
                             "--workers", "2", "--chunk", "2", "--no-progress", "--no-figures"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _finished(out) < N_RUNS // 2:      # kill at about half
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the sweep did not get going"
            time.sleep(0.02)
        workers = psutil.Process(proc.pid).children(recursive=True)
        if group:
            os.killpg(proc.pid, sig)
        else:
            os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
        _, alive = psutil.wait_procs(workers, timeout=15)
        assert not alive, f"workers left behind: {alive}"
        return proc.returncode, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("sig, group, code", [(signal.SIGINT, True, 130), (signal.SIGKILL, False, -9)],
                         ids=["sigint", "sigkill"])
def test_killed_sweep_resumes_to_the_same_table(sweep_file, reference, tmp_path, sig, group, code):
    out = tmp_path / "out"
    rc, err = _start_and_kill(sweep_file, out, sig, group)
    assert rc == code, err
    if sig == signal.SIGINT:
        assert "interrupted" in err and "runs are in" in err
        assert not (out / PARTS).exists() or not any((out / PARTS).iterdir())   # merged on the way out
    kept = read_results(out)[0]
    n = kept.num_rows
    assert N_RUNS // 2 <= n < N_RUNS, n
    # every kept row is a finished run with the reference's values
    ref = {r["run"]: r for r in reference}
    assert all(ref[r["run"]] == r for r in rows_of(kept))
    r = run_sweep(sweep_file, out, workers=2, progress=False, figures=False)
    assert r["done_before"] == n and r["ran"] == N_RUNS - n
    assert rows_of(read_results(out)[0]) == reference
