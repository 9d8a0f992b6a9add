"""A short soak (the CI version of ``pidac soak --hours 1``; issue 6, item 5)."""
from __future__ import annotations

import json

import numpy as np

from pidac.cli import main
from pidac.sim.scenario import load_scenario
from pidac.paper.soak import soak


def test_short_soak_passes(tmp_path):
    js = tmp_path / "soak.json"
    r = soak(hours=60 / 3600, json_path=js)            # 60 s simulated: 30 000 samples
    assert r.ok, r.text()
    assert r.samples == 30000 and not r.diverged
    assert r.nonfinite_samples == 0
    assert r.p_max_asymmetry == 0.0 and r.p_cholesky_failures == 0 and r.p_min_eig > 0
    assert all(e <= r.error_bound for e in r.max_error)
    assert r.p_checked_every_sample and r.eig_checked_every_s == 5.0
    assert len(r.windows) == 12
    d = json.loads(js.read_text())
    assert d["ok"] is True and d["samples"] == 30000 and d["checks"]["p_positive_definite"] is True
    assert "PASS" in r.text() and "FAIL" not in r.text()
    # the payload change of the scenario happened and the estimates stayed finite
    after = load_scenario("fig8-pidac-si-vertical").arm.replace(mp=0.25).base_params()
    assert np.all(np.isfinite(d["sigma_hat"])) and d["sigma_true"] == after.tolist()


def test_soak_reports_a_failure_honestly():
    """A bound it cannot keep makes the verdict FAIL, with the failing check marked."""
    r = soak(hours=20 / 3600, error_bound=1e-3)
    assert not r.ok and not r.checks["error_bounded"] and r.checks["p_positive_definite"]
    assert "[FAIL] max |e|" in r.text() and "verdict: FAIL" in r.text()


def test_soak_command(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["soak", "--hours", str(20 / 3600), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "verdict: PASS" in out and json.loads(js.read_text())["ok"] is True
