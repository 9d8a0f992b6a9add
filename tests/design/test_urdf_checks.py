"""A user's URDF is checked: a non-physical inertia or mass, a tree that is not a serial chain, a
missing frame or joint, a home outside the limits are one line `pidac: error: ...`, exit 2, and
nothing else on stderr (urdfdom's C++ message included); defaults that depend on n follow the arm."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytest.importorskip("pinocchio")

import pidac  # noqa: E402
from pidac.models.urdf import UrdfError, from_urdf  # noqa: E402

from .small_arm import arm_urdf, write  # noqa: E402

TOML = """name = "arm4-run"
[simulation]
t_end = 0.02
{sim}
[arm]
urdf = "{urdf}"
payload_frame = "{frame}"
{arm}
[reference]
amplitude = 0.1
period = 5.0
[controller]
kind = "pid"
kp = [10.0, 10.0, 10.0, 10.0]
kd = [1.0, 1.0, 1.0, 1.0]
ki = [0.0, 0.0, 0.0, 0.0]
"""


def scenario(tmp_path, urdf_text, *, frame="tool0", sim="", arm=""):
    (tmp_path / "arm.urdf").write_text(urdf_text)
    p = tmp_path / "arm.toml"
    p.write_text(TOML.format(urdf="arm.urdf", frame=frame, sim=sim, arm=arm))
    return p


def cli(*args, cwd):
    env = {**os.environ, "NUMBA_DISABLE_JIT": os.environ.get("NUMBA_DISABLE_JIT", "0")}
    return subprocess.run([sys.executable, "-m", "pidac", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


TWO_ROOTS = arm_urdf(extra='<link name="loose"><inertial><mass value="1"/>'
                     '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>')
BRANCH = arm_urdf(extra='<link name="side"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
                  'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="jside" type="revolute">'
                  '<parent link="link1"/><child link="side"/><axis xyz="1 0 0"/>'
                  '<limit lower="-1" upper="1" effort="5" velocity="1"/></joint>')

CASES = [  # (urdf text, frame, extra [simulation] / [arm] lines, words of the one line)
    (arm_urdf(izz3=-0.013), "tool0", "", "", ["link3", "not positive definite"]),
    (arm_urdf(izz3=0.05), "tool0", "", "", ["link3", "triangle inequality"]),
    (arm_urdf(mass2=-1.0), "tool0", "", "", ["link2", "mass"]),
    (arm_urdf(mass2="nan"), "tool0", "", "", ["link2", "mass"]),
    (TWO_ROOTS, "tool0", "", "", ["2 root links", "not a serial chain"]),
    (BRANCH, "tool0", "", "", ["not a serial chain"]),
    (arm_urdf(), "flange0", "", "", ["payload_frame 'flange0'"]),
    (arm_urdf(), "tool0", "", 'locked_joints = ["j9"]', ["locked joint 'j9'"]),
    (arm_urdf(), "tool0", "initial_angle = [0.0, 3.0, 0.0, 0.0]", "", ["initial_angle", "joint 2 (j2)",
                                                                          "outside its URDF limits"]),
]


@pytest.mark.parametrize("text,frame,sim,arm,words", CASES)
def test_bad_urdf_scenario_is_one_line_on_stderr_exit_2(tmp_path, text, frame, sim, arm, words):
    p = scenario(tmp_path, text, frame=frame, sim=sim, arm=arm)
    r = cli("run", str(p), "--out", str(tmp_path / "out"), "--no-figures", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and r.stderr.endswith("\n"), r.stderr
    assert lines[0].startswith("pidac: error: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not (tmp_path / "out").exists()


def test_two_roots_silenced_in_process(tmp_path, capfd):
    """urdfdom is not reached (the XML is checked first); and its messages are silenced at the fd
    level when it is: a URDF urdfdom rejects for another reason prints nothing either."""
    with pytest.raises(UrdfError, match="root links"):
        from_urdf(write(tmp_path, extra=TWO_ROOTS[TWO_ROOTS.index('<link name="loose"'):-len("</robot>\n")]))
    bad = tmp_path / "bad.urdf"
    bad.write_text(arm_urdf().replace('<child link="link2"/>', '<child link="nowhere"/>'))
    with pytest.raises(UrdfError):
        from_urdf(bad)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_initial_angle_default_follows_the_arm(tmp_path):
    sc = pidac.load_scenario(scenario(tmp_path, arm_urdf()))
    assert sc.arm.n == 4 and sc.simulation.initial_angle == (0.0,) * 4
    assert pidac.load_scenario("fig7-pidac-vertical").simulation.initial_angle == (0.0, 0.0)
    with pytest.raises(pidac.ScenarioError, match="one value per joint"):
        pidac.load_scenario(scenario(tmp_path, arm_urdf(), sim="initial_angle = [0.0, 0.0]"))


def test_the_shipped_serial_arms_pass_the_checks():
    from pidac.models.robots import robot
    for name in ("ur5", "panda", "paper"):
        assert robot(name).n in (2, 6, 7)


def test_a_lock_pinocchio_refuses_is_a_urdf_error():
    """SO-100 (example-robot-data) has a joint and a link both named 'gripper': Pinocchio's
    buildReducedModel refuses to lock it; that is one UrdfError line, not Pinocchio's exception."""
    from pidac.models.robots import robots_dir
    path = f"{robots_dir()}/so_arm_description/urdf/so100.urdf"
    with pytest.raises(UrdfError, match="cannot lock gripper") as e:
        from_urdf(path, locked_joints=("gripper",))
    assert "\n" not in str(e.value)
