"""Timing helpers (pidac.rt.timing): deadlines are never returned early; real-time requests fall
back quietly and say what was granted. No assertion here is about how fast anything is."""
from __future__ import annotations

import gc
import os
import socket

import pytest

from pidac.rt import timing


@pytest.mark.parametrize("busy", [0, 50_000, 10**9])
def test_sleep_until_never_returns_before_the_deadline(busy):
    for _ in range(20):
        d = timing.now_ns() + 300_000
        back = timing.sleep_until(d, busy)
        assert back >= d and timing.now_ns() >= d


def test_a_deadline_in_the_past_returns_at_once():
    d = timing.now_ns() - 10**9
    assert timing.sleep_until(d, 10**6) >= d


def test_wait_readable_sees_a_datagram_and_times_out_without_one():
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    a.setblocking(False)
    d = timing.now_ns() + 2_000_000
    assert timing.wait_readable(a, d, 500_000) is False and timing.now_ns() >= d
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.sendto(b"x", a.getsockname())
    assert timing.wait_readable(a, timing.now_ns() + 10**9, 0) is True
    a.close()
    b.close()


def test_refused_fifo_and_cpu_set_fall_back_and_say_why(monkeypatch):
    def refuse(*_):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(os, "sched_setaffinity", refuse)
    g = timing.request_realtime(fifo=True, priority=30, cpus=[0])
    assert g.fifo_requested and not g.fifo_granted and g.priority == 0
    assert g.cpus_requested == (0,) and g.cpus == tuple(sorted(os.sched_getaffinity(0)))
    assert "SCHED_FIFO refused (Operation not permitted)" in g.note and "CPU set [0] refused" in g.note
    assert g.as_dict()["fifo_granted"] is False


def test_nothing_requested_changes_nothing():
    before = os.sched_getscheduler(0), os.sched_getaffinity(0)
    with timing.realtime() as g:
        assert not g.fifo_requested and g.cpus_requested is None and g.note == ""
        assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


def test_realtime_restores_the_cpu_set():
    before = os.sched_getaffinity(0)
    one = min(before)
    with timing.realtime(cpus=[one]) as g:
        assert g.cpus == (one,) and os.sched_getaffinity(0) == {one}
    assert os.sched_getaffinity(0) == before


def test_gc_paused_restores_the_collector():
    assert gc.isenabled()
    with timing.gc_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
