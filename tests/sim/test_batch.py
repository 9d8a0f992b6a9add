"""simulate_many: the process pool gives exactly what serial simulate() gives (no timing here)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import pidac
from pidac.sim.batch import _chunks, limit_blas_threads, simulate_many
from pidac.sim.scenario import ScenarioError, load_scenario

T_END = 0.4


def _canon(d):
    """JSON text of a summary with NaN spelled out, so equal summaries compare equal."""
    def fix(v):
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [fix(x) for x in v]
        return v
    return json.dumps(fix(d), sort_keys=True)


@pytest.fixture(scope="module")
def scenarios():
    si = load_scenario("fig8-pidac-si-vertical")
    seeds = [si.with_(simulation={"seed": s, "initial_perturbation": 1e-4}) for s in range(3)]
    # a mix: names, objects, a run that diverges (NaN metrics), PID, seeds
    return ["fig6-pid-vertical", load_scenario("fig7-pidac-vertical"),
            "fig8-pidac-si-vertical-printed", *seeds]


@pytest.fixture(scope="module")
def serial(scenarios):
    return [pidac.simulate(s, t_end=T_END).summary() for s in scenarios]


def test_pool_equals_serial(scenarios, serial):
    got = simulate_many(scenarios, workers=2, t_end=T_END, progress=False, chunksize=2)
    assert len(got) == len(serial)
    for g, s in zip(got, serial):
        assert _canon(g) == _canon(s)
    assert any(g["diverged"] for g in got) and not all(g["diverged"] for g in got)
    # the seeded runs differ from each other, so order matters and is kept
    assert len({json.dumps(g["rms_error"]) for g in got[-3:]}) == 3


def test_workers_one_is_serial_in_process(scenarios, serial):
    got = simulate_many(scenarios[:3], workers=1, t_end=T_END, progress=False)
    assert [_canon(g) for g in got] == [_canon(s) for s in serial[:3]]


def test_spawn_workers(scenarios, serial):
    got = simulate_many(scenarios[-2:], workers=2, t_end=T_END, progress=False,
                        start_method="spawn")
    assert [_canon(g) for g in got] == [_canon(s) for s in serial[-2:]]


def test_arrays_on_request():
    sc = "fig8-pidac-si-vertical"
    ref = pidac.simulate(sc, t_end=0.1)
    (got,) = simulate_many([sc], workers=1, t_end=0.1, progress=False, arrays=True)
    a = got["arrays"]
    for k in ("t", "theta", "theta_d", "tau", "flags", "sigma_hat"):
        np.testing.assert_array_equal(a[k], getattr(ref, k))
    (light,) = simulate_many([sc], workers=1, t_end=0.1, progress=False)
    assert "arrays" not in light


def test_progress_bar_runs(capsys):
    simulate_many(["fig7-pidac-vertical"] * 2, workers=2, t_end=0.05, progress=True)
    assert "pidac runs" in capsys.readouterr().err


def test_bad_input_fails_before_the_pool():
    with pytest.raises(ScenarioError):
        simulate_many(["no-such-scenario"], workers=2, progress=False)
    with pytest.raises(TypeError):
        simulate_many([42], progress=False)
    with pytest.raises(ValueError):
        simulate_many(["fig7-pidac-vertical"], workers=0, progress=False)
    with pytest.raises(ScenarioError):
        simulate_many(["fig7-pidac-vertical"], t_end=-1.0, progress=False)
    assert simulate_many([], progress=False) == []


def test_public_entry_point():
    (got,) = pidac.simulate_many(["fig7-pidac-vertical"], workers=1, t_end=0.05, progress=False)
    assert got["scenario"] == "fig7-pidac-vertical"


def test_chunks_cover_everything_once():
    for n in (1, 2, 7, 100, 1001):
        for w in (1, 2, 3):
            ch = _chunks(n, w, None)
            idx = [i for a, b in ch for i in range(a, b)]
            assert idx == list(range(n))


def test_limit_blas_threads_is_harmless():
    assert limit_blas_threads(1) >= 0
