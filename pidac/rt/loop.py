"""The real-time control loop over any :class:`pidac.rt.driver.Driver`, and its per-sample log.

Sample i is scheduled at the absolute time d_i on the monotonic clock, d_{i+1} = d_i + T.

- A plain driver: sleep until d_i (busy-wait tail), ``read()``, step, ``write()``.
- A driver with ``wait()`` (the UDP driver, whose readings arrive on the plant's clock):
  sleep until d_i - W, then poll for a fresh reading until D_i - ``budget``; when it is
  there, spin until d_i and release the sample (a reading later than d_i releases it at once:
  a late reading delays the sample, it does not put the loop a sample behind the plant).
  A phase lock moves d_i (at most ``slew`` per sample) so that readings arrive ``lead``
  before d_i: the plant server's own jitter, up to ``lead``, then does not reach the loop's
  period. A reading that keeps arriving before the window makes the loop measure the next
  arrival and re-anchor there.
- Lockstep (the plant waits for the controller): ``read()`` waits for the reply; with
  ``pace=False`` the loop does not sleep at all.

Per sample: read → safe-stop check (:class:`pidac.rt.driver.Supervisor`) → ``tau =
ctl.step(q, t)`` (after ``ctl.reset()`` on a resume) → check → write. The log keeps the
schedule, release and write times, the reading (t, q) given to the controller, its torque and
flags, what was written, and every event. The deadline D_i of sample i is d_i + T/2 for a
plain driver; for a waiting driver it is d_i + T - 2·lead: readings arrive ``lead`` before
d_i, so the plant's next sample is due about T - lead after d_i, less the command's own
transit (another ``lead`` allowed). A sample misses its deadline when its command is written
after D_i, or when it has no fresh reading though the expected one was not lost on the link
(decided after the run, :func:`pidac.rt.report.deadline_misses`). When the loop
falls more than a period behind it skips the missed slots (counted in ``skipped``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .driver import BRAKE, STEP, SafeStopPolicy, Supervisor, actuate
from .timing import now_ns, sleep_until

#: per-sample link and safety events, one bit each (RunLog.link)
LINK_BITS = {"stale": 1, "late": 2, "duplicate": 4, "reordered": 8, "malformed": 16, "restart": 32,
             "commands_lost": 64, "server_watchdog": 128, "plant_diverged": 256, "safe_stop": 512,
             "resume": 1024, "nonfinite_command": 2048, "relock": 4096, "overrun": 8192,
             "lockstep_timeout": 16384}

__all__ = ["LINK_BITS", "LoopOptions", "RunLog", "run_loop"]


@dataclass(frozen=True)
class LoopOptions:
    """Timing of the loop [ns] and the phase lock's gain (fraction of the error per sample)."""
    busy_ns: int = 200_000
    window_ns: int = 400_000
    lead_ns: int = 150_000
    budget_ns: int = 200_000
    slew_ns: int = 2_000
    gain: float = 0.05
    pace: bool = True


@dataclass
class RunLog:
    """Per-sample arrays of one run (times in ns on the monotonic clock, angles rad, torques N m)."""
    n: int
    size: int
    sched: np.ndarray = None           # d_i
    deadline: np.ndarray = None        # D_i
    release: np.ndarray = None
    written: np.ndarray = None
    t: np.ndarray = None               # plant time of the reading given to the controller [s]
    q: np.ndarray = None               # (size, n) that reading
    tau_ctl: np.ndarray = None         # (size, n) controller output (NaN: not stepped)
    tau_sent: np.ndarray = None        # (size, n) written (NaN: brake)
    flags: np.ndarray = None           # controller flags
    action: np.ndarray = None          # STEP, HOLD, ZERO, BRAKE
    fresh: np.ndarray = None
    early: np.ndarray = None           # the reading was there before the wait began (phase lock)
    stepped: np.ndarray = None         # ctl.step() was called
    reset: np.ndarray = None           # ctl.reset() before this sample's step
    seq: np.ndarray = None             # the reading's seq (-1 if the driver has none)
    session: np.ndarray = None         # the driver's session (0 if it has none)
    expect: np.ndarray = None          # seq expected when no fresh reading came (-1 otherwise)
    link: np.ndarray = None            # OR of LINK_BITS of the sample's events
    events: list = field(default_factory=list)   # (i, release ns, kind, detail)
    count: int = 0
    skipped: int = 0
    safe_stops: int = 0

    def __post_init__(self):
        """Allocate every array for ``size`` samples of ``n`` joints (NaN where "not set")."""
        s, n = self.size, self.n
        for k in ("sched", "deadline", "release", "written"):
            setattr(self, k, np.zeros(s, np.int64))
        self.t = np.full(s, np.nan)
        self.q = np.full((s, n), np.nan)
        self.tau_ctl = np.full((s, n), np.nan)
        self.tau_sent = np.full((s, n), np.nan)
        self.flags = np.zeros(s, np.int64)
        self.action = np.zeros(s, np.int8)
        self.fresh = np.zeros(s, bool)
        self.stepped = np.zeros(s, bool)
        self.early = np.zeros(s, bool)
        self.reset = np.zeros(s, bool)
        self.seq = np.full(s, -1, np.int64)
        self.session = np.zeros(s, np.int64)
        self.expect = np.full(s, -1, np.int64)
        self.link = np.zeros(s, np.int64)

    ARRAYS = ("sched", "deadline", "release", "written", "t", "q", "tau_ctl", "tau_sent", "flags", "action",
              "fresh", "early", "stepped", "reset", "seq", "session", "expect", "link")

    def arrays(self) -> dict:
        """The filled part of every array, by name."""
        return {k: getattr(self, k)[:self.count] for k in self.ARRAYS}


class _Phase:
    """Pacing of the loop: the schedule d_i, its phase lock onto the arrival of readings."""

    def __init__(self, driver, o: LoopOptions, T: int, d0: int):
        self.o, self.T, self.d = o, T, d0
        self.waits = hasattr(driver, "wait") and o.pace and not getattr(driver, "lockstep", False)
        self.D = T - 2 * o.lead_ns if self.waits else T // 2
        if self.D - o.budget_ns <= 0:
            raise ValueError(f"loop timing: T - 2·lead - budget = {(self.D - o.budget_ns) / 1e3:g} µs "
                             "leaves no time")
        self.driver = driver
        self.n_early = 0
        self.search = False
        self.early = False
        self.ws = self.arrival = d0

    def wait(self) -> int:
        """Wait for sample i (d = d_i); returns the release time [ns]."""
        o, d = self.o, self.d
        if not self.waits:
            return sleep_until(d, o.busy_ns) if o.pace else now_ns()
        if self.search:                    # measure the next arrival
            ws = now_ns()
            _, self.early = self.driver.wait(ws + 2 * self.T, ws)
            self.ws, self.arrival = ws, now_ns()
            return self.arrival
        self.ws = sleep_until(d - o.window_ns)
        fresh, self.early = self.driver.wait(d + self.D - o.budget_ns, self.ws)
        self.arrival = now_ns()
        return sleep_until(d, o.window_ns) if fresh else self.arrival

    def next(self, fresh: bool, events: list, i: int, rel: int) -> None:
        """Advance to d_{i+1}, corrected by the phase lock."""
        o, d = self.o, self.d
        if not self.waits:
            self.d = d + self.T
            return
        if self.search and fresh and not self.early:
            self.search = False
            events.append((i, rel, "relock", "schedule re-anchored at the arrival of a reading"))
            self.d = self.arrival + o.lead_ns + self.T
            return
        err = 0
        target = d - o.lead_ns
        if fresh and not self.early:
            err = self.arrival - target
            self.n_early = 0
        elif fresh and self.ws < d - o.window_ns + (o.window_ns - o.lead_ns) // 2:
            err = self.ws - target        # it came before a wait begun on time: at most this
            self.n_early += 1
            if self.n_early >= 3:
                self.search, self.n_early = True, 0
        self.d = d + self.T + max(-o.slew_ns, min(o.slew_ns, int(o.gain * err)))

    def skip_overrun(self, log, i: int, rel: int) -> None:
        """After an overrun, move d past the slots already gone (counted as skipped)."""
        behind = (now_ns() - self.d) // self.T
        if behind >= 1 and self.o.pace:
            self.d += behind * self.T
            log.skipped += int(behind)
            log.events.append((i, rel, "overrun", f"{behind} sample slots skipped"))


def run_loop(driver, ctl, samples: int, dt: float, policy: SafeStopPolicy = SafeStopPolicy(),
             options: LoopOptions = LoopOptions(), start_ns: int | None = None) -> RunLog:
    """Run ``samples`` samples of ``ctl`` (``step(q, t)``, ``reset()``, ``flags``) on ``driver``."""
    n = int(ctl.n)
    log = RunLog(n, samples)
    sup = Supervisor(policy)
    T = round(dt * 1e9)
    has_lost, has_events = hasattr(driver, "lost"), hasattr(driver, "events")
    pace = _Phase(driver, options, T, now_ns() + T if start_ns is None else start_ns)
    last = np.zeros(n)
    nan = np.full(n, np.nan)
    t_prev, session = -np.inf, getattr(driver, "session", None)
    for i in range(samples):
        d = pace.d
        rel = pace.wait()
        t, q = driver.read()
        sess = getattr(driver, "session", None)
        restart = sess != session
        session = sess
        fresh = restart or t > t_prev
        if fresh:
            t_prev = t
        lost = driver.lost() if has_lost else 0
        action, reset = sup.before(rel, fresh, restart, lost)
        tau = nan
        stepped = action == STEP
        reset = reset and stepped
        if stepped:
            if reset:
                ctl.reset()
            tau = ctl.step(q, t)
            log.flags[i] = ctl.flags
            action = sup.after(tau, ctl.flags)
        sent = actuate(driver, action, tau, last)
        if action != BRAKE:
            last[:] = sent
        log.deadline[i] = d + pace.D
        _log_sample(log, i, d, rel, now_ns(), t, q, tau, sent, action, fresh, stepped, reset,
                    getattr(driver, "seq", -1), sess or 0)
        log.early[i] = pace.early
        first = len(log.events)
        if lost:
            log.events.append((i, rel, "commands_lost", f"{lost} command(s) did not act on the plant"))
        log.events.extend((i, rel, kind, detail) for kind, detail in sup.events)
        sup.events.clear()
        if has_events:
            log.events.extend((i, rel, kind, detail) for kind, detail, _ in driver.events())
        pace.next(fresh, log.events, i, rel)
        pace.skip_overrun(log, i, rel)
        bits = 0 if fresh else LINK_BITS["stale"]
        for e in log.events[first:]:
            bits |= LINK_BITS.get(e[2], 0)
        log.link[i] = bits
    log.safe_stops = sup.stops
    return log


def _log_sample(log, i, d, rel, w, t, q, tau, sent, action, fresh, stepped, reset, seq, sess):
    """Store sample i in the log; a sample without a fresh reading expects the seq after the
    last fresh one."""
    log.sched[i], log.release[i], log.written[i] = d, rel, w
    log.t[i] = t
    log.q[i] = q
    log.tau_ctl[i] = tau
    log.tau_sent[i] = sent
    log.action[i] = action
    log.fresh[i] = fresh
    log.stepped[i] = stepped
    log.reset[i] = reset
    log.seq[i] = seq
    log.session[i] = sess
    if not fresh and i > 0 and seq >= 0:      # the reading after the last fresh one was due
        log.expect[i] = log.seq[i - 1] + 1 if log.fresh[i - 1] else log.expect[i - 1]
    log.count = i + 1

