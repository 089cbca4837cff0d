<?xml version="1.0"?>
<!-- A test fixture of flebot (issue 25): a 2-joint arm with a branch off link `a` of three links on
     a fixed, a prismatic and a revolute joint (the last two locked by the test), and a branch off the
     root. benches/peer/urdf/LICENSES.md. -->
<robot name="branchy">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <link name="a">
    <inertial>
      <origin xyz="0.1 0.02 -0.03" rpy="0.2 0.1 -0.3"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <link name="b">
    <inertial>
      <origin xyz="0.2 -0.01 0.0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <link name="tip"/>
  <link name="c">
    <inertial>
      <origin xyz="0.03 0.05 0.01" rpy="-0.4 0.3 0.2"/>
      <mass value="0.4"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <link name="d">
    <inertial>
      <origin xyz="0.0 0.02 0.04" rpy="0.1 0.0 0.5"/>
      <mass value="0.25"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <link name="e">
    <inertial>
      <origin xyz="0.01 -0.02 0.03" rpy="0 0.2 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <link name="plinth">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.025"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="a"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="a"/>
    <child link="b"/>
    <origin xyz="0.3 0 0.05" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="tipj" type="fixed">
    <parent link="b"/>
    <child link="tip"/>
    <origin xyz="0.25 0.01 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="fa" type="fixed">
    <parent link="a"/>
    <child link="c"/>
    <origin xyz="0.1 0.1 0" rpy="0.5 -0.2 0.3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="fb" type="prismatic">
    <parent link="c"/>
    <child link="d"/>
    <origin xyz="0.05 0 0.02" rpy="0 0.4 0"/>
    <axis xyz="0 1 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="fc" type="revolute">
    <parent link="d"/>
    <child link="e"/>
    <origin xyz="0.02 0.03 0" rpy="0.1 0 0"/>
    <axis xyz="1 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="mount" type="fixed">
    <parent link="base"/>
    <child link="plinth"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
</robot>
