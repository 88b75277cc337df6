<?xml version="1.0"?>
<!-- scara_smc: the direct-drive SCARA arm of the experiment; lengths, masses and
     inertias from the parameters (see scara_smc/core/description.py) -->
<robot name="scara_smc">
  <link name="base_link"/>
  <link name="link_1">
    <inertial>
      <origin xyz="0.1795 0 0"/>
      <mass value="60.1312"/>
      <inertia ixx="0.00645815" ixy="0" ixz="0" iyy="0.645815" iyz="0" izz="0.645815"/>
    </inertial>
    <visual>
      <origin xyz="0.1795 0 0"/>
      <geometry><box size="0.359 0.04 0.03"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.12 0 0"/>
      <mass value="3.78366"/>
      <inertia ixx="0.000623153" ixy="0" ixz="0" iyy="0.0623153" iyz="0" izz="0.0623153"/>
    </inertial>
    <visual>
      <origin xyz="0.12 0 0.04"/>
      <geometry><box size="0.24 0.04 0.03"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
    </visual>
  </link>
  <link name="tool"/>
  <joint name="base_joint" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141593" upper="3.141593" effort="245" velocity="100"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.359 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141593" upper="3.141593" effort="39.2" velocity="100"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link_2"/>
    <child link="tool"/>
    <origin xyz="0.24 0 0"/>
  </joint>
</robot>
