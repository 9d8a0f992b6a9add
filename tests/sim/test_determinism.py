"""Same scenario and seed → bit-identical log, run to run and between the API and the CLI
(issue 6, item 6). The scenario switches every random fault on, so the seeded streams matter."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import pidac
from pidac.sim.scenario import builtin_text

T_END = 1.0


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    text = builtin_text("fig8-pidac-si-vertical").replace('name = "fig8-pidac-si-vertical"', 'name = "det"')
    text += ("\n[faults]\nnoise_std = 2e-4\nspike_prob = 0.01\nspike_mag = 0.5\ndrop_prob = 0.01\n"
             "jitter = 0.1\n")
    text = text.replace("friction_eps = 0.001", "friction_eps = 0.001\nseed = 7\ninitial_perturbation = 1e-3")
    f = tmp_path_factory.mktemp("det") / "det.toml"
    f.write_text(text)
    return f


@pytest.fixture(scope="module")
def cli_runs(scenario_file, tmp_path_factory):
    """Two CLI runs of the same file (in parallel processes) and one with another seed."""
    base = tmp_path_factory.mktemp("runs")
    outs = [base / "a", base / "b", base / "c"]
    extra = [[], [], ["--seed", "8"]]
    procs = [subprocess.Popen([sys.executable, "-m", "pidac", "run", str(scenario_file), "--out", str(o),
                               "--t-end", str(T_END), "--no-figures", *x],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for o, x in zip(outs, extra)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    return outs


def test_same_seed_gives_a_bit_identical_log_run_to_run(cli_runs):
    a, b, _ = cli_runs
    assert (a / "log.csv").read_bytes() == (b / "log.csv").read_bytes()
    assert (a / "summary.json").read_bytes() == (b / "summary.json").read_bytes()


def test_another_seed_gives_another_log(cli_runs):
    a, _, c = cli_runs
    assert (a / "log.csv").read_bytes() != (c / "log.csv").read_bytes()


def test_api_result_equals_the_cli_log(cli_runs, scenario_file):
    res = pidac.simulate(str(scenario_file), t_end=T_END)
    assert {"glitch", "dropped_sample"} <= set(res.summary()["faults"])   # the faults did fire
    log = np.loadtxt(cli_runs[0] / "log.csv", delimiter=",", skiprows=1)
    header = (cli_runs[0] / "log.csv").read_text().splitlines()[0].split(",")
    col = {n: i for i, n in enumerate(header)}
    assert log.shape[0] == res.t.size
    np.testing.assert_array_equal(log[:, col["t"]], np.round(res.t, 6))          # written as %.6f
    for j in (0, 1):                                                           # %.17g: exact
        np.testing.assert_array_equal(log[:, col[f"theta{j + 1}"]], res.theta[:, j])
        np.testing.assert_array_equal(log[:, col[f"theta_d{j + 1}"]], res.theta_d[:, j])
        np.testing.assert_array_equal(log[:, col[f"tau{j + 1}"]], res.tau[:, j])
        np.testing.assert_array_equal(log[:, col[f"e{j + 1}"]], res.error[:, j])
    for i in range(9):
        np.testing.assert_array_equal(log[:, col[f"J{i + 1}"]], res.sigma_hat[:, i])
    np.testing.assert_array_equal(log[:, col["fault_flags"]].astype(np.int64), res.flags)


def test_api_is_deterministic_in_process_and_across_log_strides(scenario_file):
    r1 = pidac.simulate(str(scenario_file), t_end=T_END)
    r2 = pidac.simulate(str(scenario_file), t_end=T_END)
    r10 = pidac.simulate(str(scenario_file), t_end=T_END, log_stride=10)
    for name in ("t", "theta", "theta_d", "tau", "flags", "sigma_hat"):
        np.testing.assert_array_equal(getattr(r1, name), getattr(r2, name))
        np.testing.assert_array_equal(getattr(r1, name)[::10], getattr(r10, name))
    assert r1.summary() == r2.summary()


def test_soak_loop_reproduces_simulate_bit_for_bit(scenario_file):
    """The soak's checked loop is the same closed loop as run_native (faults included)."""
    from pidac.paper.soak import run_checked
    res = pidac.simulate(str(scenario_file), t_end=T_END)
    chk = run_checked(str(scenario_file), t_end=T_END, keep_state=True, chunk=0.3)
    assert chk.max_error == np.abs(res.error).max(axis=0).tolist()
    np.testing.assert_array_equal(chk.controller.state.sigma, res.sigma_hat[-1])
    np.testing.assert_allclose(chk.rms_error, np.sqrt(np.mean(res.error ** 2, axis=0)), rtol=1e-12)
    assert set(chk.faults) == set(res.summary()["faults"])
