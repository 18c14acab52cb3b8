<?xml version="1.0"?>
<!-- Su & Leung 1993, Sec. V: two-link planar arm in a vertical plane, point masses at the tips -->
<!--
  theta (joint1) is measured from the horizontal, positive upwards; phi (joint2) is relative to
  link 1. Both joints turn about -y so that a positive angle lifts the arm in the x-z plane
  (gravity is -z). r1 = 1 m, r2 = 0.8 m, m1 = m2 = 0.5 kg, zero rotational inertia.
  The arm hangs straight down at theta = -90 deg, phi = 0.
-->
<robot name="su_leung_2link">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="20"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="20"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
