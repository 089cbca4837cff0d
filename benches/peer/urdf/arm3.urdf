<?xml version="1.0"?>
<!--
  arm3: a 3-joint spatial arm (issue 16: "a 3-joint spatial arm imported from a URDF with one
  link made flexible"). The link to make flexible is "a2", the upper arm: 0.45 m long between
  j2 and j3 along its x axis, slender (0.05 m x 0.05 m section, 1.8 kg; its inertia about the
  long axis is 40 times smaller than about the other two), so a cantilever beam along a2's
  x axis with bending in its y and z planes is the natural annotation, e.g.
  the importer option flexible a2=.... Here it is rigid; the Pinocchio peer compares it with e = 0.
  The forearm a3 (0.30 m) is shorter and the shoulder a1 is stocky.
  Joint origins are offset along all three axes with non-trivial rpy (R = Rz(y) Ry(p) Rx(r)),
  tensors are full (off-diagonals nonzero), and a2 has an inertial origin rpy.
  Three joints, three tip coordinates (the tool position): the Cartesian law applies.
-->
<robot name="arm3">
  <link name="base_link"/>

  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="a1"/>
    <origin xyz="0.01 -0.015 0.10" rpy="0 0 0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="100" velocity="2.0"/>
  </joint>
  <link name="a1">
    <inertial>
      <origin xyz="0.008 0.012 0.07" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0071005" ixy="-0.0002781" ixz="-0.0009221" iyy="0.0071721" iyz="-0.0008110" izz="0.0047274"/>
    </inertial>
  </link>

  <joint name="j2" type="revolute">
    <parent link="a1"/>
    <child link="a2"/>
    <origin xyz="0.02 0.03 0.12" rpy="0.4 0.1 0.3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="2.0"/>
  </joint>
  <!-- a2: the slender upper arm, the one to make flexible (beam along its x axis, 0.45 m). -->
  <link name="a2">
    <inertial>
      <origin xyz="0.225 0.004 -0.003" rpy="0.1 -0.15 0.05"/>
      <mass value="1.8"/>
      <inertia ixx="0.0008089" ixy="0.0012149" ixz="0.0005354" iyy="0.0307007" iyz="-0.0000217" izz="0.0307404"/>
    </inertial>
  </link>

  <joint name="j3" type="revolute">
    <parent link="a2"/>
    <child link="a3"/>
    <origin xyz="0.45 0.012 -0.02" rpy="0 -0.2 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="3.0"/>
  </joint>
  <link name="a3">
    <inertial>
      <origin xyz="0.15 -0.006 0.008" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0004318" ixy="-0.0001113" ixz="0.0010107" iyy="0.0068754" iyz="0.0000039" izz="0.0067365"/>
    </inertial>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="a3"/>
    <child link="tool"/>
    <origin xyz="0.30 0.0 0.01" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
