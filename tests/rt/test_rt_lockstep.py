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
from pidac.rt.loop import LoopOptions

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
