"""The repeated-frame fault (pidac.sim.faults) and the freeze rows of the fault table."""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from pidac.paper.fault_table import FAULTS, fault_scenario
from pidac.sim.faults import FaultConfig, fault_pack, sensor_read


def _readings(f, n_samples=20000, seed=3):
    fp, rnd = fault_pack(f, n_samples, 2, seed)
    last, qs = np.zeros(2), np.zeros(2)
    out = np.zeros((n_samples, 2))
    for k in range(n_samples):
        q = np.array([0.001 * k, -0.002 * k])          # a moving arm: every true reading is new
        sensor_read(k, k * 0.002, q, fp, rnd, last, qs)
        out[k] = qs
    return out


def test_a_repeated_frame_is_the_previous_reading_again_at_the_stated_rate():
    q = _readings(FaultConfig(repeat_prob=0.05))
    same = np.all(q[1:] == q[:-1], axis=1)
    assert abs(same.mean() - 0.05) < 0.005               # binomial sd at n = 2e4: 0.0015
    k = np.flatnonzero(same) + 1
    assert np.all(q[k] == q[k - 1])


def test_repeated_frames_leave_the_other_random_columns_as_they_were():
    """Adding the repeated frame must not change the noise a seed draws (older runs stay)."""
    a = fault_pack(FaultConfig(noise_std=1e-3), 100, 2, 7)[1]
    b = fault_pack(FaultConfig(noise_std=1e-3, repeat_prob=0.05), 100, 2, 7)[1]
    assert np.array_equal(a[:, :-1], b[:, :-1]) and not np.any(a[:, -1]) and np.any(b[:, -1])


def test_the_fault_table_has_the_freeze_and_repeated_frame_rows():
    names = {f.name: f for f in FAULTS}
    for n in ("frozen-0.05s", "frozen-0.1s", "frozen-0.3s", "frozen-1s", "repeated-frame-5%"):
        assert n in names
    assert names["frozen-1s"].expect == "stale_limit" and names["frozen-0.1s"].expect == "stale"


@pytest.mark.parametrize("t_f", [3.37, 9.83])
def test_freeze_start_is_a_parameter(t_f):
    base = pidac.load_scenario("fig7-pidac-vertical-tuned")
    dt = base.simulation.dt
    for name, secs in (("frozen-0.05s", 0.05), ("frozen-0.1s", 0.1), ("frozen-0.3s", 0.3), ("frozen-1s", 1.0)):
        f = fault_scenario(base, name, 15.0, freeze_start=t_f).faults
        assert f.freeze_start == pytest.approx(t_f - 0.5 * dt) and f.freeze_end == pytest.approx(t_f + secs - 0.5 * dt)
    with pytest.raises(ValueError, match="freeze_start"):
        fault_scenario(base, "frozen-1s", 15.0, freeze_start=20.0)
