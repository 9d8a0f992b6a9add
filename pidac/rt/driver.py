"""The driver interface a real arm implements, and the safe-stop policy that guards it.

A :class:`Driver` is three calls, made once per sample by the real-time loop
(:func:`pidac.rt.loop.run_loop`)::

    t, q = driver.read()     # encoder angles q (n,) [rad] and the time t [s] they were taken
    driver.write(tau)        # torque command (n,) [N m], held by the actuator until the next
    driver.close()

``read`` never blocks for long and may return the previous reading again (stale): the loop
tells a fresh reading by a larger ``t``. Optional extras the loop uses when present:
``brake()`` (engage the brakes), ``events()`` (link events since the last call, a list of
``(kind, detail, count)``), ``session`` (changes when the plant restarts) and ``lost()``
(commands the far end reports lost since the last call).

The :class:`Supervisor` applies a :class:`SafeStopPolicy` every sample. It acts on

- a sample without a fresh reading (a lost or late packet): ``on_lost`` (default hold: the
  last command is written again and the controller is not stepped, as a dropped sample in
  :func:`pidac.simulate`'s fault model);
- no fresh reading for ``timeout`` seconds, or a plant restart: ``on_timeout`` (brake);
- more than ``loss_limit`` of the last ``loss_window`` samples lost, or more than
  ``burst_limit`` of the last ``burst_window``: ``on_loss`` (brake). The fault table measures
  1 % dropped samples survivable and 5 % divergent, so the default limit is 2 % over 0.5 s;
  in the loopback runs measured here a burst of about 10 % lost or late samples made the arm
  diverge within about 50 samples, hence also the burst limit of 3 in 50;
- a non-finite torque from the controller: ``on_nonfinite`` (hold the last finite torque);
- the controller's input-fault flags (:data:`INPUT_FAULTS`) raised on
  ``fault_samples`` consecutive samples: ``on_fault`` (brake). ``STALE`` is left out of that
  count by default: the controller rides through a stale reading itself (it predicts the angle,
  :mod:`pidac.control.phases`);
- the controller's ``STALE_LIMIT`` (a reading unchanged for longer than its ``stale_limit``):
  ``on_stale`` (brake) at once, latched for the rest of the run with ``stale_latch`` (the
  default, as the controller's ``stale_resume = "latch"``): the arm stopped while its reference
  went on, and a resume would restart the controller far off it.

A stop other than a single-sample hold puts the loop in the safe state; it resumes, with the
controller reset (its memory is stale), after ``resume_samples`` consecutive fresh readings
with both loss counts back under half their limits. A stop soon after a resume (within twice the
wait) doubles the wait for the next resume, up to ``resume_max`` samples, so a fault that
persists (a plant that diverged) does not make the loop cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .. import Flag

#: the controller's flags that mean a bad reading or a bad torque (not saturation, resets or the
#: M̂ fallback), from the public :class:`pidac.Flag`
INPUT_FAULTS = (Flag.NONFINITE_INPUT | Flag.GLITCH | Flag.NONFINITE_OUTPUT | Flag.DROPPED_SAMPLE | Flag.RESYNC
                | Flag.STALE | Flag.STALE_LIMIT)
_STALE_LIMIT = int(Flag.STALE_LIMIT)


def describe_flags(flags: int) -> list[str]:
    """The names (lower case) of the :class:`pidac.Flag` bits set in ``flags``."""
    return [f.name.lower() for f in Flag if f.value and int(flags) & f.value]

__all__ = [
    "ACTION_NAMES",
    "BRAKE",
    "HOLD",
    "STEP",
    "ZERO",
    "Driver",
    "SafeStopPolicy",
    "Supervisor",
    "actuate",
]

STEP, HOLD, ZERO, BRAKE = 0, 1, 2, 3
ACTION_NAMES = {STEP: "step", HOLD: "hold", ZERO: "zero", BRAKE: "brake"}
_ACTIONS = {"hold": HOLD, "zero": ZERO, "brake": BRAKE}


@runtime_checkable
class Driver(Protocol):
    """What the real-time loop needs from an arm (see the module docstring)."""

    def read(self) -> tuple[float, np.ndarray]:
        """(t [s], q (n,) [rad]): the latest encoder reading, possibly the previous one again."""

    def write(self, tau) -> None:
        """Command the torque tau (n,) [N m] until the next write."""

    def close(self) -> None:
        """Release the arm (the far end applies its own safe state)."""


@dataclass(frozen=True)
class SafeStopPolicy:
    """What the loop does on each kind of trouble (actions: "hold", "zero", "brake")."""
    on_lost: str = "hold"
    on_timeout: str = "brake"
    on_loss: str = "brake"
    on_nonfinite: str = "hold"
    on_fault: str = "brake"
    on_stale: str = "brake"            # the controller's STALE_LIMIT
    stale_latch: bool = True           # that stop never resumes by itself
    timeout: float = 0.02              # s without a fresh reading
    loss_window: int = 250             # samples
    loss_limit: float = 0.02           # fraction of the window
    burst_window: int = 50             # samples
    burst_limit: int = 3               # losses in the burst window
    fault_samples: int = 25            # consecutive samples with input-fault flags
    fault_mask: int = int(INPUT_FAULTS & ~(Flag.STALE | Flag.STALE_LIMIT))
    resume_samples: int = 50           # consecutive fresh readings before resuming
    resume_max: int = 5000             # the longest wait after repeated stops [samples]

    def __post_init__(self):
        """Reject unknown actions and out-of-range limits (one-line ValueError)."""
        for k in ("on_lost", "on_timeout", "on_loss", "on_nonfinite", "on_fault", "on_stale"):
            if getattr(self, k) not in _ACTIONS:
                raise ValueError(f"safe-stop {k} must be one of {sorted(_ACTIONS)}, got {getattr(self, k)!r}")
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise ValueError(f"safe-stop timeout must be finite and > 0 s, got {self.timeout}")
        if not 0 <= self.loss_limit < 1:
            raise ValueError(f"safe-stop loss_limit must be in [0, 1), got {self.loss_limit}")
        if self.burst_window > self.loss_window or self.burst_limit < 0:
            raise ValueError(f"safe-stop burst_window must be <= loss_window and burst_limit >= 0, "
                             f"got {self.burst_window}, {self.burst_limit}")
        for k in ("loss_window", "burst_window", "fault_samples", "resume_samples", "resume_max"):
            if int(getattr(self, k)) != getattr(self, k) or getattr(self, k) < 1:
                raise ValueError(f"safe-stop {k} must be an integer >= 1, got {getattr(self, k)}")


class Supervisor:
    """The safe-stop state machine: :meth:`before` each sample, :meth:`after` a controller step.

    ``events`` collects ``(kind, detail)`` of the current sample (the loop empties it);
    ``stops`` counts the entries into the safe state.
    """

    def __init__(self, policy: SafeStopPolicy = SafeStopPolicy()):
        """A supervisor in the running state, with an empty loss window."""
        self.p = policy
        self._ring = np.zeros(policy.loss_window, dtype=np.int64)
        self._i = 0
        self._lost_sum = 0
        self._burst_sum = 0
        self._fault_run = 0
        self._good = 0
        self._last_fresh: int | None = None
        self.stopped: str | None = None       # reason while in the safe state
        self._action = BRAKE
        self._k = 0                           # samples seen
        self._need = policy.resume_samples
        self._resumed_at = -10**9
        self.stops = 0
        self.latched = False                  # a stop that does not resume (stale_latch)
        self.events: list = []

    def _stop(self, reason: str, action: str) -> None:
        """Enter (or stay in) the safe state for ``reason`` with ``action``; back off repeated stops.
        A latched stop keeps its action."""
        if self.latched:
            return
        if self.stopped is None:
            self.stops += 1
            if self._k - self._resumed_at < 2 * self._need:
                self._need = min(2 * self._need, self.p.resume_max)
            elif self._k - self._resumed_at > 10 * self._need:
                self._need = self.p.resume_samples
            self.events.append(("safe_stop", f"{reason}: {action}"))
        self.stopped = reason
        self._action = _ACTIONS[action]
        self._good = 0

    def before(self, now_ns: int, fresh: bool, restart: bool = False, lost: int = 0) -> tuple[int, bool]:
        """This sample's action (STEP, HOLD, ZERO, BRAKE) and whether to reset the controller first.

        fresh: a new reading arrived; restart: the plant restarted; lost: packets the link
        lost this sample besides a missing reading (e.g. commands the far end never got).
        """
        p = self.p
        self._k += 1
        k = (0 if fresh else 1) + int(lost)
        w = p.loss_window
        self._lost_sum += k - int(self._ring[self._i])
        self._burst_sum += k - int(self._ring[(self._i - p.burst_window) % w])
        self._ring[self._i] = k
        self._i = (self._i + 1) % w
        if fresh:
            self._last_fresh = now_ns
        limit = p.loss_limit * p.loss_window
        if restart:
            self.events.append(("restart", "the plant restarted"))
            self._stop("plant restart", p.on_timeout)
        if self._last_fresh is not None and now_ns - self._last_fresh > p.timeout * 1e9:
            self._stop(f"no reading for {p.timeout * 1e3:g} ms", p.on_timeout)
        elif self._lost_sum > limit:
            self._stop(f"{self._lost_sum} of the last {p.loss_window} samples lost", p.on_loss)
        elif self._burst_sum > p.burst_limit:
            self._stop(f"{self._burst_sum} of the last {p.burst_window} samples lost", p.on_loss)
        if self.latched:
            return self._action, False
        if self.stopped is not None:
            self._good = self._good + 1 if fresh else 0
            if (self._good >= self._need and self._lost_sum <= 0.5 * limit
                    and self._burst_sum <= 0.5 * p.burst_limit):
                self.events.append(("resume", f"after {self.stopped}"))
                self.stopped = None
                self._resumed_at = self._k
                self._fault_run = 0
                return STEP, True
            return self._action, False
        return (STEP, False) if fresh else (_ACTIONS[p.on_lost], False)

    def after(self, tau: np.ndarray, flags: int) -> int:
        """Check a controller step's torque and flags: STEP, or the action that replaces it."""
        p = self.p
        if not np.all(np.isfinite(tau)):
            self.events.append(("nonfinite_command", f"torque {np.asarray(tau).tolist()} not sent"))
            if p.on_nonfinite != "hold":
                self._stop("non-finite command", p.on_nonfinite)
            return _ACTIONS[p.on_nonfinite]
        if int(flags) & _STALE_LIMIT:
            self._stop("stale reading past the controller's stale_limit", p.on_stale)
            if p.stale_latch and not self.latched:
                self.latched = True
                self.events.append(("latched", "the stale stop holds until the run ends (stale_latch)"))
            return self._action
        if int(flags) & p.fault_mask:
            self._fault_run += 1
            if self._fault_run >= p.fault_samples:
                names = ", ".join(describe_flags(int(flags) & p.fault_mask))
                self._stop(f"controller faults ({names}) for {self._fault_run} samples", p.on_fault)
                return self._action
        else:
            self._fault_run = 0
        return STEP


def actuate(driver, action: int, tau: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Write what ``action`` asks for; returns the torque written (NaN where a brake acts).

    STEP writes ``tau``, HOLD the last torque written, ZERO zeros, BRAKE calls
    ``driver.brake()`` (zero torque on a driver without brakes).
    """
    if action == STEP:
        driver.write(tau)
        return tau
    if action == HOLD:
        driver.write(last)
        return last
    zero = np.zeros_like(last)
    if action == BRAKE and hasattr(driver, "brake"):
        driver.brake()
        return np.full_like(last, np.nan)
    driver.write(zero)
    return zero
