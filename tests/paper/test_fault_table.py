"""Fault injection as scenario options, under every controller (issue 6, item 4)."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import pidac
from pidac.cli import main
from pidac import Flag
from pidac.paper.fault_table import CONTROLLERS, FAULTS, TORQUE_LIMIT, fault_rows, fault_scenario, markdown_table
from pidac.sim.output import write_run
from pidac.sim.scenario import ScenarioError, load_scenario
from pidac.sim.faults import fault_pack

T_END = 2.0


@pytest.fixture(scope="module")
def rows():
    return fault_rows(t_end=T_END, seeds=1)


def test_every_fault_runs_under_every_controller(rows):
    assert {(r["controller"], r["fault"]) for r in rows} == {(c, f.name) for c in CONTROLLERS for f in FAULTS}
    for r in rows:
        assert r["seeds"] == 1 and r["diverged"] in (0, 1)
        if not r["diverged"]:
            assert all(np.isfinite(r["rms_error"])) and all(np.isfinite(r["max_error"]))


def test_detectable_faults_are_flagged(rows):
    for r in rows:
        if r["expected_flag"] in ("stale", "stale_limit") and r["controller"] == "pid":
            # plain PID lags its reference by 0.1-0.8 rad, past controller.stale_error: a frozen
            # encoder cannot be told from its stalls, so the check stays quiet (by design)
            assert "stale" not in r["flags"], r
            continue
        if r["expected_flag"]:
            assert r["flagged"], r
            assert r["expected_flag"] in r["flags"]


def test_no_fault_run_keeps_its_own_bound(rows):
    for r in rows:
        if r["fault"] == "none":
            assert r["diverged"] == 0 and r["bound_kept"]
            np.testing.assert_allclose(r["error_bound"], [2 * v for v in r["max_error"]])


@pytest.mark.parametrize("ctrl", list(CONTROLLERS))
def test_spikes_are_flagged_in_the_log_exactly_where_they_happen(tmp_path, ctrl):
    sc = fault_scenario(load_scenario(CONTROLLERS[ctrl]), "spikes-0.5rad", T_END).with_(simulation={"seed": 3})
    res = pidac.simulate(sc)
    assert "glitch" in res.summary()["faults"] and not res.diverged
    n = res.t.size
    _, rnd = fault_pack(sc.faults.runtime(), n, sc.arm.n, sc.simulation.seed)
    spikes = set(np.flatnonzero(rnd[:, 0] < sc.faults.spike_prob).tolist()) - {0}
    write_run(res, tmp_path / "run", figures=False)
    with open(tmp_path / "run" / "log.csv") as fh:
        flags = np.array([int(row["fault_flags"]) for row in csv.DictReader(fh)])
    glitched = set(np.flatnonzero(flags & Flag.GLITCH).tolist())
    assert glitched == spikes and len(spikes) > 5
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert "glitch" in summary["faults"]


@pytest.mark.parametrize("option,value,flag", [
    ("drop_prob", 0.02, "dropped_sample"), ("spike_prob", 0.01, "glitch"), ("noise_std", 1e-4, None),
    ("jitter", 0.2, None), ("delay", 1, None)])
def test_each_fault_option_under_each_controller(option, value, flag):
    for name in CONTROLLERS.values():
        f = {option: value} if option != "spike_prob" else {option: value, "spike_mag": 100.0}
        s = pidac.simulate(load_scenario(name).with_(faults=f), t_end=1.0, seed=1).summary()
        if flag:
            assert flag in s["faults"], (name, s["faults"])
        assert s["t_end"] > 0


def test_saturation_flag_only_when_the_controller_knows_the_limit():
    for name in CONTROLLERS.values():
        base = load_scenario(name)
        known = pidac.simulate(fault_scenario(base, "saturation", T_END)).summary()
        unknown = pidac.simulate(fault_scenario(base, "actuator-limit", T_END)).summary()
        assert "saturated" in known["faults"] and known["saturated_samples"] > 0
        assert "saturated" not in unknown["faults"]
        tau = pidac.simulate(fault_scenario(base, "saturation", T_END)).tau
        assert np.all(np.abs(tau) <= np.array(TORQUE_LIMIT))


def test_payload_dropped_fault_is_a_payload_event_to_zero():
    sc = fault_scenario(load_scenario("fig8-pidac-si-vertical"), "payload-dropped", 15.0)
    assert [(p.t, p.mp) for p in sc.payload] == [(7.5, 0.0)]
    short = fault_scenario(load_scenario("fig8-pidac-si-vertical"), "payload-dropped", 2.0)
    assert [(p.t, p.mp) for p in short.payload] == [(1.0, 0.0)]      # inside a short run


def test_frozen_encoder_holds_the_reading_for_the_stated_samples():
    sc = fault_scenario(load_scenario("fig7-pidac-vertical"), "frozen-3-samples", T_END)
    f = sc.faults
    t = np.arange(int(round(T_END / sc.simulation.dt))) * sc.simulation.dt
    assert np.count_nonzero((f.freeze_start <= t) & (t < f.freeze_end)) == 3


def test_unknown_fault_and_mujoco_jitter_are_errors():
    with pytest.raises(ValueError, match="unknown fault"):
        fault_scenario(load_scenario("fig7-pidac-vertical"), "gremlins", 1.0)
    with pytest.raises(ScenarioError, match="jitter"):
        load_scenario("fig7-pidac-vertical").with_(simulation={"plant": "mujoco"}, faults={"jitter": 0.1})


def test_markdown_table_has_a_row_per_run_and_a_survival_line(rows):
    md = markdown_table(rows)
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(table) == len(rows) + 1                       # + the header row
    assert sum(line.startswith("| pid |") for line in table) == len(FAULTS)
    for c in CONTROLLERS:
        assert f"- **{c}** keeps the bound under:" in md


def test_pidac_faults_command_writes_md_and_json_atomically(tmp_path, capsys):
    out = tmp_path / "faults"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    assert main(["faults", "--out", str(out), "--t-end", "0.5"]) == 0
    assert "faults.md" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [".pidac-files", "faults.json", "faults.md", "mine.txt"]
    md = (out / "faults.md").read_text()
    data = json.loads((out / "faults.json").read_text())
    assert data["t_end"] == 0.5 and len(data["rows"]) == len(CONTROLLERS) * len(FAULTS)
    for r in data["rows"]:
        assert f"| {r['controller']} | {r['fault']} |" in md
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".pidac-tmp")]


def test_fault_report_section_for_reproduce():
    from pidac.paper.fault_table import fault_report
    r = fault_report(t_end=0.5, seeds=1)
    assert r["markdown"].startswith("## Faults") and len(r["rows"]) == len(CONTROLLERS) * len(FAULTS)
    assert r["claims"] == []
