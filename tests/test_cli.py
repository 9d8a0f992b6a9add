"""The CLI through subprocess: help, scenarios, run, errors, reproduce (issue 3)."""
import csv
import json
import subprocess
import sys

import pytest


def pidac(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pidac", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_help_lists_the_commands():
    r = pidac("--help")
    assert r.returncode == 0
    for cmd in ("scenarios", "run", "reproduce", "bench", "faults", "soak"):
        assert cmd in r.stdout
    # the description fits an n-joint library (issue 20), not the paper's arm alone
    text = " ".join(r.stdout.split())
    assert "2-link" not in text and "any number of joints" in text


def test_scenarios_lists_builtins_and_show_prints_valid_toml(tmp_path):
    r = pidac("scenarios")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines() if line.strip()]
    for n in ("fig5-pid-horizontal", "fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical",
              "fig5-pid-horizontal-printed", "fig8-pidac-si-vertical-printed"):
        assert n in names
    s = pidac("scenarios", "--show", "fig7-pidac-vertical")
    assert s.returncode == 0
    f = tmp_path / "copy.toml"
    f.write_text(s.stdout.replace('name = "fig7-pidac-vertical"', 'name = "my-copy"'))
    out = tmp_path / "out"
    r = pidac("run", str(f), "--out", str(out), "--t-end", "0.5", "--no-figures")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["scenario"] == "my-copy"


def test_run_writes_summary_log_and_figures(tmp_path):
    out = tmp_path / "run"
    r = pidac("run", "fig8-pidac-si-vertical", "--out", str(out), "--t-end", "8")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "controller", "plane", "variant", "diverged", "rms_error", "max_error",
                "rms_error_after_change", "max_error_after_change", "sigma_hat", "sigma_true"):
        assert key in s
    assert s["controller"] == "pidac-si" and s["plane"] == "vertical" and s["diverged"] is False
    assert len(s["rms_error"]) == 2 and len(s["sigma_hat"]) == 9 and len(s["sigma_true"]) == 9
    assert s["rms_error_after_change"] is not None
    with open(out / "log.csv") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    for c in ("t", "theta1", "theta2", "theta_d1", "theta_d2", "e1", "e2", "tau1", "tau2", "J1", "J9"):
        assert c in head
    assert len(rows) - 1 == 4000
    i = head.index
    row = [float(x) for x in rows[100]]
    assert row[i("e1")] == pytest.approx(row[i("theta_d1")] - row[i("theta1")], abs=1e-12)
    for png in ("error.png", "torque.png", "estimates.png"):
        assert (out / png).stat().st_size > 1000


def test_diverging_run_is_reported_not_crashed(tmp_path):
    out = tmp_path / "div"
    r = pidac("run", "fig7-pidac-vertical-printed", "--out", str(out), "--t-end", "2")
    assert r.returncode == 0, r.stderr
    assert "DIVERGED" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["diverged"] is True and 0 < s["t_diverged"] < 2


def test_malformed_scenario_one_line_error(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "bad"\n[arm]\nm1 = -1.0\n')
    out = tmp_path / "o"
    r = pidac("run", str(f), "--out", str(out))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "arm.m1" in lines[0] and "Traceback" not in r.stderr
    assert not out.exists()


def test_reproduce_short_horizon(tmp_path):
    out = tmp_path / "rep"
    r = pidac("reproduce", "--out", str(out), "--t-end", "1.0", "--seeds", "1", "--no-mujoco")
    assert r.returncode == 0, r.stderr
    text = (out / "report.md").read_text()
    assert "claims" in text and "| 1 |" in text and "memory" in text
    assert str(out / "report.md") in r.stdout
    assert (out / "fig7-pidac-vertical" / "summary.json").exists()
    assert "run fig5-pid-horizontal" in r.stderr            # progress, a line per step
