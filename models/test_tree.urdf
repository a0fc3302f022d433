<?xml version="1.0"?>
<!-- A synthetic branching tree exercising every supported feature: a prismatic joint,
     axes that are not unit and not aligned with a frame axis, negative axes, continuous
     joints, fixed joints in the middle of a chain (merged), rotated origins and inertials,
     and a mimic joint. Not a real robot; numbers are arbitrary but physical. -->
<robot name="test_tree">
  <link name="root">
    <inertial><mass value="2.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="a1">
    <inertial>
      <origin xyz="0.05 0.02 0.1" rpy="0.3 -0.2 0.5"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/>
    </inertial>
  </link>
  <link name="a2">
    <inertial>
      <origin xyz="0.0 -0.03 0.15" rpy="-0.4 0.1 0.9"/>
      <mass value="1.1"/>
      <inertia ixx="0.015" ixy="0" ixz="0.001" iyy="0.012" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="a2_cover">
    <inertial>
      <origin xyz="0.02 0.0 0.05"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="a3">
    <inertial>
      <origin xyz="0.1 0.0 0.0" rpy="0 0.7 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.009" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <link name="a3_tool"/>
  <link name="b1">
    <inertial>
      <origin xyz="0.0 0.1 0.0"/>
      <mass value="0.9"/>
      <inertia ixx="0.006" ixy="0.0005" ixz="0" iyy="0.004" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <link name="b2">
    <inertial>
      <origin xyz="0.03 0.03 0.03" rpy="1.0 0.2 -0.3"/>
      <mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="b3">
    <inertial>
      <origin xyz="0.0 0.0 0.02"/>
      <mass value="0.2"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="ja1" type="revolute">
    <parent link="root"/><child link="a1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0.3"/>
    <axis xyz="0 0 2"/>
    <limit lower="-3" upper="3" effort="50" velocity="3"/>
    <dynamics damping="0.5" friction="0.2"/>
  </joint>
  <joint name="ja2" type="revolute">
    <parent link="a1"/><child link="a2"/>
    <origin xyz="0.1 0.05 0.2" rpy="0.2 0.4 -0.1"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-2" upper="2" effort="40" velocity="3"/>
  </joint>
  <joint name="ja2_cover_joint" type="fixed">
    <parent link="a2"/><child link="a2_cover"/>
    <origin xyz="0.0 0.05 0.1" rpy="0.5 0 0"/>
  </joint>
  <joint name="ja3" type="prismatic">
    <parent link="a2_cover"/><child link="a3"/>
    <origin xyz="0 0 0.1" rpy="0 -0.3 0.2"/>
    <axis xyz="1 1 0"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <joint name="ja3_tool_joint" type="fixed">
    <parent link="a3"/><child link="a3_tool"/>
    <origin xyz="0.2 0 0.05" rpy="0 1.57 0"/>
  </joint>
  <joint name="jb1" type="continuous">
    <parent link="a1"/><child link="b1"/>
    <origin xyz="-0.1 0 0.15" rpy="1.2 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>
  <joint name="jb2" type="revolute">
    <parent link="b1"/><child link="b2"/>
    <origin xyz="0 0.2 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="4"/>
  </joint>
  <joint name="jb3" type="revolute">
    <parent link="b1"/><child link="b3"/>
    <origin xyz="0.05 0.1 0" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="4"/>
    <mimic joint="jb2" multiplier="-1" offset="0.1"/>
  </joint>
</robot>
