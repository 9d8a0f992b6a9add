"""The real-time client rides through a frozen encoder with the controller's own prediction and
brakes (SafeStopPolicy.on_stale) once the controller raises STALE_LIMIT; scripted driver over a
plant in this process (no network), so the check is deterministic."""
from __future__ import annotations

import numpy as np
import pytest
from rthelp import DirectDriver

import pidac
from pidac.rt.driver import BRAKE, STEP, SafeStopPolicy
from pidac.rt.loop import LoopOptions, run_loop

FREE = LoopOptions(pace=False)


class FrozenDriver(DirectDriver):
    """DirectDriver whose reading repeats over [t0, t1) (fresh timestamps, the same angles)."""

    def __init__(self, sc, t0, t1):
        super().__init__(sc)
        self.t0, self.t1, self.frozen = t0, t1, None

    def read(self):
        t, q = super().read()
        if self.t0 <= t < self.t1:
            if self.frozen is None:
                self.frozen = q.copy()
            return t, self.frozen.copy()
        return t, q

    def brake(self):
        self.written.append(np.zeros(2))
        self.plant.reset(self.plant.q, np.zeros(2), self.plant.t + self.dt)
        self.k += 1


@pytest.fixture(scope="module")
def sc():
    return pidac.load_scenario("fig7-pidac-vertical-tuned")


def _run(sc, seconds, **policy):
    t_end = 4.0
    drv = FrozenDriver(sc, 3.37, 3.37 + seconds)
    log = run_loop(drv, pidac.Controller.from_scenario(sc), round(t_end / sc.simulation.dt), sc.simulation.dt,
                   SafeStopPolicy(timeout=1.0, **policy), FREE)
    return log


def test_a_short_freeze_is_ridden_through_without_a_stop(sc):
    log = _run(sc, 0.1)
    assert np.any(log.flags & int(pidac.Flag.STALE))
    assert log.safe_stops == 0 and (log.action == STEP).all()


def test_a_long_freeze_brakes_at_the_stale_limit(sc):
    log = _run(sc, 0.5)
    dt = sc.simulation.dt
    k = int(np.flatnonzero(log.action == BRAKE)[0])
    assert 3.37 + 0.3 - dt <= log.t[k] <= 3.37 + 0.3 + 3 * dt
    assert log.flags[k] & int(pidac.Flag.STALE_LIMIT)
    assert any("stale" in str(e) for e in log.events)


def test_the_stale_stop_is_latched_to_the_end_of_the_run(sc):
    """Default stale_latch: the brake holds after the thaw (3.87 s) to the last sample; one stop."""
    log = _run(sc, 0.5)
    k = int(np.flatnonzero(log.action == BRAKE)[0])
    assert (log.action[k:] == BRAKE).all() and log.safe_stops == 1
    assert not any(e[2] == "resume" for e in log.events) and any(e[2] == "latched" for e in log.events)


def test_without_the_latch_the_loop_resumes_after_the_thaw(sc):
    """stale_latch=False (the old behaviour): the loop resumes, the controller reset, after
    resume_samples fresh packets, frozen angles or not (here at 3.77 s, inside the freeze)."""
    log = _run(sc, 0.5, stale_latch=False)
    resumed = [e for e in log.events if e[2] == "resume"]
    k = int(np.flatnonzero(log.action == BRAKE)[0])
    assert resumed and resumed[0][0] == k + SafeStopPolicy().resume_samples
    assert log.action[-1] == STEP and log.reset[resumed[0][0]]
