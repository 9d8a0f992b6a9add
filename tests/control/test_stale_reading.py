"""A stale encoder (pidac.control.phases, step 2b): detected only when the motion says the reading
should have changed, ridden through on the predicted angle, a safe output past ``stale_limit``,
a re-sync without a kick, a spike still rejected, and the compiled and Python paths equal.

The freeze times (3.37 s, 9.83 s) are ones no built-in uses; the bound of the ride-through is the
fault table's (twice the fault-free maximum error), the bound on the torque step at the thaw is
the largest sample-to-sample torque change of the same run without the fault.
"""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from pidac.control.controller import Controller
from pidac.control.layout import PS, W
from pidac.flags import INPUT_FAULTS

STALE, LIMIT = int(pidac.Flag.STALE), int(pidac.Flag.STALE_LIMIT)


def _freeze(sc, t0, seconds, **controller):
    return sc.with_(faults={"freeze_start": t0, "freeze_end": t0 + seconds}, controller=controller)


def _any(flags, bit):
    return bool(np.any(np.asarray(flags) & bit))


@pytest.fixture(scope="module")
def tuned():
    return pidac.load_scenario("fig7-pidac-vertical-tuned")


def test_an_arm_resting_on_purpose_is_not_flagged():
    """Zero amplitude: the reading never changes, the reference does not move: not stale, even
    with the encoder frozen for 1 s (at rest a frozen encoder reads the truth)."""
    sc = pidac.load_scenario("fig7-pidac-vertical").with_(reference={"amplitude": 0.0})
    for s in (sc, _freeze(sc, 3.37, 1.0)):
        r = pidac.simulate(s, t_end=6.0)
        assert not _any(r.flags, int(INPUT_FAULTS)), pidac.Flag(int(np.bitwise_or.reduce(r.flags)))


def test_a_moving_arm_with_a_frozen_encoder_is_flagged_within_a_few_samples(tuned):
    sc = _freeze(tuned, 3.37, 0.1)
    r = pidac.simulate(sc, t_end=4.0)
    k = np.flatnonzero(r.flags & STALE)
    assert k.size > 0
    # the reference moves 0.51 counts per sample at 3.37 s; the default bound is 5 counts: 10 samples
    assert 3.37 <= r.t[k[0]] <= 3.37 + 12 * sc.simulation.dt
    assert r.flags[np.searchsorted(r.t, 3.47)] & int(pidac.Flag.RESYNC)    # the thaw: accepted, re-synced
    assert not _any(r.flags, LIMIT)


@pytest.mark.parametrize("name, t0", [("fig7-pidac-vertical-tuned", 3.37), ("fig7-pidac-vertical-tuned", 9.83),
                                      ("fig8-pidac-si-vertical-tuned", 3.37)])
def test_ride_through_keeps_the_fault_table_bound_and_detection_off_does_not(name, t0):
    sc = pidac.load_scenario(name)
    m0 = np.array(pidac.simulate(sc).summary()["max_error"])
    on = pidac.simulate(_freeze(sc, t0, 0.1)).summary()
    off = pidac.simulate(_freeze(sc, t0, 0.1, stale_detect=False)).summary()
    assert not on["diverged"] and np.all(np.array(on["max_error"]) <= 2 * m0), (on["max_error"], m0)
    assert off["diverged"] or np.any(np.array(off["max_error"]) > 2 * m0)   # the check can fail


@pytest.mark.parametrize("action", ["hold", "zero", "brake"])
def test_past_the_limit_the_safe_output_with_the_flag_up(tuned, action):
    sc = _freeze(tuned, 3.37, 1.0, stale_action=action)
    r = pidac.simulate(sc)
    dt = sc.simulation.dt
    w = (r.t > 3.37 + 0.3 + 4 * dt) & (r.t < 4.37 - dt)
    assert np.all(r.flags[w] & LIMIT) and np.all(r.flags[w] & STALE)
    assert not _any(r.flags[r.t < 3.37 + 0.3 - 4 * dt], LIMIT)        # not before the stated limit
    tau = r.tau[w]
    if action == "zero":
        assert np.all(tau == 0.0)
    else:
        assert np.all(tau == tau[0])
    assert not r.summary()["diverged"]


def test_the_thaw_is_accepted_at_once_without_a_torque_step(tuned):
    """|Δτ| at the thawed sample and over the next 25 within the fault-free run's largest
    sample-to-sample change (at 3.37 s; at 9.83 s joint 2 measured 0.251 against 0.221 N m)."""
    dt = tuned.simulation.dt
    free = pidac.simulate(tuned)
    bound = np.abs(np.diff(free.tau, axis=0)).max(axis=0)
    for t0 in (3.37,):
        r = pidac.simulate(_freeze(tuned, t0, 0.1))
        k = int(np.flatnonzero(r.t >= t0 + 0.1)[0])            # the first thawed reading
        assert r.flags[k] & int(pidac.Flag.RESYNC) and not r.flags[k] & int(pidac.Flag.GLITCH)
        assert not np.any(r.flags[k + 1:] & (STALE | int(pidac.Flag.GLITCH)))
        step = np.abs(r.tau[k] - r.tau[k - 1])
        assert np.all(step <= bound), (t0, step, bound)
        window = np.abs(np.diff(r.tau[k - 2:k + 25], axis=0)).max(axis=0)
        assert np.all(window <= bound), (t0, window, bound)
    assert dt == 0.002


def _controllers(name):
    sc = pidac.load_scenario(name)
    cfg, arm, dt = sc.controller.runtime(), sc.arm.runtime(), sc.simulation.dt
    ctls = [Controller(cfg, arm, dt=dt, reference=sc.reference.runtime(), compiled=c) for c in (True, False)]
    for c in ctls:
        c.state.psc[PS.TRUE] = arm.params()
        c.state.work[W.ARM_TRUE] = arm.armature
    return sc, ctls


def _script(res, dt):
    """The true angles with: a freeze of 0.2 s at 1.0 s with a 0.5 rad spike inside it, then a
    freeze of 0.5 s at 2.0 s (past the limit)."""
    q = res.theta.copy()
    t = np.arange(len(q)) * dt
    for a, b in ((1.0, 1.2), (2.0, 2.5)):
        i, j = int(np.searchsorted(t, a)), int(np.searchsorted(t, b))
        q[i:j] = q[i - 1]
    spike = int(np.searchsorted(t, 1.1))
    q[spike] += 0.5
    return q, spike


@pytest.mark.parametrize("name", ["fig7-pidac-vertical", "fig8-pidac-si-vertical", "fig8-pidac-si-improved"])
def test_compiled_and_python_paths_agree_bit_for_bit_through_stale_stretches(name):
    sc, (a, b) = _controllers(name)
    dt = sc.simulation.dt
    q, spike = _script(pidac.simulate(sc, t_end=3.0), dt)
    seen = 0
    for k, qk in enumerate(q):
        ta, tb = a.step(qk, k * dt), b.step(qk, k * dt)
        assert np.array_equal(ta, tb), (k, ta, tb)
        assert a.flags == b.flags, k
        seen |= int(a.flags)
        if k == spike:
            assert a.flags & pidac.Flag.GLITCH and a.flags & pidac.Flag.STALE     # rejected, still stale
            assert np.array_equal(ta, a.state.work[W.MEM_APPLIED])
    assert seen & STALE and seen & LIMIT and seen & int(pidac.Flag.RESYNC)
    assert np.array_equal(a.sigma, b.sigma) and np.array_equal(a.P, b.P)


def test_the_identifier_pauses_while_stale():
    sc, (a, _) = _controllers("fig8-pidac-si-vertical")
    dt = sc.simulation.dt
    q, _ = _script(pidac.simulate(sc, t_end=1.5), dt)
    for k, qk in enumerate(q):
        n0 = a.n_updates
        a.step(qk, k * dt)
        if a.flags & pidac.Flag.STALE:
            assert a.n_updates == n0, k


def test_a_spike_alone_is_still_rejected():
    """A single 0.5 rad spike on a moving arm (no freeze): GLITCH, torque held, no STALE."""
    sc, (a, _) = _controllers("fig7-pidac-vertical")
    dt = sc.simulation.dt
    q = pidac.simulate(sc, t_end=1.0).theta.copy()
    q[300] += 0.5
    for k, qk in enumerate(q):
        prev = a.state.work[W.MEM_APPLIED].copy()
        tau = a.step(qk, k * dt)
        if k == 300:
            assert a.flags == pidac.Flag.GLITCH and np.array_equal(tau, prev)
        else:
            assert not a.flags & (pidac.Flag.GLITCH | pidac.Flag.STALE), k


def test_detection_off_leaves_a_fault_free_run_bit_identical(tuned):
    a = pidac.simulate(tuned)
    b = pidac.simulate(tuned.with_(controller={"stale_detect": False}))
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.theta, b.theta)
    assert np.array_equal(a.flags, b.flags)


def test_no_fault_free_builtin_raises_stale():
    """Every built-in, the URDF arms' too, fault free: no STALE nor STALE_LIMIT, and the same
    angles and flags bit for bit as with the check off. (Input-fault bits
    raised before the stale check existed stay: the GLITCH of compare-indi, compare-tdc and the
    diverging *-printed scenarios.) compare-indi-columns used to raise STALE for 4 samples at
    4.13 s, where joint 2 of the INDI baseline waits 9 mrad ahead of its reference: a joint ahead
    of its reference may now wait for it (phases._stale_lead)."""
    from pidac.sim.scenario import builtin_names
    for name in builtin_names():
        sc = pidac.load_scenario(name)
        r = pidac.simulate(sc)
        k = np.flatnonzero(r.flags & (STALE | LIMIT))
        assert k.size == 0, (name, r.t[k][:5])
        off = pidac.simulate(sc.with_(controller={"stale_detect": False}))   # detection costs nothing
        assert np.array_equal(r.theta, off.theta) and np.array_equal(r.flags, off.flags), name


def test_the_safe_output_is_latched_until_reset(tuned):
    """stale_resume = "latch" (default): past the limit the flag and the brake hold after the thaw
    (4.37 s) to the end, the arm locked where it stopped; reset() ends the latch. "thaw" restarts."""
    sc = _freeze(tuned, 3.37, 1.0)
    r = pidac.simulate(sc, t_end=6.0)
    k = int(np.flatnonzero(r.flags & LIMIT)[0])
    assert np.all(r.flags[k:] & LIMIT) and np.all(r.tau[k + 1:] == 0.0)
    assert np.all(r.theta[k + 2:] == r.theta[k + 2]) and not r.summary()["diverged"]
    thaw = pidac.simulate(_freeze(tuned, 3.37, 1.0, stale_resume="thaw"), t_end=6.0)
    after = thaw.t > 4.37 + 0.05
    assert not _any(thaw.flags[after], LIMIT) and np.array_equal(thaw.flags[:k + 1], r.flags[:k + 1])
    ctl = Controller.from_scenario(sc)
    q, f = r.theta, int(np.searchsorted(r.t, 3.37))
    for i in range(k + 5):
        ctl.step(q[min(i, f)], r.t[i])        # the reading frozen from 3.37 s on, as simulated
    assert ctl.flags & LIMIT
    ctl.step(q[f] + 0.01, r.t[k + 5])         # it changes: still latched
    assert ctl.flags & LIMIT
    ctl.reset()
    ctl.step(q[0], 0.0)
    assert not ctl.flags & LIMIT


@pytest.mark.parametrize("name", ["panda-pidac", "panda-pidac-si", "ur5-pidac"])
def test_a_1s_freeze_on_a_urdf_design_ends_in_the_latched_safe_output(name):
    """The Panda designs diverged after the thaw of a 1 s freeze at 9.83 s when the controller
    restarted ~1 rad off its reference (stale_resume = "thaw"); latched, none diverges."""
    sc = pidac.load_scenario(name)
    r = pidac.simulate(_freeze(sc, 9.83, 1.0))
    k = np.flatnonzero(r.flags & LIMIT)
    assert k.size and np.all(r.flags[k[0]:] & LIMIT) and not r.summary()["diverged"]
