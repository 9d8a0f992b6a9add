"""Lockstep over UDP (the plant waits for each command) against the compiled offline loop: the
plant's true angles and the controller's torques are bit-identical to pidac.simulate, also
through a lossy, duplicating, reordering link (the client repeats a command until its reply
comes)."""
from __future__ import annotations

import numpy as np
import pytest
from rthelp import rt_run

import pidac
from pidac.rt.link import LinkFaults
from pidac.rt.loop import LINK_BITS, LoopOptions

T_END = 8.0          # the clean run goes through the payload change at 7.5 s


@pytest.mark.parametrize("faults, t_end", [(None, T_END),
                                           (LinkFaults(loss=0.1, duplicate=0.05, reorder=0.05, seed=3), 2.0)],
                         ids=["clean", "lossy"])
def test_lockstep_run_is_pidac_simulate_bit_for_bit(sc, faults, t_end):
    run, sessions = rt_run(sc, t_end, faults=faults, lockstep=True, loop=LoopOptions(pace=False),
                           fifo=False)
    res = pidac.simulate(sc, t_end=t_end)
    s = run.summary
    assert s["lockstep"] and s["samples"] == len(res.t) and s["safe_stops"] == 0
    _, seq, _, q = run.truth
    order = np.argsort(seq)
    assert np.array_equal(seq[order][:len(res.t)], np.arange(len(res.t)))
    assert np.array_equal(q[order][:len(res.t)], res.theta)
    assert np.array_equal(run.log.tau_sent, res.tau)
    assert np.allclose(s["rms_error"], res.summary()["rms_error"], rtol=1e-12, atol=0)
    if faults is not None:
        assert s["link"]["retries"] > 0 and sessions[0]["link"]["to_client"]["dropped"] > 0


def test_the_server_runs_the_mujoco_plant_too(sc):
    mj = sc.with_(simulation={"plant": "mujoco"})
    run, sessions = rt_run(mj, 1.0, lockstep=True, loop=LoopOptions(pace=False), fifo=False)
    res = pidac.simulate(mj, t_end=1.0)
    _, seq, _, q = run.truth
    order = np.argsort(seq)
    assert np.array_equal(q[order][:len(res.t)], res.theta)
    assert sessions[0]["diverged_at"] is None


class _Interrupting:
    """The scenario's controller; after its step ``at`` it calls ``act()`` once (the server
    then has the command of that sample still to answer)."""

    def __init__(self, sc, at, act):
        self.c = pidac.Controller.from_scenario(sc)
        self.n, self.at, self.act, self.k = self.c.n, at, act, 0
        self.c.step(np.asarray(sc.simulation.initial_angle, float), 0.0)   # load the compiled step
        self.c.reset()

    @property
    def flags(self):
        return self.c.flags

    def reset(self):
        self.c.reset()

    def step(self, q, t):
        tau = self.c.step(q, t)
        self.k += 1
        if self.k == self.at:
            self.act()
        return tau


def _run_interrupted(sc, seconds, act_on_pid):
    from pidac.rt.client import ClientOptions, run_control
    from pidac.rt.local import LocalServer
    from pidac.rt.server import ServerOptions
    opts = ClientOptions(seconds=seconds, fifo=False, figure=False, connect_timeout=20.0,
                         loop=LoopOptions(pace=False))
    with LocalServer(sc, ServerOptions(lockstep=True, max_sessions=1, idle_exit=30.0)) as srv:
        ctl = _Interrupting(sc, 100, lambda: act_on_pid(srv._p.pid))
        return run_control(sc, *srv.address, None, opts, controller=ctl)


def test_a_stalled_server_changes_nothing_in_lockstep(sc):
    """The plant waits in lockstep: a server stalled for 0.3 s (a loaded machine; more than a
    hundred periods) delays the reply, it is no fault: no safe stop, the same torques."""
    import os
    import signal
    import threading

    def stall(pid):
        os.kill(pid, signal.SIGSTOP)
        threading.Timer(0.3, os.kill, (pid, signal.SIGCONT)).start()
    run = _run_interrupted(sc, 1.0, stall)
    res = pidac.simulate(sc, t_end=1.0)
    assert run.summary["safe_stops"] == 0, [e for e in run.log.events if e[2] != "duplicate"]
    assert not [e for e in run.log.events if e[2] == "lockstep_timeout"]
    assert run.log.fresh.all() and np.array_equal(run.log.tau_sent, res.tau)


def test_a_dead_server_in_lockstep_is_one_timeout_then_a_safe_stop(sc):
    """A server killed mid-run: the client waits ``lockstep_timeout`` once, logs it, brakes,
    and every later sample waits only ``retry`` (the run ends, no 2 s wait per sample)."""
    import os
    import signal
    run = _run_interrupted(sc, 1.0, lambda pid: os.kill(pid, signal.SIGKILL))
    log = run.log
    timeouts = [e for e in log.events if e[2] == "lockstep_timeout"]
    assert len(timeouts) == 1 and timeouts[0][0] == 100, timeouts
    assert log.fresh[:100].all() and not log.fresh[100:].any()
    assert run.summary["safe_stops"] == 1 and run.summary["samples"] == 500
    assert (log.link[100:] & LINK_BITS["stale"]).all() and log.link[100] & LINK_BITS["lockstep_timeout"]
