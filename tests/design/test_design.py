"""`pidac design` on an arm no built-in uses (a 4-joint URDF with friction and damping): the files
it writes load and run, their options follow the URDF, their delay margin with one sample of delay
is >= 1.5 samples, and design.json's margins are what `pidac analyze FILE --delay 1` recomputes."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import pidac  # noqa: E402

from .small_arm import write  # noqa: E402

KINDS = ("pid", "pidac", "pidac-si", "pidac-si-exciting")


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pidac", *args], capture_output=True, text=True, cwd=cwd,
                          env=dict(os.environ), timeout=900)


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    urdf = write(tmp)
    r = cli("design", str(urdf), "--payload-frame", "tool0", "--check-seconds", "1", "--out", str(tmp / "out"),
            cwd=tmp)
    assert r.returncode == 0, r.stderr
    return tmp / "out", json.loads((tmp / "out" / "design.json").read_text()), r.stdout


def test_writes_the_four_scenarios_and_the_reports(designed):
    out, d, stdout = designed
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == sorted([f"arm4-{k}.toml" for k in KINDS] + ["design.json", "design.md"])
    assert set(d["designs"]) == set(KINDS) and d["n"] == 4 and d["delay"] == 1
    text = (out / "arm4-pidac.toml").read_text()
    assert text.startswith("# arm4-pidac: written by pidac design") and "torque_limit = effort" in text
    assert "| design |" in (out / "design.md").read_text()
    assert "wrote 4 scenarios" in stdout


def test_options_follow_the_urdf(designed):
    out, d, _ = designed
    for k in KINDS:
        sc = pidac.load_scenario(out / f"arm4-{k}.toml")
        c = sc.controller
        assert c.torque_limit == "effort"                      # the URDF has effort limits
        lim = sc.arm.runtime().position_limits
        home = np.array(sc.simulation.initial_angle)
        assert np.all(home > lim[:, 0]) and np.all(home < lim[:, 1])
        if k == "pid":
            assert c.feedforward == "none"
        elif k == "pidac":                                     # friction in <dynamics>: from the URDF's values
            assert c.feedforward == "gravity+friction" and c.feedforward_source == "nominal"
            assert not c.identification.enabled
        else:
            assert c.feedforward == "gravity+friction" and c.identification.enabled


def test_margins_are_what_pidac_analyze_recomputes(designed):
    out, d, _ = designed
    from pidac.analysis import analyze
    for k, v in d["designs"].items():
        r = analyze(str(out / v["path"]), delay=1)
        assert v["delay_margin_samples"] == pytest.approx(r.delay_margin_samples, rel=1e-9, abs=1e-12)
        assert v["gain_margin_db"] == pytest.approx(r.gain_margin_db, rel=1e-9, abs=1e-12)
        assert v["phase_margin_deg"] == pytest.approx(r.phase_margin_deg, rel=1e-9, abs=1e-12)
        assert r.stable and r.delay_margin_samples >= 1.5, (k, r.delay_margin_samples)


def test_the_files_run(designed):
    out, d, _ = designed
    for k, v in d["designs"].items():
        assert len(v["check_rms"]) == 4 and all(math.isfinite(x) for x in v["check_rms"]) and not v["check_diverged"]
    r = cli("run", str(out / "arm4-pidac.toml"), "--t-end", "0.5", "--no-figures", "--out", str(out.parent / "run"),
            cwd=out.parent)
    assert r.returncode == 0 and "rms error" in r.stdout, r.stderr


def test_nominal_feedforward_is_the_urdf_gravity_and_friction(designed):
    """feedforward_source = 'nominal': the feedforward is g(θ_d) + c_v θ̇_d + c_c sgn θ̇_d with the
    URDF's values (Pinocchio's gravity, the <dynamics> numbers), identification off."""
    out, _, _ = designed
    from pidac.control.layout import W
    sc = pidac.load_scenario(out / "arm4-pidac.toml")
    ctl = pidac.Controller.from_scenario(sc)
    ctl.step(np.array(sc.simulation.initial_angle), 0.0)
    ctl.step(np.array(sc.simulation.initial_angle), 0.002)
    ref = ctl.reference(0.002)
    model = sc.arm.runtime()
    want = model.gravity(ref[0]) + 1.0 * ref[1] + 1.0 * np.sign(ref[1])      # damping = friction = 1 per joint
    np.testing.assert_allclose(ctl.state.work[W.FF], want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("args,words", [
    (["--payload-frame", "tool9"], ["payload_frame 'tool9'"]),
    (["--payload-frame", "tool0", "--lock", "j7"], ["locked joint 'j7'"]),
    (["--payload-frame", "tool0", "--home", "0", "3.0", "0", "0"], ["--home", "joint 2 (j2)", "outside"]),
    (["--payload-frame", "tool0", "--home", "0", "0"], ["--home needs 4"]),
    (["--payload-frame", "tool0", "--amplitude", "2.9"], ["--amplitude"]),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, args, words):
    urdf = write(tmp_path)
    r = cli("design", str(urdf), *args, "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pidac: error: "), r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not (tmp_path / "out").exists()


def test_nominal_feedforward_option_checks():
    from pidac.control.config import ControllerConfig, IdentificationConfig
    with pytest.raises(ValueError, match="feedforward_source = 'nominal'"):
        ControllerConfig(feedforward_source="nominal")                       # no feedforward
    with pytest.raises(ValueError, match="feedforward_source = 'nominal'"):
        ControllerConfig(feedforward="gravity", feedforward_source="nominal",
                         identification=IdentificationConfig(enabled=True))
    with pytest.raises(ValueError, match="need \\[controller.identification\\] enabled"):
        ControllerConfig(feedforward="gravity")                              # identified: needs the identifier
    assert ControllerConfig(feedforward="gravity", feedforward_source="nominal").feedforward == "gravity"


def test_home_of_a_continuous_joint_is_zero_without_a_warning():
    """A continuous joint (limits ±inf, the Kinova's) gets 0, a limited one the middle of its
    limits, and no NumPy warning reaches the output (inf - inf used to be averaged)."""
    import types
    import warnings

    from pidac.analysis.arm_design import _home
    model = types.SimpleNamespace(position_limits=np.array([[-1.0, 2.0], [-np.inf, np.inf], [0.5, 1.5],
                                                            [0.2, np.inf], [-np.inf, -0.3]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q, why = _home(model, None)
    assert q.tolist() == [0.5, 0.0, 1.0, 0.2, -0.3] and "middle" in why     # one-sided: its finite bound


def test_design_md_marks_a_margin_below_its_floor(tmp_path):
    """The search checks the floors at two postures; the full analysis can find less, and
    design.md says so in the row (the Panda's PID baseline: phase margin 7.9° against 15°)."""
    from pidac.analysis.arm_design import ArmDesign, DesignedController
    from pidac.analysis.arm_design_files import write_reports

    def one(kind, pm):
        return DesignedController(kind=kind, path=f"a-{kind}.toml", scale=0.35, kp_ratio=1.0, kp=(1.0,), ki=(1.0,),
                                  kd=(1.0,), lpf_cutoff_hz=2.0, stable=True, gain_margin_db=6.0,
                                  phase_margin_deg=pm, delay_margin_samples=1.8, torque_noise=0.2)
    d = ArmDesign(name="a", urdf="a.urdf", n=1, joint_names=("j1",), delay=1, home=(0.0,), amplitude=(0.1,),
                  payload_frame="tool0", payload=(0.1, 0.3), choices=(), rule={"lam": [1.0], "rho": 1.0, "kd": [1.0]},
                  designs={"pid": one("pid", 7.9), "pidac": one("pidac", 30.6)}, floors=(1.5, 3.0, 15.0))
    write_reports(tmp_path, d)
    rows = {line.split("|")[1].strip(): line for line in (tmp_path / "design.md").read_text().splitlines()
            if line.startswith("| `a-")}
    assert "| 7.9 BELOW |" in rows["`a-pid.toml`"] and "BELOW" not in rows["`a-pidac.toml`"]
    assert json.loads((tmp_path / "design.json").read_text())["floors"] == [1.5, 3.0, 15.0]
