<?xml version="1.0"?>
<!-- Test fixture (arbitrary values, not a real robot): base -> j1 (revolute) -> link1 -> j2
     (prismatic) -> link2 -> j3 (continuous) -> link3 -> flange_joint (fixed) -> flange, with a
     side branch link1 -> sensor_joint (fixed) -> sensor. BROKEN ON PURPOSE: malformed XML, <link name="link3"> is never closed. -->
<robot name="serial3">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="link3">
  <link name="flange"/>
  <link name="sensor">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.3" effort="10" velocity="1"/>
  </joint>
  <joint name="j3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link3"/>
    <child link="flange"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="sensor_joint" type="fixed">
    <parent link="link1"/>
    <child link="sensor"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>
</robot>
