"""The controller's side of the UDP link: a :class:`pidac.rt.driver.Driver` for the plant server.

``read()`` drains the socket and returns the newest valid STATE (t, θ). Every datagram is
checked (:func:`pidac.rt.packet.decode`) and classified:

- malformed: rejected, counted by reason;
- duplicate: a (session, seq) already received;
- reordered: a seq below the highest one received in its session;
- late: arrived after a newer STATE (never used);
- a new session id: the plant restarted (``session`` changes; the old session's stragglers are
  counted late).

Lost STATEs are the gaps in the received seqs of a session (:meth:`UdpDriver.stats`).
``write(tau)`` answers the newest STATE once (writing again for the same STATE, as a hold does,
sends nothing: the server keeps the last command anyway). ``brake()`` sends a BRAKE command.
With no STATE for ``hello_interval`` the driver says HELLO again, so a restarted server starts a
new session. In lockstep mode ``read()`` waits for the reply to the last command and repeats
the command every ``retry`` seconds until it comes, at most ``lockstep_timeout`` (default 2 s).
The plant waits for the command in lockstep, so a slow reply (a loaded machine) changes nothing
and the wait is long; only a server that stays silent that long is taken as gone (a
``lockstep_timeout`` event), and then each later read waits just ``retry`` until a reply comes
again, so a run against a dead server does not wait the full bound on every sample.

Every unique STATE received is kept (session, seq, t, θ): the plant's true angles, for the
tracking error.
"""
from __future__ import annotations

import socket
from collections import Counter

import numpy as np

from . import packet as pk
from .timing import now_ns, wait_readable

__all__ = ["NoServer", "UdpDriver"]


class NoServer(ConnectionError):
    """No plant server answered."""


class UdpDriver:
    """Driver over UDP to a :class:`pidac.rt.server.PlantServer` (see the module docstring)."""

    def __init__(self, host: str, port: int, n: int, *, capacity: int = 100_000,
                 hello_interval: float = 0.05, retry: float = 0.005, lockstep_timeout: float = 2.0):
        self.n = int(n)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((host, int(port)))
        self.sock.setblocking(False)
        self._buf = bytearray(2048)
        self.hello_interval, self.retry, self.lockstep_timeout = hello_interval, retry, lockstep_timeout
        self.q = np.zeros(self.n)
        self.t = -np.inf
        self.session = 0
        self.seq = -1                    # newest STATE of the session
        self.status = 0
        self.lag_ns = -1
        self._answered = -1              # the seq the last command answered
        self._overdue = False            # lockstep: the last reply never came within the bound
        self._last_cmd = b""
        self._last_state_ns = 0
        self._last_hello_ns = 0
        self._seen: set = set()
        self._old_sessions: set = set()
        self._srv = (0, 0, 0)            # server counters of this session (missing, late, dup)
        self._srv_done = Counter()       # the same, summed over ended sessions, and commands lost
        self._sent_session = 0
        self._cmd_lost = 0               # commands of this session that did not act (lost or late)
        self._cmd_lost_seen = 0
        self._cmd_lost_done = 0
        self.counts = Counter()
        self._unused = 0                 # STATEs accepted since the last read()
        self.malformed = Counter()
        self._events: list = []
        self._sessions: list = []        # (id, first seq, last seq, unique received)
        self.log_session = np.zeros(capacity, np.uint32)
        self.log_seq = np.zeros(capacity, np.int64)
        self.log_t = np.zeros(capacity)
        self.log_q = np.zeros((capacity, self.n))
        self.log_stamp = np.zeros(capacity, np.int64)     # server's clock at sending [ns]
        self.log_arrival = np.zeros(capacity, np.int64)   # this end's clock when read [ns]
        self.log_missing = np.zeros(capacity, np.int64)   # server's count of commands missing
        self.log_n = 0

    # ---------------------------------------------------------------- connection
    def connect(self, timeout: float = 5.0) -> int:
        """Say HELLO until the first STATE arrives; returns its arrival time [ns]."""
        end = now_ns() + int(timeout * 1e9)
        while now_ns() < end:
            self._send(pk.encode(pk.HELLO))
            wait_readable(self.sock, min(end, now_ns() + int(self.hello_interval * 1e9)))
            if self._drain():
                return now_ns()
        raise NoServer(f"no plant server answered at {self.sock.getpeername()[0]}:"
                       f"{self.sock.getpeername()[1]} within {timeout:g} s")

    def _send(self, data: bytes) -> None:
        """Send one datagram; a refused or full socket is counted, never raised (UDP may drop)."""
        try:
            self.sock.send(data)
        except OSError:                   # refused (no server yet) or buffer full: UDP drops
            self.counts["send_errors"] += 1

    @property
    def lockstep(self) -> bool:
        """True when the server said it runs in lockstep."""
        return bool(self.status & pk.ST_LOCKSTEP)

    # ---------------------------------------------------------------- receiving
    def _drain(self) -> bool:
        """Read every queued datagram; True if a newer STATE arrived."""
        fresh = False
        while True:
            try:
                m = self.sock.recv_into(self._buf)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionError:       # ICMP: nobody listens (the server is down)
                self.counts["refused"] += 1
                continue
            fresh |= self._accept(memoryview(self._buf)[:m])
        return fresh

    def _accept(self, data) -> bool:
        """Classify one datagram (module docstring); True if it is a newer STATE of the session."""
        try:
            p = pk.decode(data, expect_n=self.n)
        except pk.PacketError as e:
            self.malformed[str(e)] += 1
            self._events.append(("malformed", str(e), 1))
            return False
        if p.kind != pk.STATE:
            why = f"unexpected {pk.KIND_NAMES[p.kind]} from the server"
            self.malformed[why] += 1
            self._events.append(("malformed", why, 1))
            return False
        if p.session != self.session:
            if p.session in self._old_sessions:
                self._count("late", f"STATE {p.seq} of the ended session {p.session:08x}")
                return False
            self._new_session(p.session)
        if p.seq in self._seen:
            self._count("duplicates", f"STATE {p.seq} again", "duplicate")
            return False
        self._seen.add(p.seq)
        self._record(p)
        if p.seq < self.seq:
            self._count("reordered", f"STATE {p.seq} after {self.seq}")
            self._count("late", f"STATE {p.seq} after {self.seq}")
            return False
        for bit, kind in ((pk.ST_WATCHDOG, "server_watchdog"), (pk.ST_DIVERGED, "plant_diverged")):
            if p.mode & bit and not self.status & bit:
                self._events.append((kind, f"plant server status at t = {p.t:.3f} s", 1))
        self.seq, self.t, self.status, self.lag_ns = p.seq, p.t, p.mode, p.lag_ns
        self.q[:] = p.values
        self._srv = (p.missing, p.late, p.duplicated)
        # ticks 1..seq each applied a command or missed one; the commands sent before this STATE
        # that were not applied were lost or late
        self._cmd_lost = max(0, self._sent_session - p.seq + p.missing)
        self._last_state_ns = now_ns()
        self.counts["states"] += 1
        self._unused += 1
        return True

    def _count(self, key: str, detail: str, kind: str | None = None) -> None:
        """Count ``key`` and log an event ``kind`` (default ``key``)."""
        self.counts[key] += 1
        self._events.append((kind or key, detail, 1))

    def _new_session(self, sid: int) -> None:
        """The plant restarted: start counting the new session, remember the old one."""
        if self.session:
            self._old_sessions.add(self.session)
            self._close_session()
            self._events.append(("restart", f"plant session {sid:08x} replaces {self.session:08x}", 1))
        self.session, self.seq, self.t = sid, -1, -np.inf
        self._answered, self._seen = -1, set()
        self._sent_session = self._cmd_lost = self._cmd_lost_seen = 0
        self._sessions.append([sid, None, None, 0])

    def _close_session(self) -> None:
        """Add the ended session's server counters (and commands lost) to the totals."""
        for k, v in zip(("commands_missing", "commands_late", "commands_duplicated"), self._srv):
            self._srv_done[k] += v
        self._srv_done["commands_lost"] += max(0, self._cmd_lost - self._srv[1])
        self._srv = (0, 0, 0)

    def _record(self, p: pk.Packet) -> None:
        """Keep the STATE's true angles and its seq range for the lost-packet count."""
        s = self._sessions[-1]
        s[1] = p.seq if s[1] is None else min(s[1], p.seq)
        s[2] = p.seq if s[2] is None else max(s[2], p.seq)
        s[3] += 1
        i = self.log_n
        if i < self.log_seq.size:
            self.log_session[i], self.log_seq[i], self.log_t[i] = p.session, p.seq, p.t
            self.log_q[i] = p.values
            self.log_stamp[i], self.log_arrival[i] = p.stamp, now_ns()
            self.log_missing[i] = p.missing
            self.log_n = i + 1

    def _hello_if_silent(self) -> None:
        """HELLO again (at most every ``hello_interval``) while no STATE arrives."""
        now = now_ns()
        if (now - self._last_state_ns > self.hello_interval * 1e9
                and now - self._last_hello_ns > self.hello_interval * 1e9):
            self._last_hello_ns = now
            self._send(pk.encode(pk.HELLO))

    # ---------------------------------------------------------------- Driver
    def wait(self, deadline_ns: int, spin_from_ns: int) -> tuple[bool, bool]:
        """Wait for a fresh STATE until ``deadline_ns``: (fresh, it was already there)."""
        if self._drain() or self.seq > self._answered:
            return True, True
        while wait_readable(self.sock, deadline_ns, spin_from_ns=spin_from_ns):
            if self._drain():
                return True, False
        return False, False

    def read(self) -> tuple[float, np.ndarray]:
        """(t, θ) of the newest STATE (the previous one again if none arrived); the newer
        STATEs that arrived since the last read but one are counted late (never used)."""
        self._drain()
        if self.lockstep and self._answered >= 0 and self.seq <= self._answered:
            self._await_reply()
        self._hello_if_silent()
        if self._unused > 1:
            self.counts["late"] += self._unused - 1
            self._events.append(("late", f"{self._unused - 1} STATE(s) before {self.seq} never used",
                                 self._unused - 1))
        self._unused = 0
        return self.t, self.q

    def _await_reply(self) -> None:
        """Lockstep: wait for the reply to the last command, repeating it every ``retry`` s
        (module docstring: at most ``lockstep_timeout``, or ``retry`` once a reply was overdue)."""
        start = now_ns()
        end = start + int((self.retry if self._overdue else self.lockstep_timeout) * 1e9)
        while self.seq <= self._answered and now_ns() < end:
            nxt = min(end, now_ns() + int(self.retry * 1e9))
            while self.seq <= self._answered and wait_readable(self.sock, nxt):
                self._drain()
            if self.seq <= self._answered and self._last_cmd:
                self.counts["retries"] += 1
                self._send(self._last_cmd)
        late = self.seq <= self._answered
        if late and not self._overdue:
            self._count("lockstep_timeouts", f"no reply to command {self._answered} within "
                        f"{(now_ns() - start) / 1e9:.3g} s", "lockstep_timeout")
        self._overdue = late

    def _command(self, mode: int, tau) -> None:
        """Send a COMMAND answering the newest STATE, once per STATE."""
        if self.seq < 0 or self.seq == self._answered:
            return
        self._last_cmd = pk.encode(pk.COMMAND, session=self.session, seq=self.seq, t=self.t,
                                   stamp=now_ns(), values=tau, mode=mode)
        self._answered = self.seq
        self._send(self._last_cmd)
        self._sent_session += 1
        self.counts["commands"] += 1

    def write(self, tau) -> None:
        """Torque command answering the newest STATE (once per STATE)."""
        self._command(pk.MODE_TORQUE, tau)

    def brake(self) -> None:
        """Lock the joints until the next torque command."""
        self._command(pk.MODE_BRAKE, np.zeros(self.n))

    def close(self) -> None:
        """Say BYE (three times: UDP may lose one) and close the socket."""
        for _ in range(3):
            self._send(pk.encode(pk.BYE))
        self.sock.close()

    # ---------------------------------------------------------------- reporting
    def events(self) -> list:
        """Link events since the last call: (kind, detail, count)."""
        ev, self._events = self._events, []
        return ev

    def lost(self) -> int:
        """Commands sent that did not act (lost or late, by the server's counts) since the last call."""
        d = max(0, self._cmd_lost - self._cmd_lost_seen)
        self._cmd_lost_seen = max(self._cmd_lost_seen, self._cmd_lost)
        return d

    def stats(self) -> dict:
        """Counts over the run: STATEs lost (gaps), late, duplicated, reordered, malformed;
        the server's command counts; sessions seen."""
        lost = sum((s[2] - s[1] + 1) - s[3] for s in self._sessions if s[1] is not None)
        srv = Counter(self._srv_done)
        for k, v in zip(("commands_missing", "commands_late", "commands_duplicated"), self._srv):
            srv[k] += v
        srv["commands_lost"] += max(0, self._cmd_lost - self._srv[1])
        return {"states_received": self.counts["states"], "states_lost": int(lost),
                "states_late": self.counts["late"], "states_duplicated": self.counts["duplicates"],
                "states_reordered": self.counts["reordered"], "malformed": dict(self.malformed),
                "commands_sent": self.counts["commands"], "retries": self.counts["retries"],
                **{k: int(v) for k, v in srv.items()},
                "sessions": [f"{s[0]:08x}" for s in self._sessions]}

    def true_angles(self):
        """(session, seq, t, θ) of every unique STATE received, in arrival order."""
        n = self.log_n
        return self.log_session[:n], self.log_seq[:n], self.log_t[:n], self.log_q[:n]

    def arrivals(self):
        """(server's send stamp, arrival here) [ns] and the server's count of commands missing
        so far, of every unique STATE received; stamp and arrival differ by the one-way latency
        only when both ends share a clock (one host)."""
        n = self.log_n
        return self.log_stamp[:n], self.log_arrival[:n], self.log_missing[:n]
