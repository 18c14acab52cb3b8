<?xml version="1.0"?>
<!-- A branching test arm: a torso joint, then two 2-joint branches declared left first in the file while the right branch's names sort first, so engines may order the joints differently. -->
<robot name="branching">
  <link name="base"/>
  <link name="torso">
    <inertial><origin xyz="0 0 0.2"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <link name="r1">
    <inertial><origin xyz="0.1 -0.05 0"/><mass value="0.8"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <link name="r2">
    <inertial><origin xyz="0.1 0 0.02"/><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <link name="l1">
    <inertial><origin xyz="0.1 0.05 0"/><mass value="0.7"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.12 0 -0.01"/><mass value="0.4"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>
  <joint name="zz_torso" type="revolute">
    <parent link="base"/><child link="torso"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="y_left_shoulder" type="revolute">
    <parent link="torso"/><child link="l1"/><origin xyz="0 0.2 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="a_left_elbow" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="b_right_shoulder" type="revolute">
    <parent link="torso"/><child link="r1"/><origin xyz="0 -0.2 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="c_right_elbow" type="revolute">
    <parent link="r1"/><child link="r2"/><origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
</robot>
