"""A 5 s loopback run through the command line (`pidac plant-server` and `pidac control` as
separate processes on 127.0.0.1), and the replay of its log through the controller, bit for bit.
The server ends by itself after its one session; the test kills it if it does not."""
from __future__ import annotations

import csv
import json
import socket
import subprocess
import sys

import numpy as np
import pytest

import pidac
from pidac.rt.loop import LINK_BITS
from pidac.rt.replay import load_log, replay

SCENARIO = "fig7-pidac-vertical"
SECONDS = 5.0
KEYS = ("samples", "deadline_misses", "period_error_p50", "period_error_p99", "period_error_max",
        "lost", "late", "rms_error", "safe_stops")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def loopback(tmp_path_factory):
    """Server and client start together (the client says HELLO until the server answers);
    both ask for SCHED_FIFO, which falls back quietly where it is not allowed."""
    out = tmp_path_factory.mktemp("loopback") / "run"
    port = _free_port()
    srv = subprocess.Popen([sys.executable, "-m", "pidac", "plant-server", "--scenario", SCENARIO,
                            "--port", str(port), "--max-sessions", "1", "--idle-exit", "120", "--fifo"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        cli = subprocess.run([sys.executable, "-m", "pidac", "control", "--scenario", SCENARIO,
                              "--connect", f"127.0.0.1:{port}", "--seconds", str(SECONDS), "--out", str(out),
                              "--fifo", "--connect-timeout", "120"],
                             capture_output=True, text=True, timeout=300)
        server_out, _ = srv.communicate(timeout=30)
    finally:
        if srv.poll() is None:
            srv.kill()
            srv.communicate(timeout=10)
    return out, cli, server_out, srv.returncode


def test_the_run_writes_its_summary_log_events_and_figure(loopback):
    out, cli, server_out, server_rc = loopback
    assert cli.returncode == 0, cli.stderr
    assert cli.stdout.count("\n") == 1 and "wrote summary.json" in cli.stdout
    s = json.loads((out / "summary.json").read_text())
    for k in KEYS:
        assert k in s
    n = round(SECONDS / 0.002)
    assert s["samples"] == n and s["lost"] == 0 and s["malformed"] == 0
    assert sum(s["samples_by_action"].values()) == n
    assert 0 <= s["period_error_p50"] <= s["period_error_p99"] <= s["period_error_max"]
    assert len(s["rms_error"]) == 2 and all(np.isfinite(s["rms_error"]))
    arrays, _ = load_log(out)
    assert arrays["release"].size == n and arrays["q"].shape == (n, 2)
    assert s["rms_error_states"] == np.unique(arrays["truth_seq"]).size
    # per sample: compute time, period, deadline miss, link events
    assert np.array_equal(arrays["compute_s"], (arrays["written"] - arrays["release"]) * 1e-9)
    assert np.allclose(arrays["period_s"][1:], np.diff(arrays["release"]) * 1e-9)
    assert int(arrays["deadline_miss"].sum()) + s["skipped"] == s["deadline_misses"]
    assert np.array_equal(arrays["link"] & LINK_BITS["stale"] > 0, ~arrays["fresh"])
    with open(out / "events.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["sample", "time_s", "kind", "detail"] and len(rows) - 1 == sum(s["events"].values())
    assert (out / "jitter.png").stat().st_size > 1000
    assert server_rc == 0 and "SCHED" in server_out and "client said BYE" in server_out


def test_the_true_angles_are_those_of_the_offline_loop_while_every_command_was_applied(loopback):
    """A STATE whose server count of missing commands is 0 comes from a plant that got every
    torque the controller computed, on time: its angles are pidac.simulate's, bit for bit."""
    out, *_ = loopback
    arrays, s = load_log(out)
    res = pidac.simulate(SCENARIO, t_end=SECONDS)
    seq, q, missing = arrays["truth_seq"], arrays["truth_q"], arrays["truth_missing"]
    clean = (missing == 0) & (seq < len(res.t))
    assert clean.sum() >= 1
    assert np.array_equal(q[clean], res.theta[seq[clean]])


def test_replay_of_the_log_is_bit_for_bit(loopback):
    out, *_ = loopback
    r = replay(out)
    assert r.identical and r.steps > 0 and r.steps == int(load_log(out)[0]["stepped"].sum())
    assert r.max_abs_diff == 0.0 and r.first_mismatch is None


def test_replay_notices_a_changed_reading(loopback, sc):
    """Two encoder counts (2 · 2π/4000 rad) on one reading: the replay is no longer identical
    from that sample on (a smaller change can vanish in the controller's quantization)."""
    out, *_ = loopback
    arrays, _ = load_log(out)
    steps = np.flatnonzero(arrays["stepped"])
    i = int(steps[steps.size // 2])
    arrays["q"][i, 1] += 2 * 2 * np.pi / 4000
    r = replay(arrays, scenario=sc)
    assert not r.identical and r.first_mismatch == i
