"""Bad input to from_urdf / robot(): one-line UrdfError (a ValueError) naming the problem."""
from __future__ import annotations

import importlib.metadata

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from pidac.models import robots  # noqa: E402
from pidac.models.robots import PAPER_ARM_URDF, RobotDataMissing, robot  # noqa: E402
from pidac.models.urdf import UrdfError, from_urdf  # noqa: E402

LINK = '<link name="{n}"><inertial><mass value="{m}"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><axis xyz="0 0 1"/>'
         '<limit effort="1" velocity="1" lower="-1" upper="1"/>{extra}</joint>')


def urdf(tmp_path, body: str, name="x.urdf"):
    path = tmp_path / name
    path.write_text(f'<robot name="r">{body}</robot>')
    return path


def one_line(exc_info, *words):
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    assert isinstance(exc_info.value, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(UrdfError) as e:
        from_urdf(tmp_path / "nope.urdf")
    one_line(e, "not found", "nope.urdf")


def test_malformed_xml(tmp_path):
    p = tmp_path / "bad.urdf"
    p.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "malformed URDF", "bad.urdf")


def test_not_a_robot(tmp_path):
    p = tmp_path / "m.xml"
    p.write_text('<mujoco/>')
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "<mujoco>")


def test_urdf_that_urdfdom_rejects(tmp_path):
    p = urdf(tmp_path, LINK.format(n="a", m=1) + JOINT.format(n="j", t="revolute", p="a", c="missing", extra=""))
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "malformed URDF")


def test_no_actuated_joint(tmp_path):
    p = urdf(tmp_path, LINK.format(n="a", m=1))
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "no actuated joint")
    with pytest.raises(UrdfError) as e:      # every joint locked
        from_urdf(PAPER_ARM_URDF, locked_joints=("joint1", "joint2"))
    one_line(e, "no actuated joint")


def test_negative_mass(tmp_path):
    p = urdf(tmp_path, LINK.format(n="a", m=1) + JOINT.format(n="j", t="revolute", p="a", c="b", extra="")
             + LINK.format(n="b", m=-0.5))
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "'b'", "mass")


def test_unknown_payload_frame_and_locked_joint():
    with pytest.raises(UrdfError) as e:
        from_urdf(PAPER_ARM_URDF, payload_frame="flange")
    one_line(e, "payload_frame 'flange'")
    with pytest.raises(UrdfError) as e:
        from_urdf(PAPER_ARM_URDF, locked_joints=("elbow",))
    one_line(e, "locked joint 'elbow'")
    with pytest.raises(UrdfError) as e:
        from_urdf(PAPER_ARM_URDF, payload_frame="base")
    one_line(e, "not moved by any joint")


@pytest.mark.parametrize("kw,words", [
    ({"payload_frame": "payload", "payload_mass": -1.0}, ["payload_mass"]),
    ({"payload_mass": 1.0}, ["without payload_frame"]),
    ({"payload_frame": "payload", "payload_inertia": (1.0, 1.0, 3.0)}, ["payload_inertia"]),
    ({"gravity": (0, 0)}, ["gravity"]),
    ({"armature": (0.1, -0.1)}, ["armature"]),
    ({"locked_joints": {"joint2": float("nan")}}, ["joint2", "finite"]),
])
def test_bad_options(kw, words):
    with pytest.raises(UrdfError) as e:
        from_urdf(PAPER_ARM_URDF, **kw)
    one_line(e, *words)


def test_with_payload_checks_its_mass():
    with pytest.raises(UrdfError) as e:
        robot("paper").with_payload(float("inf"))
    one_line(e, "payload mass")
    with pytest.raises(UrdfError) as e:
        from_urdf(PAPER_ARM_URDF).with_payload(1.0)
    one_line(e, "no payload_frame")


def test_mimic_joint_must_be_locked():
    with pytest.raises(UrdfError) as e:
        from_urdf(robots.robot_urdf("panda"), locked_joints=("panda_finger_joint1",))
    one_line(e, "panda_finger_joint2", "mimic")


def test_floating_joint_rejected(tmp_path):
    p = urdf(tmp_path, LINK.format(n="a", m=1)
             + '<joint name="free" type="floating"><parent link="a"/><child link="b"/></joint>'
             + LINK.format(n="b", m=1))
    with pytest.raises(UrdfError) as e:
        from_urdf(p)
    one_line(e, "'free'", "1-DoF")


def test_unknown_robot_and_missing_package(monkeypatch):
    with pytest.raises(UrdfError) as e:
        robot("kuka")
    one_line(e, "unknown robot 'kuka'")

    def absent(name):
        raise importlib.metadata.PackageNotFoundError(name)

    robots.robots_dir.cache_clear()
    monkeypatch.setattr(importlib.metadata, "distribution", absent)
    try:
        with pytest.raises(RobotDataMissing) as e:
            robot("ur5")
        one_line(e, "example-robot-data is not installed", "pip install")
        assert robot("paper").n == 2            # the paper arm ships with pidac
    finally:
        monkeypatch.undo()
        robots.robots_dir.cache_clear()


def test_bad_arguments_to_methods(ur5):
    with pytest.raises(ValueError, match=r"q must have shape \(6,\)"):
        ur5.inertia(np.zeros(5))
    with pytest.raises(ValueError, match="base parameters"):
        ur5.bias(np.zeros(6), np.zeros(6), np.zeros(3))
