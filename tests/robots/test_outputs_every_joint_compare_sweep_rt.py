"""`pidac compare`, `pidac sweep` and `pidac control` on the 7-joint Panda keep every joint and
every parameter in their outputs (issue 20, point 3). Short runs (0.1-0.2 s); the expected
sizes come from the scenario's model, the values from independent direct runs where practical.
"""
from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest

import pidac
from pidac.cli import main

NAME = "panda-pidac-si"


@pytest.fixture(scope="module")
def model():
    return pidac.Controller.from_scenario(NAME).model


def test_compare_rows_table_and_figure_have_every_joint(tmp_path, model, monkeypatch):
    from pidac.paper import compare_report
    kept = []
    real = compare_report.error_figures

    def keep(series):
        kept.extend(real(series))
        return kept
    monkeypatch.setattr(compare_report, "error_figures", keep)
    out = tmp_path / "cmp"
    assert main(["compare", "--robot", "panda", "--out", str(out), "--seeds", "1", "--t-end", "0.1",
                 "--no-mujoco", "--workers", "1"]) == 0
    data = json.loads((out / "compare.json").read_text())
    assert len(data["rows"]) >= 5
    for r in data["rows"]:
        for k in ("rms_error", "max_error", "torque_rms", "torque_hf_rms", "rms_error_before_change"):
            assert len(r[k]) == model.n, (r["controller"], k)
    md = (out / "compare.md").read_text().splitlines()
    row = next(line for line in md if line.startswith("| pidac | native |"))
    rms_cell = row.split("|")[4]
    assert len(rms_cell.split(" / ")) == model.n
    axes = [ax for f in kept for ax in f.axes if ax.get_visible()]
    assert [ax.get_ylabel() for ax in axes] == [f"|e{j}| [rad]" for j in range(1, model.n + 1)]
    assert all(len(ax.lines) == len(data["rows"]) for ax in axes)      # every controller on every joint


def test_sweep_rows_have_every_joint_and_every_parameter(tmp_path, model):
    from pidac.sweep import read_results, run_sweep
    from pidac.sweep.plots import combined
    f = tmp_path / "sweep.toml"
    f.write_text(textwrap.dedent(f"""
        base = "{NAME}"
        seeds = [0]
        metrics = ["rms_error", "max_error", "sigma_hat"]
        [set.simulation]
        t_end = 0.1
        [[grid]]
        key = "controller.identification.forgetting"
        values = [0.999, 0.9995]
    """))
    run_sweep(f, tmp_path / "out", workers=1, progress=False)
    table, _ = read_results(tmp_path / "out")
    cols = table.column_names
    n, p = model.n, len(model.param_names)
    assert [c for c in cols if c.startswith("rms_error_")] == [f"rms_error_{j}" for j in range(1, n + 1)]
    assert [c for c in cols if c.startswith("sigma_hat_")] == [f"sigma_hat_{i}" for i in range(1, p + 1)]
    direct = pidac.simulate(pidac.load_scenario(NAME).with_(
        simulation={"t_end": 0.1, "seed": 0}, controller={"identification": {"forgetting": 0.999}})).summary()
    row = next(r for r in table.to_pylist() if r["controller.identification.forgetting"] == 0.999)
    assert [row[f"rms_error_{j}"] for j in range(1, n + 1)] == direct["rms_error"]
    assert [row[f"sigma_hat_{i}"] for i in range(1, p + 1)] == direct["sigma_hat"]
    # the figures' value of a per-joint metric combines all n joints (RMS over the joints)
    got = combined(table, "rms_error")
    want = [math.sqrt(np.mean(np.square([r[f"rms_error_{j}"] for j in range(1, n + 1)]))) for r in table.to_pylist()]
    np.testing.assert_allclose(got, want, rtol=1e-15)
    assert (tmp_path / "out" / "line.png").stat().st_size > 1000


def test_control_over_udp_logs_every_joint(tmp_path, model):
    from pidac.rt.client import ClientOptions, run_control
    from pidac.rt.local import LocalServer
    from pidac.rt.loop import LoopOptions
    from pidac.rt.server import ServerOptions
    sc = pidac.load_scenario("panda-pidac")
    t_end = 0.2
    opts = ClientOptions(seconds=t_end, fifo=False, figure=False, connect_timeout=60.0, loop=LoopOptions(pace=False))
    with LocalServer(sc, ServerOptions(lockstep=True, max_sessions=1, idle_exit=60.0), fifo=False) as srv:
        run = run_control(sc, *srv.address, tmp_path / "rt", opts)
    s = json.loads((tmp_path / "rt" / "summary.json").read_text())
    assert len(s["rms_error"]) == model.n and all(math.isfinite(x) for x in s["rms_error"])
    log = np.load(tmp_path / "rt" / "log.npz")
    k = int(s["samples"])
    for key in ("q", "tau_ctl", "tau_sent"):
        assert log[key].shape == (k, model.n), key
    assert log["truth_q"].shape[1] == model.n
    res = pidac.simulate(sc, t_end=t_end)          # lockstep: the same run as offline, every joint
    m = min(k, len(res.t))
    np.testing.assert_allclose(log["tau_sent"][:m], res.tau[:m], rtol=0, atol=1e-9)
    np.testing.assert_allclose(s["rms_error"], run.summary["rms_error"], rtol=0)


def test_fault_table_rows_have_every_joint(model):
    from pidac.paper.fault_table import fault_rows, markdown_table
    rows = fault_rows(t_end=0.1, seeds=1, faults=["none", "noise-0.5mrad"], scenarios={"panda": "panda-pidac"})
    direct = pidac.simulate("panda-pidac", t_end=0.1, seed=0).summary()
    for r in rows:
        assert len(r["rms_error"]) == len(r["max_error"]) == len(r["error_bound"]) == model.n
    assert rows[0]["rms_error"] == direct["rms_error"]          # the fault-free row is the plain run
    head = markdown_table(rows).splitlines()[0]
    assert "rms " + "/".join(f"e{j}" for j in range(1, model.n + 1)) + " [mrad]" in head
