<?xml version="1.0"?>
<!-- ABB IRB 2400 (10 kg) for weldcell, written from the published joint data (origins, axes,
     limits, speeds; see ARCHITECTURE.md). Joint 3 uses the serial (ROS-Industrial) convention,
     not ABB's coupled one (j3_abb = j3 + j2). Collision geometry: one capsule per link, sized
     to enclose the real arm's housings. -->
<robot name="abb_irb2400">
  <link name="base_link">
    <collision>
      <origin xyz="0.0000 0.0000 0.1800" rpy="0.000000 0.000000 0.000000"/>
      <geometry><capsule radius="0.22" length="0.1600"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <collision>
      <origin xyz="0.0500 0.0000 0.4825" rpy="0.000000 0.360837 0.000000"/>
      <geometry><capsule radius="0.17" length="0.2832"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <collision>
      <origin xyz="0.0000 0.0000 0.3525" rpy="0.000000 0.000000 0.000000"/>
      <geometry><capsule radius="0.12" length="0.7050"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <collision>
      <origin xyz="0.0500 0.0000 0.1350" rpy="0.000000 1.570796 0.000000"/>
      <geometry><capsule radius="0.13" length="0.4000"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <collision>
      <origin xyz="0.3500 0.0000 0.0000" rpy="0.000000 1.570796 0.000000"/>
      <geometry><capsule radius="0.09" length="0.5000"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <collision>
      <origin xyz="0.0050 0.0000 0.0000" rpy="0.000000 1.570796 0.000000"/>
      <geometry><capsule radius="0.075" length="0.1100"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <collision>
      <origin xyz="0.0425 0.0000 0.0000" rpy="0.000000 1.570796 0.000000"/>
      <geometry><capsule radius="0.045" length="0.0850"/></geometry>
    </collision>
  </link>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141593" upper="3.141593" effort="0" velocity="2.617994"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.1 0 0.615" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329" upper="1.919862" effort="0" velocity="2.617994"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.705" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047198" upper="1.134464" effort="0" velocity="2.617994"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0.135" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.490659" upper="3.490659" effort="0" velocity="6.283185"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0.755 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" effort="0" velocity="6.283185"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.981317" upper="6.981317" effort="0" velocity="7.853982"/>
  </joint>
  <joint name="joint_6-tool0" type="fixed">
    <origin xyz="0.085 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="link_6"/>
    <child link="tool0"/>
  </joint>
</robot>
