<?xml version="1.0"?>
<!--
  arm6: a 6-joint spatial rigid arm, the fixture of issue 16's "6-joint spatial rigid arm with
  full inertia tensors" peer check against Pinocchio (benches/peer/pinocchio_peer.py).
  Not a real product: plausible dimensions (links 0.1-0.45 m, 0.6-4.1 kg). It is written to
  exercise every piece of an importer:
    - joint origins offset along x, y and z with non-trivial rpy (fixed axes: R = Rz(y) Ry(p) Rx(r));
    - revolute axes along +z, +y, +x, -z and two oblique ones, two of them NOT unit length
      (j3 "0 3 4", j5 "1 -2 2"): URDF axes must be normalised (Pinocchio does);
    - full 3x3 inertia tensors (positive definite, off-diagonals nonzero, triangle inequality),
      centre-of-mass offsets along all axes and, on l2, l4 and l6, an inertial origin rpy that
      rotates the tensor into the link frame (I_link = R I R^T);
    - a tip link "tool" attached by a fixed joint with its own offset and rpy.
  The base_link inertial is attached to the world (fixed base) and does not enter M, h, g.
-->
<robot name="arm6">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.06" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0141850" ixy="0.0000105" ixz="0.0015666" iyy="0.0133335" iyz="0.0000194" izz="0.0162149"/>
    </inertial>
  </link>

  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="l1"/>
    <origin xyz="0.03 -0.02 0.14" rpy="0 0 0.25"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="150" velocity="2.0"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.012 0.021 0.075" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.0116416" ixy="0.0007524" ixz="0.0017564" iyy="0.0113332" iyz="-0.0007404" izz="0.0073185"/>
    </inertial>
  </link>

  <joint name="j2" type="revolute">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0.06 0.09 0.11" rpy="1.2 0.15 -0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="2.2" effort="150" velocity="2.0"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.19 -0.018 0.025" rpy="0.3 -0.25 0.5"/>
      <mass value="4.1"/>
      <inertia ixx="0.0203205" ixy="-0.0161868" ixz="0.0187265" iyy="0.0574135" iyz="0.0066760" izz="0.0551743"/>
    </inertial>
  </link>

  <joint name="j3" type="revolute">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.38 -0.04 0.05" rpy="-0.3 0.2 0.4"/>
    <axis xyz="0 3 4"/>
    <limit lower="-2.6" upper="2.6" effort="80" velocity="2.5"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.16 0.011 -0.027" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0047006" ixy="0.0050905" ixz="-0.0046003" iyy="0.0219959" iyz="0.0012417" izz="0.0219486"/>
    </inertial>
  </link>

  <joint name="j4" type="revolute">
    <parent link="l3"/>
    <child link="l4"/>
    <origin xyz="0.29 0.03 -0.06" rpy="0.5 -0.4 0.1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" effort="30" velocity="3.0"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.015 -0.022 0.064" rpy="-0.7 0.2 0.35"/>
      <mass value="1.4"/>
      <inertia ixx="0.0035490" ixy="0.0000442" ixz="0.0001375" iyy="0.0035308" iyz="-0.0006679" izz="0.0015302"/>
    </inertial>
  </link>

  <joint name="j5" type="revolute">
    <parent link="l4"/>
    <child link="l5"/>
    <origin xyz="0.02 -0.05 0.13" rpy="-1.1 0.3 0.7"/>
    <axis xyz="1 -2 2"/>
    <limit lower="-2.5" upper="2.5" effort="30" velocity="3.0"/>
  </joint>
  <link name="l5">
    <inertial>
      <origin xyz="0.008 0.045 -0.013" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.0016857" ixy="0.0002559" ixz="0.0000143" iyy="0.0009842" iyz="-0.0000439" izz="0.0017667"/>
    </inertial>
  </link>

  <joint name="j6" type="revolute">
    <parent link="l5"/>
    <child link="l6"/>
    <origin xyz="0.04 0.1 -0.03" rpy="0.9 -0.6 1.3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.1" upper="3.1" effort="10" velocity="4.0"/>
  </joint>
  <link name="l6">
    <inertial>
      <origin xyz="-0.006 0.009 0.021" rpy="0.45 0.6 -0.3"/>
      <mass value="0.6"/>
      <inertia ixx="0.0003170" ixy="-0.0000083" ixz="0.0000212" iyy="0.0003107" iyz="-0.0000146" izz="0.0003423"/>
    </inertial>
  </link>

  <!-- The tip: the tool centre point, a massless link on a fixed joint. -->
  <joint name="tool_joint" type="fixed">
    <parent link="l6"/>
    <child link="tool"/>
    <origin xyz="0.02 -0.015 0.09" rpy="0.2 0.3 -0.1"/>
  </joint>
  <link name="tool"/>
</robot>
