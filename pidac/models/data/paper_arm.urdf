<?xml version="1.0"?>
<!-- The paper's 2-link arm (Table 1) as a URDF, for pidac.models.urdf.from_urdf.

     The arm moves in the vertical x-z plane: both hinges turn about -y, so with gravity
     (0, 0, -9.81) the joint torques are J8 cos(q1) + J9 cos(q1 + q2) and J9 cos(q1 + q2), with
     q1 measured from the horizontal (+x) and q2 relative to link 1 (paper Eq. 4-6, Fig. 3).
     Links lie along +x. link1: m1 = 0.112 kg at lg1 = 0.0625 m, I_G1 = 5.56e-4 kg m²;
     joint2_motor: the joint-2 mass m_j2 = 0.410 kg as a point mass at l1 = 0.14 m (fixed to
     link 1); link2: hinge at l1, m2 = 0.150 kg at lg2 = 0.075 m, I_G2 = 2.81e-4 kg m²;
     payload: a massless frame at the tip l2 = 0.150 m, the payload_frame (m_p is given to
     from_urdf as payload_mass, Table 1: 0.100 kg). Only the inertia about the hinge axis (I_yy)
     acts in planar motion; I_xx = I_zz = I_yy make each link a physically consistent body.
     Friction (Table 1): damping c_v = 1.22e-4 N m s/rad, Coulomb friction C_e = 1.20e-2 N m.
     The paper has no actuator or speed limit: effort and velocity are set far above anything
     the arm reaches (1000 N m, 1000 rad/s), positions to ±2π. -->
<robot name="pidac_paper_arm">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="1000"/>
    <dynamics damping="1.22e-4" friction="1.20e-2"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.0625 0 0" rpy="0 0 0"/>
      <mass value="0.112"/>
      <inertia ixx="5.56e-4" ixy="0" ixz="0" iyy="5.56e-4" iyz="0" izz="5.56e-4"/>
    </inertial>
  </link>
  <joint name="joint2_motor_mount" type="fixed">
    <parent link="link1"/>
    <child link="joint2_motor"/>
    <origin xyz="0.14 0 0" rpy="0 0 0"/>
  </joint>
  <link name="joint2_motor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.410"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.14 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="1000"/>
    <dynamics damping="1.22e-4" friction="1.20e-2"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.150"/>
      <inertia ixx="2.81e-4" ixy="0" ixz="0" iyy="2.81e-4" iyz="0" izz="2.81e-4"/>
    </inertial>
  </link>
  <joint name="payload_mount" type="fixed">
    <parent link="link2"/>
    <child link="payload"/>
    <origin xyz="0.150 0 0" rpy="0 0 0"/>
  </joint>
  <link name="payload"/>
</robot>
