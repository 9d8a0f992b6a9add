"""``pidac analyze`` / ``pidac tune``: outputs written whole, bad input in one line with exit 2."""
from __future__ import annotations

import json
import tomllib
import warnings

import pytest

import pidac
from pidac.cli import main

warnings.filterwarnings("ignore", category=RuntimeWarning)


def test_analyze_writes_json_and_figures(tmp_path, capsys):
    js = tmp_path / "a.json"
    assert main(["analyze", "fig7-pidac-vertical", "--json", str(js), "--out", str(tmp_path / "out")]) == 0
    d = json.loads(js.read_text())
    assert d["stable"] is True and d["delay"] == 0
    for k in ("max_pole_modulus", "gain_margin_db", "phase_margin_deg", "delay_margin_samples", "noise_gain"):
        assert k in d
    assert (tmp_path / "out" / "bode.png").stat().st_size > 10_000
    assert (tmp_path / "out" / "nyquist.png").stat().st_size > 10_000
    assert "STABLE" in capsys.readouterr().out


def test_analyze_with_delay_reports_unstable(tmp_path):
    js = tmp_path / "a.json"
    assert main(["analyze", "fig7-pidac-vertical", "--delay", "1", "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["stable"] is False and d["delay"] == 1


@pytest.mark.parametrize("argv", [
    ["analyze", "no-such-scenario"],
    ["analyze", "fig7-pidac-vertical", "--delay", "51"],
    ["analyze", "fig7-pidac-vertical", "--delay", "1.5"],
    ["analyze", "fig7-pidac-vertical", "--json", "/nonexistent-dir/a.json"],
    ["tune", "fig7-pidac-vertical", "--delay", "1", "--out", "x.toml"],
    ["tune", "fig7-pidac-vertical", "--delay", "1", "--noise", "-1", "--out", "x.toml"],
    ["tune", "fig7-pidac-vertical", "--delay", "1", "--noise", "0.002", "--methods", "rk4", "--out", "x.toml"],
    ["tune", "fig7-pidac-vertical", "--delay", "1", "--noise", "0.002", "--out", "/nonexistent-dir/x.toml"],
])
def test_bad_input_is_one_line_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pidac: error:") and "\n" not in err
    assert not (tmp_path / "x.toml").exists()


def test_tune_writes_a_valid_scenario_with_only_controller_keys_changed(tmp_path):
    out = tmp_path / "t.toml"
    rc = main(["tune", "fig7-pidac-vertical-printed", "--delay", "1", "--noise", "0.002",
               "--phase-margin-deg", "30", "--max-torque-noise", "1.0", "--maxiter", "1", "--popsize", "1",
               "--methods", "euler", "--out", str(out)])
    assert rc in (0, 1)                               # 1: no design met the constraints in this budget
    sc = pidac.load_scenario(str(out))
    base = pidac.load_scenario("fig7-pidac-vertical-printed")
    for section in ("simulation", "arm", "payload", "reference", "faults"):
        assert getattr(sc, section) == getattr(base, section)
    assert sc.name == "t"
    assert tomllib.loads(out.read_text())["controller"]["esds"] == "stage"


TUNED = {"kp", "ki", "kd", "lpf_cutoff_hz", "esds_ur2", "esds_s", "esds_phi", "esds_method"}


@pytest.mark.parametrize("tuned, printed, extra", [
    ("fig7-pidac-vertical-tuned", "fig7-pidac-vertical-printed", set()),
    ("fig8-pidac-si-vertical-tuned", "fig8-pidac-si-vertical-printed", {"mass_matrix", "feedforward", "identification"})])
def test_tuned_builtins_keep_the_printed_arm_and_change_only_the_tuned_controller_keys(tuned, printed, extra):
    sc, base = pidac.load_scenario(tuned), pidac.load_scenario(printed)
    for section in ("simulation", "arm", "payload", "reference", "faults"):
        assert getattr(sc, section) == getattr(base, section)
    assert sc.arm.rotor_inertia == (0.0, 0.0) and sc.simulation.dt == 2e-3
    new, old = sc.controller.model_dump(), base.controller.model_dump()
    changed = {k for k in new if new[k] != old[k]}
    assert changed <= TUNED | extra
