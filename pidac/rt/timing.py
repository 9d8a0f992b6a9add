"""Real-time timing: sleeping to absolute deadlines, optional SCHED_FIFO and CPU pinning.

A periodic loop releases sample k at the absolute time d_k = d_0 + k·T on the monotonic clock
(not after ``sleep(T)``, whose errors would accumulate). :func:`sleep_until` sleeps until
d_k - tail and spins for the last ``tail`` nanoseconds, because an ordinary sleep wakes up
late by the timer slack and the scheduler's latency; the spin trades CPU for a wake-up on
time. :func:`wait_readable` does the same while watching a socket.

:func:`request_realtime` asks for ``SCHED_FIFO`` and a CPU set where the OS allows it and
falls back quietly, recording what was granted (:class:`Grant`).
"""
from __future__ import annotations

import gc
import os
import select
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass

__all__ = [
    "Grant",
    "gc_paused",
    "now_ns",
    "realtime",
    "request_realtime",
    "sleep_until",
    "wait_readable",
]

now_ns = time.monotonic_ns


def sleep_until(deadline_ns: int, busy_ns: int = 0) -> int:
    """Return at the absolute monotonic time ``deadline_ns`` [ns] or later, never earlier.

    Sleeps until ``deadline_ns - busy_ns``, then spins on the clock. Returns the time it
    returned at [ns].
    """
    t = now_ns()
    rest = deadline_ns - busy_ns - t
    if rest > 0:
        time.sleep(rest * 1e-9)
    t = now_ns()
    while t < deadline_ns:
        t = now_ns()
    return t


def wait_readable(sock, deadline_ns: int, busy_ns: int = 0, spin_from_ns: int | None = None) -> bool:
    """Wait until ``sock`` has a datagram (True) or the absolute ``deadline_ns`` passed (False).

    Blocks in ``select`` until ``spin_from_ns`` (default ``deadline_ns - busy_ns``), then polls
    without blocking until the deadline: a datagram arriving while it polls is seen at once,
    not after the scheduler's wake-up latency.
    """
    spin = deadline_ns - busy_ns if spin_from_ns is None else spin_from_ns
    while True:
        t = now_ns()
        if t >= deadline_ns:
            return False
        block = min(spin, deadline_ns) - t
        r, _, _ = select.select([sock], [], [], block * 1e-9 if block > 0 else 0.0)
        if r:
            return True


@dataclass(frozen=True)
class Grant:
    """What the OS granted of a real-time request (JSON-friendly via :meth:`as_dict`)."""
    fifo_requested: bool
    fifo_granted: bool
    priority: int
    cpus_requested: tuple | None
    cpus: tuple
    note: str

    def as_dict(self) -> dict:
        """The grant as a plain dict."""
        return asdict(self)


def request_realtime(fifo: bool = False, priority: int = 10, cpus=None) -> Grant:
    """Ask for ``SCHED_FIFO`` at ``priority`` and affinity to ``cpus``; fall back quietly.

    Returns the :class:`Grant`, with the reason for anything refused in ``note``.
    """
    notes = []
    granted = False
    if fifo:
        try:
            lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(lo, min(hi, priority))))
            granted = True
        except (AttributeError, OSError) as e:
            notes.append(f"SCHED_FIFO refused ({getattr(e, 'strerror', None) or e})")
    req = tuple(sorted(cpus)) if cpus is not None else None
    if req is not None:
        try:
            os.sched_setaffinity(0, req)
        except (AttributeError, OSError, ValueError) as e:
            notes.append(f"CPU set {list(req)} refused ({getattr(e, 'strerror', None) or e})")
    try:
        have = tuple(sorted(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        have = ()
    return Grant(fifo, granted, priority if granted else 0, req, have, "; ".join(notes))


@contextmanager
def realtime(fifo: bool = False, priority: int = 10, cpus=None):
    """:func:`request_realtime` for the block; the previous policy and CPU set are restored."""
    try:
        old_pol, old_par = os.sched_getscheduler(0), os.sched_getparam(0)
        old_cpus = os.sched_getaffinity(0)
    except (AttributeError, OSError):
        old_pol = old_par = old_cpus = None
    g = request_realtime(fifo, priority, cpus)
    try:
        yield g
    finally:
        if old_pol is not None:
            try:
                if g.fifo_granted:
                    os.sched_setscheduler(0, old_pol, old_par)
                if g.cpus_requested is not None:
                    os.sched_setaffinity(0, old_cpus)
            except OSError:
                pass


@contextmanager
def gc_paused():
    """No cyclic garbage collection inside the block (a collection pauses the loop for ms)."""
    was = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
