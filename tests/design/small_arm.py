"""A small 4-joint arm that no built-in uses, written as URDF text (with <dynamics> friction and
damping, effort, velocity and position limits), and variants of it with one thing broken."""
from __future__ import annotations

# (name, mass [kg], (ixx, iyy, izz) [kg m²], centre of mass z [m], joint axis, link length [m])
LINKS = [("link1", 3.0, (0.02, 0.02, 0.01), 0.10, "0 0 1", 0.20),
         ("link2", 2.0, (0.03, 0.03, 0.004), 0.15, "0 1 0", 0.30),
         ("link3", 1.5, (0.015, 0.015, 0.002), 0.12, "0 1 0", 0.25),
         ("link4", 0.5, (0.001, 0.001, 0.0008), 0.04, "0 0 1", 0.08)]


def link(name, mass, inertia, z):
    ixx, iyy, izz = inertia
    return (f'<link name="{name}"><inertial><origin xyz="0 0 {z}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def arm_urdf(*, izz3=None, mass2=None, damping=1.0, friction=1.0, extra="", root="base") -> str:
    """The arm's URDF text; ``izz3`` / ``mass2`` replace link3's izz / link2's mass (broken
    variants), ``extra`` is appended inside <robot>."""
    parts = [f'<link name="{root}"/>']
    parent, length = root, 0.05
    for i, (name, m, inertia, z, axis, ln) in enumerate(LINKS):
        if name == "link3" and izz3 is not None:
            inertia = (inertia[0], inertia[1], izz3)
        if name == "link2" and mass2 is not None:
            m = mass2
        parts.append(link(name, m, inertia, z))
        parts.append(f'<joint name="j{i + 1}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
                     f'<origin xyz="0 0 {length}"/><axis xyz="{axis}"/>'
                     f'<limit lower="-2.8" upper="2.8" effort="{[60, 60, 30, 10][i]}" velocity="2.5"/>'
                     f'<dynamics damping="{damping}" friction="{friction}"/></joint>')
        parent, length = name, ln
    parts.append('<link name="tool0"/>')
    parts.append(f'<joint name="flange" type="fixed"><parent link="{parent}"/><child link="tool0"/>'
                 f'<origin xyz="0 0 {length}"/></joint>')
    return '<?xml version="1.0"?>\n<robot name="arm4">' + "".join(parts) + extra + "</robot>\n"


def write(tmp_path, name="arm4.urdf", **kw):
    p = tmp_path / name
    p.write_text(arm_urdf(**kw))
    return p
