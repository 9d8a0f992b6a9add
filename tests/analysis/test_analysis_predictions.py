"""Predictions against simulation (the independent truth): verdicts on rows of the report's
sweeps, the tracking error of the working PID-DAC, and two implementations of the linear run."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import pidac
from pidac.analysis.access import loop_spec
from pidac.analysis.analyze import analyze
from pidac.analysis.lin_faults import simulate_faults
from pidac.analysis.tracking import (
    _inputs,
    after_change_spec,
    predict_tracking,
    simulate_inputs,
)

warnings.filterwarnings("ignore", category=RuntimeWarning)


@pytest.mark.parametrize("name, over", [
    ("fig7-pidac-vertical", {}),
    ("fig7-pidac-vertical-printed", {}),
    ("fig7-pidac-vertical", {"arm": {"rotor_inertia": [0.0, 0.0]}, "controller": {"kd": [1.4, 1.4]}}),
    ("fig7-pidac-vertical", {"arm": {"rotor_inertia": [0.0, 0.0]}, "controller": {"kd": [1.3, 1.3]}}),
    ("fig7-pidac-vertical", {"controller": {"esds_substeps": 2}}),
    ("fig7-pidac-vertical", {"controller": {"lpf_position": "whole"}}),
    ("fig7-pidac-vertical", {"faults": {"delay": 1}}),
], ids=["working", "printed", "kd1.4", "kd1.3", "esds-2-substeps", "lpf-whole", "delay-1"])
def test_verdict_agrees_with_simulation(name, over):
    sc = pidac.load_scenario(name).with_(**over) if over else pidac.load_scenario(name)
    a = analyze(sc, quasi_linear=False)
    s = pidac.simulate(sc, t_end=4.0)
    assert a.stable == (not s.diverged)


def test_payload_dropped_is_predicted_to_diverge():
    sc = pidac.load_scenario("fig7-pidac-vertical")
    assert analyze(sc, quasi_linear=False).stable
    assert not analyze(sc, payload=0.0, quasi_linear=False).stable
    s = pidac.simulate(sc.with_(payload=[{"t": 1.0, "mp": 0.0}]), t_end=4.0)
    assert s.diverged


def test_predicted_tracking_matches_the_simulated_rms_after_the_change():
    sc = pidac.load_scenario("fig7-pidac-vertical")
    spec = loop_spec(sc)
    p = predict_tracking(spec, 0.0, after_change_spec(spec, sc))
    s = pidac.simulate(sc).summary()
    np.testing.assert_allclose(p["rms_after"], s["rms_error_after_change"], rtol=0.1)
    np.testing.assert_allclose(p["rms"], s["rms_error"], rtol=0.1)


def test_fault_runner_without_faults_equals_the_closed_loop_run():
    """Plant and controller stepped apart (lin_faults) vs the assembled closed loop (tracking)."""
    sc = pidac.load_scenario("fig7-pidac-vertical")
    spec = loop_spec(sc)
    U = _inputs(spec, 1500)
    a = simulate_inputs(spec, U)["error"]
    b = simulate_faults(spec, U)["error"]
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(a)))


def test_json_keys_and_finite_margins_of_a_stable_loop():
    d = analyze("fig7-pidac-vertical").to_dict()
    keys = ["stable", "max_pole_modulus", "gain_margin_db", "phase_margin_deg", "delay_margin_samples", "noise_gain"]
    assert list(d)[:6] == keys
    assert d["stable"] is True and all(isinstance(d[k], float) and math.isfinite(d[k]) for k in keys[1:])


def test_fault_check_reproduces_the_fault_table_verdicts_of_the_working_pidac():
    """The fault table (report) has fig7-pidac-vertical diverge under delay-1 and keep the bound
    under jitter-20 %; the tuned-design checker must say the same on a short run."""
    from pidac.analysis.tuned_check import fault_check
    rows = {r["fault"]: r for r in fault_check(pidac.load_scenario("fig7-pidac-vertical"), seeds=1, t_end=3.0)["rows"]}
    assert rows["delay-1"]["diverged"] == 1 and not rows["delay-1"]["kept"]
    assert rows["jitter-20%"]["kept"] and rows["none"]["kept"]
