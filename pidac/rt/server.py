"""The plant server: a scenario's plant (:func:`pidac.plants.make_plant`) behind a UDP socket.

A client starts a session with HELLO. The server then builds a fresh plant at the scenario's
initial state (a new random session id, plant time 0) and streams STATE packets carrying the
plant's true angles (:mod:`pidac.rt.packet`).

Real-time mode: sample k is released at the absolute time s_k = s_0 + k·T. At s_k the server
sends STATE k (θ(kT)); the COMMAND answering it is applied as soon as it arrives, the plant
advancing over [kT, (k+1)T] under that torque held (zero-order hold, as in
:func:`pidac.simulate`; the command's latency inside the period is not modelled). A command not
there by s_{k+1} is counted missing and the actuator keeps the previous torque; one arriving
after s_{k+1} is counted late and dropped. Each STATE reports the counts and the lag of the
command for sample k-1 after its tick, which the client uses to lock its phase.

Lockstep mode: the plant advances one sample per COMMAND, as fast as commanded; a repeated
command (the client retrying) is counted duplicated and makes the server send the current
STATE again.

Both modes: payload changes of the scenario happen at their plant times; BRAKE locks the
joints (θ̇ = 0, θ held) until the next torque command; no command applied for ``watchdog``
seconds brakes the arm (status bit ST_WATCHDOG); a plant past ``simulation.bound`` or with a
non-finite state is locked for good (status bit ST_DIVERGED); silence for ``session_idle`` seconds or a BYE
ends the session. A malformed datagram is counted with its reason and otherwise ignored.
"""
from __future__ import annotations

import os
import socket
import threading
from collections import Counter
from dataclasses import dataclass

import numpy as np

from . import packet as pk
from .link import FaultyLink, LinkFaults
from .timing import gc_paused, now_ns, sleep_until, wait_readable

__all__ = ["PlantServer", "ServerOptions"]


@dataclass(frozen=True)
class ServerOptions:
    """How the server runs (times in s, busy-wait tail in ns)."""
    host: str = "127.0.0.1"
    port: int = 0                      # 0: any free port (see PlantServer.address)
    lockstep: bool = False
    faults: LinkFaults | None = None
    busy_ns: int = 200_000
    watchdog: float = 0.01               # s: 5 samples of held torque, then the brake
    session_idle: float = 1.0
    idle_exit: float | None = None     # exit after this long without a session
    max_sessions: int | None = None


def initial_state(sc) -> tuple[np.ndarray, np.ndarray]:
    """Start angle and velocity as :func:`pidac.simulate` draws them (seeded start offset)."""
    s = sc.simulation
    q0 = np.array(s.initial_angle, float)
    if s.initial_perturbation > 0:
        q0 += np.random.default_rng([s.seed, 2]).uniform(-1, 1, q0.size) * s.initial_perturbation
    return q0, np.zeros_like(q0)


class _Session:
    """One client's run: the plant, its sample index k, the held torque, the counters."""

    def __init__(self, sc, addr, lockstep: bool):
        from ..plants import make_plant
        self.plant = make_plant(sc)
        q0, dq0 = initial_state(sc)
        self.plant.reset(q0, dq0)
        self.n, self.dt = self.plant.n, float(sc.simulation.dt)
        self.bound = float(sc.simulation.bound)
        self.events = [(p.t, p.mp) for p in sc.payload]
        self.id = int.from_bytes(os.urandom(4), "little") or 1
        self.addr, self.lockstep = addr, lockstep
        self.k = 0
        self.tau = np.zeros(self.n)
        self.stepped = False
        self.braked = self.watchdog = False
        self.missing = self.late = self.dup = 0
        self.lag_ns = -1
        self.bad = Counter()
        self.diverged_at: float | None = None
        self.last_cmd = now_ns()
        self.end: str | None = None
        self._apply_events()

    @property
    def t(self) -> float:
        """Plant time of sample k: k·T [s] (the product, as pidac.simulate computes it)."""
        return self.k * self.dt

    def _apply_events(self) -> None:
        """Payload changes due by t (t ≥ t_change - 1e-12 s, as pidac.simulate)."""
        while self.events and self.t >= self.events[0][0] - 1e-12:
            self.plant.set_payload(self.events.pop(0)[1])

    def advance(self) -> None:
        """Plant over [kT, (k+1)T] under the held torque (or locked by the brake)."""
        if self.braked or self.diverged_at is not None:
            self.plant.reset(self.plant.q, np.zeros(self.n))
        else:
            self.plant.step(self.tau)
            q, dq = self.plant.q, self.plant.dq
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))) or np.max(np.abs(q)) > self.bound:
                self.diverged_at = (self.k + 1) * self.dt
        self.stepped = True

    def tick(self) -> None:
        """Release sample k + 1: payload changes due, then ready for its command."""
        self.k += 1
        self.stepped = False
        self._apply_events()

    def status(self) -> int:
        """STATE status bits: ST_LOCKSTEP, ST_BRAKED, ST_WATCHDOG, ST_DIVERGED."""
        return ((pk.ST_LOCKSTEP if self.lockstep else 0) | (pk.ST_BRAKED if self.braked else 0)
                | (pk.ST_WATCHDOG if self.watchdog else 0)
                | (pk.ST_DIVERGED if self.diverged_at is not None else 0))

    def state_packet(self) -> bytes:
        """STATE k: θ(kT), status, the command counters and the last command lag."""
        return pk.encode(pk.STATE, session=self.id, seq=self.k, t=self.t, stamp=now_ns(),
                         values=self.plant.q, mode=self.status(), missing=self.missing,
                         late=self.late, duplicated=self.dup, lag_ns=self.lag_ns)

    def command(self, p: pk.Packet, now: int, tick_ns: int | None) -> str:
        """Apply a COMMAND of this session; returns what it was ("applied", "late", ...).

        Only an applied command, or a BRAKE however late (braking is always safe), feeds the
        watchdog.
        """
        if p.seq > self.k:
            self.bad["command for a sample not yet sent"] += 1
            return "bad"
        if p.mode == pk.MODE_BRAKE:
            self.last_cmd = now
            self.braked = True
        if p.seq < self.k:
            if self.lockstep:             # a command repeated because its reply was lost
                self.dup += 1
                return "duplicate"
            self.late += 1
            return "late"
        if self.stepped:
            self.dup += 1
            return "duplicate"
        if tick_ns is not None:
            self.lag_ns = now - tick_ns
        self.last_cmd = now
        self.watchdog = False
        if p.mode == pk.MODE_BRAKE:
            self.braked = True
        else:
            self.braked = False
            self.tau[:] = p.values if p.mode == pk.MODE_TORQUE else 0.0
        self.advance()
        return "applied"

    def summary(self) -> dict:
        """JSON-friendly counts of the session."""
        return {"session": self.id, "samples": self.k + 1, "t_end": self.t,
                "commands_missing": self.missing, "commands_late": self.late,
                "commands_duplicated": self.dup, "malformed": dict(self.bad),
                "diverged_at": self.diverged_at, "ended": self.end}


class PlantServer:
    """The plant of scenario ``sc`` served over UDP (see the module docstring)."""

    def __init__(self, sc, options: ServerOptions = ServerOptions()):
        self.sc, self.o = sc, options
        self.T = float(sc.simulation.dt)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((options.host, options.port))
        except OSError as e:
            self.sock.close()
            raise OSError(f"cannot bind {options.host}:{options.port}: {e.strerror or e}") from None
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.link = FaultyLink(self.sock, options.faults)
        self.sessions: list[dict] = []
        self.stray = Counter()          # malformed or foreign datagrams outside a session
        self._stop = threading.Event()
        self.on_session_end = None      # callback(summary dict), e.g. to print a line
        _Session(sc, None, options.lockstep).advance()   # load the compiled plant before a client waits

    def stop(self) -> None:
        """Ask :meth:`serve` to return (within about 0.1 s)."""
        self._stop.set()

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def _decode(self, data, n, where: Counter):
        """Decode ``data`` or count the reason it is malformed in ``where`` (then None)."""
        try:
            return pk.decode(data, expect_n=n)
        except pk.PacketError as e:
            where[str(e)] += 1
            return None

    def serve(self) -> list[dict]:
        """Serve sessions until :meth:`stop`, ``idle_exit`` or ``max_sessions``; their summaries."""
        o = self.o
        idle_since = now_ns()
        while not self._stop.is_set():
            if o.max_sessions is not None and len(self.sessions) >= o.max_sessions:
                break
            if o.idle_exit is not None and now_ns() - idle_since > o.idle_exit * 1e9:
                break
            addr = self._wait_hello()
            if addr is None:
                continue
            s = _Session(self.sc, addr, o.lockstep)
            with gc_paused():
                (self._lockstep if o.lockstep else self._realtime)(s)
            summ = s.summary() | {"link": self.link.counts()}
            self.sessions.append(summ)
            if self.on_session_end is not None:
                self.on_session_end(summ)
            idle_since = now_ns()
        return self.sessions

    def _wait_hello(self):
        """The address of a client saying HELLO within 0.1 s, or None."""
        wait_readable(self.sock, now_ns() + 100_000_000)
        for data, addr in self.link.receive(0.0):
            p = self._decode(data, None, self.stray)
            if p is not None and p.kind == pk.HELLO:
                return addr
        return None

    def _handle(self, s: _Session, tick_ns: int | None) -> bool:
        """Process every due datagram; True when a command advanced the plant."""
        advanced = False
        for data, addr in self.link.receive(s.t):
            p = self._decode(data, s.n, s.bad)
            if p is None:
                continue
            if addr != s.addr:
                s.bad["datagram from another address"] += 1
            elif p.kind == pk.BYE:
                s.end = "client said BYE"
            elif p.kind == pk.HELLO:
                if s.lockstep:
                    self.link.send(s.state_packet(), s.addr, s.t)
            elif p.kind != pk.COMMAND or p.session != s.id:
                s.bad["not a command of this session"] += 1
            else:
                what = s.command(p, now_ns(), tick_ns)
                advanced |= what == "applied"
                if s.lockstep and what in ("late", "duplicate"):
                    self.link.send(s.state_packet(), s.addr, s.t)   # the client is retrying
        return advanced

    def _idle_check(self, s: _Session, now: int) -> None:
        """Watchdog brake after ``watchdog`` s without an applied command; end after ``session_idle`` s."""
        quiet = now - s.last_cmd
        if quiet > self.o.watchdog * 1e9 and not s.braked:
            s.braked = s.watchdog = True
        if quiet > self.o.session_idle * 1e9 and s.end is None:
            s.end = f"client silent for {self.o.session_idle:g} s"
        if self._stop.is_set() and s.end is None:
            s.end = "server stopped"

    def _realtime(self, s: _Session) -> None:
        """The real-time session loop (module docstring)."""
        T_ns, busy = round(self.T * 1e9), self.o.busy_ns
        s0 = now_ns() + 1_000_000
        tick = sleep_until(s0, busy)
        self.link.send(s.state_packet(), s.addr, s.t)
        while s.end is None:
            deadline = s0 + (s.k + 1) * T_ns
            while True:
                nd = self.link.next_due_ns()
                wait_readable(self.sock, deadline if nd is None else min(deadline, nd), busy)
                self._handle(s, tick)
                if now_ns() >= deadline:
                    break
            if not s.stepped:
                s.missing += 1
                s.advance()
            s.tick()
            tick = now_ns()
            self.link.send(s.state_packet(), s.addr, s.t)
            self._idle_check(s, tick)

    def _lockstep(self, s: _Session) -> None:
        """The lockstep session loop: one sample per command."""
        self.link.send(s.state_packet(), s.addr, s.t)
        while s.end is None:
            nd = self.link.next_due_ns()
            lim = now_ns() + 50_000_000
            wait_readable(self.sock, lim if nd is None else min(lim, nd))
            if self._handle(s, None):
                s.tick()
                self.link.send(s.state_packet(), s.addr, s.t)
            self._idle_check(s, now_ns())


def serve_forever_line(summary: dict) -> str:
    """One line describing an ended session (what the CLI prints)."""
    bad = sum(summary["malformed"].values())
    div = f", diverged at {summary['diverged_at']:.3f} s" if summary["diverged_at"] is not None else ""
    return (f"session {summary['session']:08x}: {summary['samples']} samples, t = {summary['t_end']:.3f} s, "
            f"commands missing {summary['commands_missing']}, late {summary['commands_late']}, "
            f"duplicated {summary['commands_duplicated']}, malformed {bad}{div}; {summary['ended']}")

