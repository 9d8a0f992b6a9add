"""The safe-stop policy (pidac.rt.driver) on scripted drivers and controllers: each trigger gives
the action the policy names, the controller is reset before it resumes; and the loop over a
direct plant driver reproduces pidac.simulate bit for bit (a second implementation)."""
from __future__ import annotations

import numpy as np
import pytest
from rthelp import DirectDriver

import pidac
from pidac.rt.driver import BRAKE, HOLD, STEP, ZERO, SafeStopPolicy, Supervisor, actuate
from pidac.rt.loop import LoopOptions, run_loop

FREE = LoopOptions(pace=False)


class ScriptDriver:
    """read() returns the scripted (t, q) of each sample; records what is written."""

    def __init__(self, ts):
        self.ts = list(ts)
        self.i = -1
        self.writes, self.brakes = [], 0

    def read(self):
        self.i += 1
        return self.ts[self.i], np.full(2, 0.01 * self.i)

    def write(self, tau):
        self.writes.append((self.i, np.array(tau)))

    def brake(self):
        self.brakes += 1
        self.writes.append((self.i, "brake"))

    def close(self):
        pass


class NoBrakeDriver:
    """A driver with read/write/close only."""

    def __init__(self):
        self.writes = []

    def read(self):
        return 0.0, np.zeros(2)

    def write(self, tau):
        self.writes.append(np.array(tau))

    def close(self):
        pass


class ScriptController:
    """step() returns torque [k, -k] (or the scripted one) and the scripted flags."""
    n = 2

    def __init__(self, taus=None, flags=None):
        self.taus, self.fl = taus or {}, flags or {}
        self.calls, self.resets, self.flags = [], 0, 0

    def step(self, q, t):
        k = len(self.calls)
        self.calls.append(t)
        self.flags = self.fl.get(k, 0)
        return np.array(self.taus.get(k, [float(k), -float(k)]))

    def reset(self):
        self.resets += 1


def test_a_lost_reading_holds_the_last_command_without_stepping():
    drv, ctl = ScriptDriver([0.0, 0.002, 0.002, 0.006]), ScriptController()
    log = run_loop(drv, ctl, 4, 0.002, options=FREE)
    assert ctl.calls == [0.0, 0.002, 0.006]
    assert log.action.tolist() == [STEP, STEP, HOLD, STEP] and log.fresh.tolist() == [1, 1, 0, 1]
    assert [w[1].tolist() for w in drv.writes] == [[0, 0], [1, -1], [1, -1], [2, -2]]
    assert log.expect.tolist() == [-1, -1, -1, -1] and log.safe_stops == 0


def test_timeout_brakes_and_resumes_with_a_reset():
    p = SafeStopPolicy(timeout=0.02, resume_samples=3, loss_window=10, loss_limit=0.9, burst_window=10,
                       burst_limit=10)
    s = Supervisor(p)
    ms = 1_000_000
    assert s.before(0, True) == (STEP, False)
    assert s.before(10 * ms, False) == (HOLD, False)
    assert s.before(21 * ms, False) == (BRAKE, False) and s.stops == 1
    assert s.events[-1][0] == "safe_stop" and "no reading for 20 ms" in s.events[-1][1]
    assert s.before(22 * ms, True) == (BRAKE, False)
    assert s.before(24 * ms, True) == (BRAKE, False)
    assert s.before(26 * ms, True) == (STEP, True)      # third fresh reading: resume, reset first
    assert s.events[-1][0] == "resume" and s.stopped is None


def test_a_stop_soon_after_a_resume_doubles_the_wait():
    p = SafeStopPolicy(timeout=0.02, resume_samples=2, loss_window=10, loss_limit=0.9, resume_max=5,
                       burst_window=10, burst_limit=10)
    s = Supervisor(p)
    ms, t = 1_000_000, 0

    def gap_then_fresh(n_fresh):
        nonlocal t
        t += 25 * ms
        s.before(t, False)                  # timeout
        got = []
        for _ in range(n_fresh):
            t += 2 * ms
            got.append(s.before(t, True))
        return got

    s.before(0, True)
    assert gap_then_fresh(2)[-1] == (STEP, True)                # waits 2
    assert [a for a, _ in gap_then_fresh(4)] == [BRAKE] * 3 + [STEP]   # stopped again at once: 4
    assert [a for a, _ in gap_then_fresh(5)] == [BRAKE] * 4 + [STEP]   # capped at resume_max = 5


def test_loss_rate_stops_the_loop():
    s = Supervisor(SafeStopPolicy(loss_window=100, loss_limit=0.05, on_loss="zero", timeout=1.0,
                                  burst_limit=100))
    for k in range(5):
        assert s.before(k, True, lost=1)[0] == STEP            # 5 of 100: at the limit
    assert s.before(6, True, lost=1)[0] == ZERO and s.stops == 1
    assert "6 of the last 100 samples lost" in s.events[-1][1]


def test_a_burst_of_losses_stops_the_loop_and_a_spread_one_does_not():
    p = SafeStopPolicy(loss_window=250, loss_limit=0.5, burst_window=50, burst_limit=3, timeout=1.0)
    spread = Supervisor(p)
    for k in range(500):                                        # one loss every 20 samples
        assert spread.before(k, k % 20 != 0)[0] in (STEP, HOLD)
    burst = Supervisor(p)
    acts = [burst.before(k, k % 10 != 0)[0] for k in range(40)]   # one every 10: 4th within 50
    assert acts[30] == BRAKE and BRAKE not in acts[:30] and burst.stops == 1
    assert "4 of the last 50 samples lost" in burst.events[-1][1]


def test_a_restart_stops_and_resumes_with_a_reset():
    s = Supervisor(SafeStopPolicy(resume_samples=2, timeout=1.0))
    s.before(0, True)
    assert s.before(1, True, restart=True) == (BRAKE, False)
    assert [e[0] for e in s.events] == ["restart", "safe_stop"]
    assert s.before(2, True) == (STEP, True)


def test_non_finite_command_is_not_sent():
    drv = ScriptDriver([0.0, 0.002, 0.004, 0.006])
    ctl = ScriptController(taus={2: [np.nan, 1.0]})
    log = run_loop(drv, ctl, 4, 0.002, options=FREE)
    assert [w[1].tolist() for w in drv.writes] == [[0, 0], [1, -1], [1, -1], [3, -3]]
    assert log.action[2] == HOLD and log.stepped[2] and np.isnan(log.tau_ctl[2, 0])
    assert [e[2] for e in log.events] == ["nonfinite_command"] and log.safe_stops == 0


def test_non_finite_command_can_brake():
    drv = ScriptDriver([0.0, 0.002, 0.004])
    ctl = ScriptController(taus={1: [np.inf, 0.0]})
    log = run_loop(drv, ctl, 3, 0.002, SafeStopPolicy(on_nonfinite="brake"), FREE)
    assert log.action.tolist() == [STEP, BRAKE, BRAKE] and drv.brakes == 2 and log.safe_stops == 1


@pytest.mark.parametrize("run, stops", [(4, 0), (5, 1)])
def test_persistent_fault_flags_stop_the_loop(run, stops):
    glitch = int(pidac.Flag.GLITCH)
    n = 8
    ctl = ScriptController(flags={k: glitch for k in range(1, 1 + run)})
    drv = ScriptDriver([k * 0.002 for k in range(n)])
    log = run_loop(drv, ctl, n, 0.002, SafeStopPolicy(fault_samples=5, timeout=1.0), FREE)
    assert log.safe_stops == stops
    if stops:
        assert log.action[5] == BRAKE and "glitch" in log.events[0][3]
    else:
        assert (log.action == STEP).all()


def test_saturation_is_not_a_fault():
    ctl = ScriptController(flags={k: int(pidac.Flag.SATURATED) for k in range(10)})
    log = run_loop(ScriptDriver([k * 0.002 for k in range(10)]), ctl, 10, 0.002,
                   SafeStopPolicy(fault_samples=2), FREE)
    assert log.safe_stops == 0


def test_a_driver_without_brakes_gets_zero_torque():
    drv = NoBrakeDriver()
    out = actuate(drv, BRAKE, np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    assert out.tolist() == [0.0, 0.0] and drv.writes[0].tolist() == [0.0, 0.0]


def test_policy_rejects_bad_values():
    for bad in ({"on_lost": "panic"}, {"timeout": 0.0}, {"loss_limit": 1.0}, {"resume_samples": 0},
                {"burst_window": 300}):
        with pytest.raises(ValueError, match="safe-stop"):
            SafeStopPolicy(**bad)


def test_the_loop_over_a_direct_plant_is_pidac_simulate(sc):
    """Same calls in the same order as the compiled loop: bit-identical angles and torques,
    through the payload change at 7.5 s."""
    t_end = 8.0
    n = round(t_end / sc.simulation.dt)
    drv = DirectDriver(sc)
    log = run_loop(drv, pidac.Controller.from_scenario(sc), n, sc.simulation.dt, options=FREE)
    res = pidac.simulate(sc, t_end=t_end)
    assert np.array_equal(log.q, res.theta) and np.array_equal(log.t, res.t)
    assert np.array_equal(np.array(drv.written), res.tau) and (log.action == STEP).all()
