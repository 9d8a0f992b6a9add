"""Each baseline kind runs from its built-in scenario (pidac.simulate and ``pidac run``), and
the [controller] options the baselines do not have are one-line errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

import pidac
from pidac.cli import main
from pidac.control.law_controller import LawController

KINDS = {"compare-ctc-oracle": "ctc-oracle", "compare-ctc-nominal": "ctc-nominal",
         "compare-pd-gravity": "pd-gravity", "compare-tdc": "tdc", "compare-indi": "indi",
         "compare-indi-columns": "indi", "compare-slotine-li": "slotine-li"}


@pytest.mark.parametrize("name", sorted(KINDS))
def test_kind_runs_from_its_scenario(name):
    sc = pidac.load_scenario(name)
    assert isinstance(pidac.Controller.from_scenario(sc), LawController)
    r = pidac.simulate(sc, t_end=0.5)
    assert r.meta["controller"] == KINDS[name]
    assert r.t.size == 250 or r.diverged
    if name in ("compare-ctc-oracle", "compare-pd-gravity", "compare-slotine-li"):
        # the start: θ(0) = 0 = θ_d(0); a model-based law tracks within 0.1 rad in 0.5 s
        assert not r.diverged and np.max(np.abs(r.error)) < 0.1


def test_pidac_run_on_a_baseline(tmp_path):
    assert main(["run", "compare-ctc-oracle", "--t-end", "0.3", "--out", str(tmp_path / "o"),
                 "--no-figures"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["controller"] == "ctc-oracle" and not s["diverged"]


def test_mass_matrix_oracle_switches_the_model_at_the_change():
    """CTC with the oracle model after the change is CTC with the nominal model of the new
    payload: the oracle sees the true arm, which the loop updates."""
    sc = pidac.load_scenario("compare-ctc-oracle")
    a = pidac.simulate(sc.with_(payload=[{"t": 0.0, "mp": 0.25}]), t_end=0.4)
    b = pidac.simulate(sc.with_(controller={"mass_matrix": "nominal", "model_payload": 0.25},
                                payload=[{"t": 0.0, "mp": 0.25}]), t_end=0.4)
    np.testing.assert_array_equal(a.tau, b.tau)


@pytest.mark.parametrize("over, words", [
    ({"kind": "ctc", "mass_matrix": "zero"}, "needs a model"),
    ({"kind": "slotine-li", "identification": {"enabled": True}}, "adapts its own"),
    ({"kind": "tdc", "law": {"gains": "explicit"}}, "needs controller.law.kp"),
    ({"kind": "indi", "law": {"indi_g_factor": 0.5}}, "indi_g_factor"),
])
def test_bad_law_options_are_one_line_errors(over, words):
    sc = pidac.load_scenario("fig7-pidac-vertical")
    with pytest.raises(ValueError) as e:
        pidac.simulate(sc.with_(controller=over), t_end=0.1)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_explicit_gains_reach_the_law():
    sc = pidac.load_scenario("compare-ctc-oracle").with_(
        controller={"law": {"gains": "explicit", "kp": [400.0, 300.0], "kd": [40.0], "ki": [0.0, 0.0]}})
    p = pidac.Controller.from_scenario(sc).law.params
    assert (p.kp, p.kd, p.ki) == ((400.0, 300.0), (40.0, 40.0), (0.0, 0.0))
