<?xml version="1.0"?>
<!-- A 3-joint test arm whose link2 breaks the triangle inequality (rotated inertial frame, off-diagonal terms) and whose link3 inertia has a negative principal moment -->
<robot name="bad_inertia_3dof">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="80" velocity="3"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="80" velocity="3"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- principal moments about 0.0026, 0.0034, 0.0072: 0.0072 > 0.0026 + 0.0034 -->
      <origin xyz="0.15 0 0" rpy="0.3 -0.2 0.5"/>
      <mass value="1.2"/>
      <inertia ixx="0.0068" ixy="0.0012" ixz="0.0004" iyy="0.0034" iyz="-0.0003" izz="0.0030"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="3"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0020" ixy="0" ixz="0" iyy="0.0030" iyz="0" izz="-0.0001"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
