<?xml version="1.0"?>
<!-- Written by sim_stage.arm.description from the UR5e's published figures; do not edit (a test regenerates it). -->
<robot name="sim_arm">
  <mujoco><compiler fusestatic="false" discardvisual="true" balanceinertia="true"/></mujoco>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.006825" ixy="0" ixz="0" iyy="0.006825" iyz="0" izz="0.01125"/>
    </inertial>
    <visual name="base"><origin xyz="0 0 0.03" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.075" length="0.06"/></geometry></visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.0019300000000000016 0.13689" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.011661058854166668" ixy="0" ixz="0" iyy="0.011661058854166668" iyz="0" izz="0.0067698"/>
    </inertial>
    <visual name="shoulder_link"><origin xyz="0 0 0.08125" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.06" length="0.1625"/></geometry></visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.1625" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.011748564" ixy="0" ixz="0" iyy="0.1271639695" iyz="0" izz="0.1271639695"/>
    </inertial>
    <visual name="upper_arm_link"><origin xyz="-0.2125 0 0" rpy="0 -1.5707963267948966 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry></visual>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.0022768000000000003" ixy="0" ixz="0" iyy="0.037619575886666666" iyz="0" izz="0.037619575886666666"/>
    </inertial>
    <visual name="forearm_link"><origin xyz="-0.1961 0 0" rpy="0 -1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.3922"/></geometry></visual>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 0.1315" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.002448177441666667" ixy="0" ixz="0" iyy="0.002448177441666667" iyz="0" izz="0.0008391250000000001"/>
    </inertial>
    <visual name="wrist_1_link"><origin xyz="0 0 0.06665" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.035" length="0.1333"/></geometry></visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 0.0979" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.0014749680833333334" ixy="0" ixz="0" iyy="0.0014749680833333334" iyz="0" izz="0.0007962500000000002"/>
    </inertial>
    <visual name="wrist_2_link"><origin xyz="0 0 0.04985" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.035" length="0.0997"/></geometry></visual>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.098441" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00039517819999999995" ixy="0" ixz="0" iyy="0.00039517819999999995" iyz="0" izz="0.00018688"/>
    </inertial>
    <visual name="wrist_3_link"><origin xyz="0 0 0.0498" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.032" length="0.0996"/></geometry></visual>
  </link>
  <joint name="tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00017166666666666673" ixy="0" ixz="0" iyy="0.00017166666666666673" iyz="0" izz="1e-05"/>
    </inertial>
    <visual name="tool"><origin xyz="0 0 0.05" rpy="0 0 -1.5707963267948966"/><geometry><cylinder radius="0.01" length="0.1"/></geometry></visual>
    <collision name="tool_tip_ball"><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="tool_tip_fixed_joint" type="fixed">
    <parent link="tool0"/>
    <child link="tool_tip"/>
    <origin xyz="0 0 0.112" rpy="0 0 0"/>
  </joint>
  <link name="tool_tip"/>
</robot>
