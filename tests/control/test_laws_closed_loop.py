"""Closed-loop checks of the laws with the paper arm (vertical plane, payload 0.1 → 0.25 kg at
7.5 s, the working configuration's rotor inertia) on the small Python loop of baseline_loop:
encoder + ESDS twice (the shared sense phase) or the plant's exact state, the model phase
from the nominal or the true parameters, gains by the one rule. Errors on the true angles."""
from __future__ import annotations

import numpy as np
import pytest
from baseline_loop import run, summary

import pidac

SCENARIO = "fig7-pidac-vertical"


@pytest.fixture(scope="module")
def pid_log():
    return run("pid", SCENARIO, seed=None)


def test_harness_pid_is_pidac_simulate_pid(pid_log):
    """The harness's sense phase, PID block and plant give the library's own PID run."""
    from pidac.control.laws.gains import paper_arm_gains
    sc = pidac.load_scenario(SCENARIO)
    p = paper_arm_gains(sc.arm, sc.simulation.dt, [(1500.0, 160.0, 2.0), (1500.0, 150.0, 20.0)])[0].pid()
    res = pidac.simulate(sc.with_(controller={"kind": "pid", "lpf_position": "none", "kp": list(p.kp),
                                              "ki": list(p.ki), "kd": list(p.kd)}))
    np.testing.assert_allclose(summary(pid_log)["rms"], res.summary()["rms_error"], rtol=1e-6)


def test_ctc_with_the_true_model_is_10x_below_pid(pid_log):
    ctc = summary(run("ctc", SCENARIO, model="oracle", seed=None))
    pid = summary(pid_log)
    ratio = pid["rms"] / ctc["rms"]
    print("RMS PID / CTC(oracle):", ratio)
    assert ctc["finite"] and np.all(ratio >= 10.0), ratio


def test_slotine_li_converges_after_the_payload_change():
    log = run("slotine_li", SCENARIO, seed=None)
    s = summary(log)
    ratio = s["last2"] / s["first2"]
    print("Slotine-Li RMS last 2 s / first 2 s after the change:", ratio)
    assert s["finite"] and np.all(ratio <= 0.5), ratio
    sig, J = log["sigma"], log["J_true_end"]
    box = log["gains"].slotine_li(log["J_nom"], np.zeros((1, 2, 9)))
    # the parameter error stays bounded (by the projection box) and the gravity terms,
    # the excited ones, end within 10 % of the true (new-payload) values
    assert np.all(np.isfinite(sig))
    assert np.all(sig >= np.array(box.lo)) and np.all(sig <= np.array(box.hi))
    np.testing.assert_allclose(sig[-1, 7:9], J[7:9], rtol=0.1)


@pytest.mark.parametrize("law", ["tdc", "indi_columns"])
def test_incremental_laws_track_with_exact_sensing(law, pid_log):
    """With the plant's exact θ, θ̇, θ̈ (no differentiator lag) TDC and INDI beat the PID."""
    s = summary(run(law, SCENARIO, sense="exact", seed=None))
    assert s["finite"] and np.all(s["rms"] < summary(pid_log)["rms"]), s["rms"]
