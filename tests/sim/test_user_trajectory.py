"""User trajectories: [reference] kind = "samples" from a CSV file, or an array / a callable from Python."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import pidac
from pidac.sim.scenario import ScenarioError

W = 2 * math.pi / 5.0


def _write(tmp_path, t, cols, header, name="traj.csv"):
    f = tmp_path / name
    rows = [",".join(header)] + [",".join(repr(float(v)) for v in r) for r in np.column_stack([t] + cols)]
    f.write_text("\n".join(rows) + "\n")
    return f


def _scenario(tmp_path, csv_name="traj.csv", t_end=2.0):
    text = pidac.sim.scenario.builtin_text("fig7-pidac-vertical")
    text = text.replace("t_end = 15.0", f"t_end = {t_end}")
    text = text.replace("[reference]", f'[reference]\nkind = "samples"\nfile = "{csv_name}"', 1)
    f = tmp_path / "my.toml"
    f.write_text(text)
    return f


def test_csv_angles_with_spline_derivatives(tmp_path):
    t = np.arange(0, 2.2, 0.01)
    q1, q2 = 0.7 * np.sin(W * t), 0.3 * np.cos(W * t) - 0.3
    _write(tmp_path, t, [q1, q2], ["t", "q1", "q2"])
    sc = pidac.load_scenario(_scenario(tmp_path))
    assert sc.reference.file.endswith("traj.csv")           # resolved next to the scenario file
    ctl = pidac.Controller.from_scenario(sc)
    tab = ctl._rtab
    tk = np.arange(tab.shape[0]) * 2e-3
    np.testing.assert_allclose(tab[:, 0, 0], 0.7 * np.sin(W * tk), atol=1e-9)
    np.testing.assert_allclose(tab[:, 1, 0], 0.7 * W * np.cos(W * tk), atol=2e-6)
    np.testing.assert_allclose(tab[:, 2, 1], -0.3 * W * W * np.cos(W * tk), atol=2e-4)
    r = pidac.simulate(sc)
    assert not r.diverged
    np.testing.assert_allclose(r.theta_d[:, 1], 0.3 * np.cos(W * r.t) - 0.3, atol=1e-9)


def test_csv_with_derivative_columns_uses_them(tmp_path):
    t = np.arange(0, 2.1, 2e-3)
    q = [0.5 * np.sin(W * t)] * 2
    dq = [0.5 * W * np.cos(W * t)] * 2
    ddq = [-0.5 * W * W * np.sin(W * t)] * 2
    _write(tmp_path, t, q + dq + ddq, ["t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2"])
    ctl = pidac.Controller.from_scenario(_scenario(tmp_path))
    tk = np.arange(ctl._rtab.shape[0]) * 2e-3
    np.testing.assert_allclose(ctl._rtab[:, 2, 0], -0.5 * W * W * np.sin(W * tk), atol=1e-12)


def test_python_reference_as_array_and_callable():
    sc = pidac.load_scenario("fig7-pidac-vertical").with_(simulation={"t_end": 1.0})
    f = lambda t: np.array([[0.7 * math.sin(W * t)] * 2, [0.7 * W * math.cos(W * t)] * 2,  # noqa: E731
                            [-0.7 * W * W * math.sin(W * t)] * 2])
    a = pidac.simulate(sc, reference=f)
    table = np.array([f(k * 2e-3) for k in range(500)])
    b = pidac.simulate(sc, reference=table)
    c = pidac.simulate(sc)                   # the scenario's own sine: the same numbers
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_allclose(a.theta, c.theta, atol=1e-12)


@pytest.mark.parametrize("case, expect", [
    ("decreasing", "strictly increasing"), ("nan", "not a number"), ("short", "cover"),
    ("columns", "columns"), ("missing", "not found"), ("header", "first column must be 't'")])
def test_bad_trajectory_files_are_one_line_errors(tmp_path, case, expect):
    t = np.arange(0, 2.2, 0.01)
    q = [0.1 * np.sin(t)] * 2
    if case == "decreasing":
        t = t.copy()
        t[50] = t[49]
    if case == "short":
        t = t[:100]
        q = [v[:100] for v in q]
    name = "traj.csv"
    if case == "missing":
        name = "nope.csv"
    else:
        hdr = ["time", "q1", "q2"] if case == "header" else ["t", "q1", "q2"]
        cols = q if case != "columns" else q + [q[0]]
        hdr = hdr + (["x"] if case == "columns" else [])
        f = _write(tmp_path, t, cols, hdr)
        if case == "nan":
            f.write_text(f.read_text().replace("0.0,", "abc,", 1))
    with pytest.raises(ScenarioError, match=expect) as e:
        pidac.load_scenario(_scenario(tmp_path, name))
    assert "\n" not in str(e.value)


def test_cli_bad_trajectory_exit_2_and_nothing_written(tmp_path):
    f = _scenario(tmp_path, "nope.csv")
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "pidac", "run", str(f), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.startswith("pidac: error:") and p.stderr.count("\n") == 1
    assert "Traceback" not in p.stderr and not out.exists()
