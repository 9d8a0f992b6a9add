"""Bad [arm] / [reference] for URDF arms: one-line ScenarioError naming the problem; CLI exit 2,
nothing written."""
from __future__ import annotations

import pytest

import pidac
from pidac.cli import main
from pidac.sim.scenario import parse_scenario

LINK = ('<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" '
        'ixz="0" iyz="0"/></inertial></link>')
REV = ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
       '<limit effort="10" velocity="2" lower="-1" upper="1"/></joint>')
REV2 = REV + REV.replace('"j1"', '"j2"').replace('link="a"/><child link="b"', 'link="b"/><child link="c"')
FIXED = '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
CTL1 = {"kp": [1.0], "ki": [0.0], "kd": [0.1]}


def _toml(tmp_path, arm_lines, extra=""):
    p = tmp_path / "s.toml"
    p.write_text("[simulation]\ninitial_angle = [0.0]\n[arm]\n" + arm_lines +
                 "\n[reference]\namplitude = 0.2\n[controller]\nkp = [1.0]\nki = [0.0]\nkd = [0.1]\n" + extra)
    return p


def _urdf(tmp_path, body, name="arm.urdf"):
    (tmp_path / name).write_text(f'<robot name="r">{body}</robot>')


def _assert_one_line_error(fn, *words):
    with pytest.raises(pidac.ScenarioError) as e:
        fn()
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_urdf_relative_to_scenario_file_runs(tmp_path):
    # two joints (a one-joint arm's model: tests/models/test_urdf_model.py)
    _urdf(tmp_path, LINK.format(n="a") + LINK.format(n="b") + LINK.format(n="c") + REV2)
    text = _toml(tmp_path, 'urdf = "arm.urdf"\npayload_frame = "c"\nmp = 0.2').read_text()
    for a, b in (("[0.0]", "[0.0, 0.0]"), ("[1.0]", "[1.0, 1.0]"), ("[0.1]", "[0.1, 0.1]")):
        text = text.replace(a, b)
    (tmp_path / "s.toml").write_text(text)
    sc = pidac.load_scenario(tmp_path / "s.toml")
    assert sc.arm.n == 2 and sc.arm.runtime().urdf_path == str(tmp_path / "arm.urdf")
    assert not pidac.simulate(sc, t_end=0.1).diverged


@pytest.mark.parametrize("arm,words", [
    ('urdf = "arm.urdf"', ["malformed URDF", "arm.urdf"]),
    ('urdf = "missing.urdf"', ["not found", "missing.urdf"]),
])
def test_malformed_or_missing_urdf(tmp_path, arm, words):
    (tmp_path / "arm.urdf").write_text("<robot name='r'><link name='a'>")
    _assert_one_line_error(lambda: pidac.load_scenario(_toml(tmp_path, arm)), "arm", *words)


def test_no_actuated_joint(tmp_path):
    _urdf(tmp_path, LINK.format(n="a") + LINK.format(n="b") + FIXED)
    _assert_one_line_error(lambda: pidac.load_scenario(_toml(tmp_path, 'urdf = "arm.urdf"')), "no actuated joint")


def test_unknown_payload_frame_and_locked_joint():
    _assert_one_line_error(lambda: parse_scenario({"arm": {"robot": "ur5", "payload_frame": "flange9"}}),
                    "payload_frame 'flange9'")
    _assert_one_line_error(lambda: parse_scenario({"arm": {"robot": "panda", "locked_joints": ["elbow"]}}),
                    "locked joint 'elbow'")


def test_robot_and_urdf_both_or_unknown_robot():
    _assert_one_line_error(lambda: parse_scenario({"arm": {"robot": "ur5", "urdf": "x.urdf"}}), "exactly one")
    _assert_one_line_error(lambda: parse_scenario({"arm": {"robot": "ur10"}}), "arm.robot")
    _assert_one_line_error(lambda: parse_scenario({"arm": {"robot": "ur5", "l1": 0.3}}), "arm.l1", "unknown key")


def test_wrong_number_of_joints():
    sc = pidac.load_scenario("ur5-pidac")
    _assert_one_line_error(lambda: sc.with_(reference={"amplitude": [0.1] * 7}), "reference.amplitude", "(6)")
    _assert_one_line_error(lambda: sc.with_(controller={"kd": [1.0] * 2}), "controller.kd", "(6)")
    _assert_one_line_error(lambda: sc.with_(simulation={"initial_angle": [0.0] * 7}), "initial_angle", "(6)")


def test_reference_beyond_position_and_velocity_limits():
    sc = pidac.load_scenario("panda-pidac")
    off = list(sc.reference.offset)
    off[3] = -0.2                                       # joint 4's range is [-3.07, -0.07] rad
    _assert_one_line_error(lambda: sc.with_(reference={"offset": off}), "joint 4 (panda_joint4)", "upper limit")
    _assert_one_line_error(lambda: sc.with_(reference={"amplitude": 0.3, "period": 0.5}), "velocity limit")
    _assert_one_line_error(lambda: sc.with_(reference={"identification_phase": 2.0, "multisine_amplitude": 1.0}),
                    "reference: joint")


def test_samples_reference_beyond_limits(tmp_path):
    rows = "\n".join(f"{k * 0.01:.2f},{0.5 * k:.3f}" for k in range(30))
    (tmp_path / "ref.csv").write_text("t,q1\n" + rows + "\n")
    _urdf(tmp_path, LINK.format(n="a") + LINK.format(n="b") + REV)
    p = _toml(tmp_path, 'urdf = "arm.urdf"', "").read_text().replace(
        "[reference]\namplitude = 0.2", '[reference]\nkind = "samples"\nfile = "ref.csv"')
    p = p.replace("[simulation]\n", "[simulation]\nt_end = 0.2\n")
    (tmp_path / "s.toml").write_text(p)
    _assert_one_line_error(lambda: pidac.load_scenario(tmp_path / "s.toml"), "reference.file", "limit")


def test_cli_exit_2_nothing_written(tmp_path, capsys):
    _urdf(tmp_path, LINK.format(n="a") + LINK.format(n="b") + FIXED)
    out = tmp_path / "out"
    assert main(["run", str(_toml(tmp_path, 'urdf = "arm.urdf"')), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pidac: error:") and "no actuated joint" in err and "\n" not in err
    assert not out.exists()
    assert main(["robots", "--out", str(out), "--t-end", "-1"]) == 2
    assert not out.exists()


def test_locked_joints_empty_list_means_lock_none(tmp_path):
    """`[arm] locked_joints = []` is accepted (issue 20): no joint is locked, as with no key on an
    arm whose default locks none; an empty list where a value per joint is needed is still refused."""
    _urdf(tmp_path, LINK.format(n="a") + LINK.format(n="b") + LINK.format(n="c") + REV2)
    text = _toml(tmp_path, 'urdf = "arm.urdf"\nlocked_joints = []\nlocked_positions = []').read_text()
    for a, b in (("[0.0]", "[0.0, 0.0]"), ("[1.0]", "[1.0, 1.0]"), ("[0.1]", "[0.1, 0.1]")):
        text = text.replace(a, b)
    (tmp_path / "s.toml").write_text(text)
    sc = pidac.load_scenario(tmp_path / "s.toml")
    model = sc.arm.runtime()
    assert sc.arm.n == 2 and model.locked == {} and model.joint_names == ("j1", "j2")
    (tmp_path / "s.toml").write_text(text.replace("locked_positions = []", "rotor_inertia = []"))
    _assert_one_line_error(lambda: pidac.load_scenario(tmp_path / "s.toml"), "rotor_inertia", "must not be empty")


def test_locked_joints_empty_on_the_panda_unlocks_its_fingers(tmp_path):
    """On the Panda, [] overrides the default (both fingers locked): its mimic finger joint is
    then a one-line error, not a silent default."""
    sc = pidac.load_scenario("panda-pidac")
    assert sc.arm.runtime().locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    _assert_one_line_error(lambda: sc.with_(arm={"locked_joints": []}), "mimic", "panda_finger_joint")
