"""Margins: the sampled velocity loop's closed form 2·λ_min/(T·Kd), python-control on a SISO
loop, and the delay margin against the closed-loop poles with whole samples of delay."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import pidac
from pidac.analysis.access import loop_spec
from pidac.analysis.analyze import config_result
from pidac.analysis.margins import (
    freq_response,
    frequency_grid,
    loop_margins,
    velocity_loop_gain_margin,
)
from pidac.models.paper_arm import ArmParams, inertia

warnings.filterwarnings("ignore", category=RuntimeWarning)
T = 2e-3


@pytest.mark.parametrize("kd, expected", [(1.5, 0.833), (1.2, 1.042)])
def test_velocity_loop_gain_margin_is_2_lambda_over_T_Kd(kd, expected):
    r = velocity_loop_gain_margin(1.25e-3, T, kd)          # λ_min as DESIGN.md rounds it
    assert r["from_L(-1)"] == pytest.approx(expected, abs=5e-4)
    lam = ArmParams.paper().lambda_min()                   # 1.2510e-3 kg m²
    r = velocity_loop_gain_margin(lam, T, kd)
    assert r["from_L(-1)"] == pytest.approx(2 * lam / (T * kd), rel=1e-12)
    assert math.isinf(r["stability_margins"])          # python-control misses the Nyquist crossing


@pytest.mark.parametrize("kd, expected", [(1.5, 0.833), (1.2, 1.042)])
def test_mimo_velocity_loop_from_characteristic_loci(kd, expected):
    """M q̈ = τ, τ = −Kd·I·q̇ sampled: the loci's gain margin is set by λ_min(M) at θ2 = 0."""
    import control
    M = inertia(ArmParams.paper().base_params(), [0.0, 0.0])
    P = control.c2d(control.ss(np.zeros((2, 2)), np.linalg.inv(M), np.eye(2), np.zeros((2, 2))), T)
    w = frequency_grid(T)
    L = kd * freq_response(P, w)
    stable = np.max(np.abs(np.linalg.eigvals(np.asarray(P.A) - kd * np.asarray(P.B)))) < 1
    m = loop_margins(L, w, T, stable=stable)
    assert m.gain_margin == pytest.approx(2 * np.linalg.eigvalsh(M)[0] / (T * kd), rel=1e-6)
    assert m.gain_margin == pytest.approx(expected, abs=2e-3)
    assert stable == (expected > 1)


def test_siso_margins_agree_with_python_control():
    """A loop whose crossings lie inside the band: both methods measure the same margins."""
    import control
    P = control.c2d(control.tf([1.0], [0.05, 1.0, 0.0]), T)
    L = 20.0 * P * control.tf([1.0], [1.0, 0.0, 0.0, 0.0], T)      # three samples of delay
    gm, pm = control.stability_margins(L)[:2]
    w = frequency_grid(T, points=4000)
    m = loop_margins(freq_response(control.ss(L), w), w, T, stable=True)
    assert m.gain_margin == pytest.approx(gm, rel=2e-3)
    assert m.phase_margin_deg == pytest.approx(pm, rel=2e-3)


def test_delay_margin_brackets_the_whole_samples_that_destabilize():
    sc = pidac.load_scenario("fig7-pidac-vertical-printed").with_(
        controller={"kd": [0.5, 0.03], "kp": [1.0, 1.0], "ki": [0.07, 0.01], "esds_ur2": [820.0, 30000.0],
                    "esds_s": [200.0, 42.0], "esds_phi": [1.82, 70.0]})
    spec = loop_spec(sc)
    dm = config_result(spec, 0.0, 0).delay_margin_samples
    assert 1.2 < dm < 20
    k = math.floor(dm)
    assert 0.05 < dm - k < 0.95                    # not at a whole sample: the test can tell
    assert config_result(spec, 0.0, k).stable
    assert not config_result(spec, 0.0, k + 1).stable
