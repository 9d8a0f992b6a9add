"""A link-fault emulator around the plant server's UDP socket: loss, delay, duplicates, reordering.

Each direction (server → client and client → server) draws its own seeded random numbers, so
a run is reproducible for a given ``seed``. While the session's plant time t is inside
[``start``, ``end``), every datagram is, in this order:

- dropped with probability ``loss``;
- otherwise sent (or delivered) twice with probability ``duplicate``;
- each copy held back with probability ``reorder`` until the next datagram has gone (so the
  two swap places; a held datagram goes out at the latest ``hold_max`` later);
- delayed by ``delay`` seconds.

Outside the window the link is perfect. The server waits for :meth:`FaultyLink.next_due_ns`
as well as for its own deadlines, so delayed datagrams go out on time.
"""
from __future__ import annotations

import heapq
import math
import socket
from dataclasses import dataclass

import numpy as np

from .timing import now_ns

__all__ = ["FaultyLink", "LinkFaults"]


@dataclass(frozen=True)
class LinkFaults:
    """Link faults (probabilities per datagram, delay in s, window in plant time [s])."""
    loss: float = 0.0
    delay: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    start: float = 0.0
    end: float = math.inf
    seed: int = 0
    hold_max: float = 0.01

    def __post_init__(self):
        """Reject probabilities outside [0, 1], a delay outside [0, 10] s, an empty window."""
        for k in ("loss", "duplicate", "reorder"):
            v = getattr(self, k)
            if not 0 <= v <= 1:
                raise ValueError(f"link fault {k} must be a probability in [0, 1], got {v}")
        if not (math.isfinite(self.delay) and 0 <= self.delay <= 10):
            raise ValueError(f"link fault delay must be in [0, 10] s, got {self.delay}")
        if not (self.start >= 0 and self.end > self.start):
            raise ValueError(f"link fault window must have 0 <= start < end, got [{self.start}, {self.end})")

    @property
    def any(self) -> bool:
        """True if any fault is switched on."""
        return self.loss > 0 or self.delay > 0 or self.duplicate > 0 or self.reorder > 0


class _Direction:
    """One direction of the link: decides the fate of each datagram, queues the delayed ones."""

    def __init__(self, f: LinkFaults, seed):
        self.f = f
        self.rng = np.random.default_rng(seed)
        self.queue: list = []          # heap of (due_ns, order, datagram, address)
        self.held = None               # (datagram, address, held since [ns]) waiting for the next
        self.n = 0
        self.dropped = self.duplicated = self.reordered = self.delayed = 0

    def _push(self, due, data, addr):
        """Queue ``data`` for ``addr`` at ``due`` [ns] (ties keep their order)."""
        self.n += 1
        heapq.heappush(self.queue, (due, self.n, data, addr))

    def offer(self, data, addr, t: float, now: int) -> None:
        """Decide the fate of one datagram at plant time ``t`` (module docstring) and queue it."""
        f = self.f
        if not (f.any and f.start <= t < f.end):
            self._push(now, data, addr)
            self._release_held(now)
            return
        u = self.rng.random(4)
        if u[0] < f.loss:
            self.dropped += 1
            return
        copies = 2 if u[1] < f.duplicate else 1
        self.duplicated += copies - 1
        due = now + int(f.delay * 1e9)
        self.delayed += f.delay > 0
        for c in range(copies):
            if self.held is None and u[2 + c] < f.reorder:
                self.held = (data, addr, now)
                self.reordered += 1
            else:
                self._push(due, data, addr)
                self._release_held(due)

    def _release_held(self, due):
        """Queue the datagram held back for reordering, due at ``due`` [ns]."""
        if self.held is not None:
            data, addr, _ = self.held
            self.held = None
            self._push(due, data, addr)

    def due(self, now: int) -> list:
        """The datagrams due at ``now`` [ns], in order; a datagram held too long is released."""
        if self.held is not None and now - self.held[2] >= self.f.hold_max * 1e9:
            self._release_held(now)
        out = []
        while self.queue and self.queue[0][0] <= now:
            _, _, data, addr = heapq.heappop(self.queue)
            out.append((data, addr))
        return out

    def next_due(self) -> int | None:
        """When the next queued or held datagram is due [ns], or None."""
        cands = [self.queue[0][0]] if self.queue else []
        if self.held is not None:
            cands.append(self.held[2] + int(self.f.hold_max * 1e9))
        return min(cands) if cands else None

    def counts(self) -> dict:
        """What this direction did: dropped, duplicated, reordered, delayed datagrams."""
        return {"dropped": self.dropped, "duplicated": self.duplicated,
                "reordered": self.reordered, "delayed": int(self.delayed)}


class FaultyLink:
    """The server's socket I/O with :class:`LinkFaults` applied (a plain socket if None)."""

    def __init__(self, sock: socket.socket, faults: LinkFaults | None = None):
        self.sock = sock
        self.faults = faults if faults is not None else LinkFaults()
        s = self.faults.seed
        self.out = _Direction(self.faults, [s, 1])
        self.inc = _Direction(self.faults, [s, 2])
        self._buf = bytearray(2048)

    def send(self, data: bytes, addr, t: float) -> None:
        """Send ``data`` to ``addr`` at plant time ``t`` (faults permitting)."""
        now = now_ns()
        self.out.offer(data, addr, t, now)
        self.flush(now)

    def flush(self, now: int | None = None) -> None:
        """Send the delayed datagrams that are due."""
        for data, addr in self.out.due(now_ns() if now is None else now):
            try:
                self.sock.sendto(data, addr)
            except OSError:
                pass                    # the far end is gone: UDP does not care

    def receive(self, t: float) -> list:
        """Every datagram that arrived (faults applied at plant time ``t``) and is now due."""
        now = now_ns()
        while True:
            try:
                m, addr = self.sock.recvfrom_into(self._buf)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionError:
                continue                # an ICMP error from an earlier send
            self.inc.offer(bytes(self._buf[:m]), addr, t, now)
        self.flush(now)
        return self.inc.due(now)

    def next_due_ns(self) -> int | None:
        """When the next delayed datagram of either direction is due [ns], or None."""
        a, b = self.out.next_due(), self.inc.next_due()
        return b if a is None else a if b is None else min(a, b)

    def counts(self) -> dict:
        """Per direction (to_client, to_server): what the link did to the datagrams."""
        return {"to_client": self.out.counts(), "to_server": self.inc.counts()}
