<?xml version="1.0"?>
<!--
  planar2: the planar two-link arm of models/planar2.toml as a URDF, rigid (the deflection w
  locked at 0). The spec's plane (its x, y) is the URDF's x-z plane, so gravity is the URDF
  default -9.81 m/s^2 along z and the spec's gravity ['0', '-g'] is the second plane axis:
    spec x = URDF x,  spec y = URDF z,  joint axes -y (a positive angle turns x towards z),
    theta1 = q1, theta2 = q2 (zero: both links along +x, as the spec's cos/sin).
  L1 = 0.40 m, L2 = 0.60 m. The spec's bodies are point masses: motor2 (m2 = 2.0 kg) at the
  elbow is l1's inertial at x = L1; the payload (mp = 0.5 kg) at the tip is l2's inertial at
  x = L2; both tensors are zero. Links themselves are massless in the spec.
  The spec's rotor inertias J1 = 0.20, J2 = 0.05 kg m^2 act on the joint angles directly
  (M += diag(J1, J2)); URDF has no field for that, so the peer adds them as Pinocchio's
  model.armature (option armature 0.2,0.05 of the peer), which pin.crba adds to M's diagonal.
-->
<robot name="planar2">
  <link name="base_link"/>

  <joint name="q1" type="revolute">
    <parent link="base_link"/>
    <child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="1000" velocity="10"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.40 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="q2" type="revolute">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="400" velocity="10"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.60 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="l2"/>
    <child link="tip"/>
    <origin xyz="0.60 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
