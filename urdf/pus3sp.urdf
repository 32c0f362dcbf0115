<?xml version="1.0"?>
<robot name="pus3sp">
  <material name="base"><color rgba="0.35 0.35 0.38 1.0"/></material>
  <material name="rail"><color rgba="0.55 0.55 0.6 1.0"/></material>
  <material name="slider"><color rgba="0.15 0.45 0.85 1.0"/></material>
  <material name="rod"><color rgba="0.85 0.55 0.1 1.0"/></material>
  <material name="joint"><color rgba="0.2 0.2 0.2 1.0"/></material>
  <material name="platform"><color rgba="0.2 0.7 0.35 0.9"/></material>
  <material name="middle"><color rgba="0.75 0.2 0.2 1.0"/></material>
  <link name="base">
    <visual name="base_disk"><origin xyz="0.0 0.0 -0.005" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.3" length="0.01"/></geometry><material name="base"/></visual>
    <visual name="rail1"><origin xyz="-0.22949673200287626 -0.13249999999999998 0.29625022686044095" rpy="0.0 0.0 0.0"/><geometry><box size="0.012 0.012 0.5925004537208819"/></geometry><material name="rail"/></visual>
    <visual name="rail2"><origin xyz="0.2294967320028762 -0.13250000000000006 0.29625022686044095" rpy="0.0 0.0 0.0"/><geometry><box size="0.012 0.012 0.5925004537208819"/></geometry><material name="rail"/></visual>
    <visual name="rail3"><origin xyz="1.3391021069896902e-16 0.265 0.29625022686044095" rpy="0.0 0.0 0.0"/><geometry><box size="0.012 0.012 0.5925004537208819"/></geometry><material name="rail"/></visual>
    <visual name="column"><origin xyz="0.0 0.0 0.275" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.012" length="0.55"/></geometry><material name="middle"/></visual>
  </link>
  <joint name="S_rx" type="revolute">
    <parent link="base"/><child link="mid_x"/>
    <origin xyz="0.0 0.0 0.55" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="mid_x">
  </link>
  <joint name="S_ry" type="revolute">
    <parent link="mid_x"/><child link="mid_y"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="mid_y">
  </link>
  <joint name="S_rz" type="revolute">
    <parent link="mid_y"/><child link="mid_sleeve"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="mid_sleeve">
    <visual name="S_ball"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.02"/></geometry><material name="middle"/></visual>
    <visual name="sleeve"><origin xyz="0.0 0.0 0.045" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.014" length="0.09"/></geometry><material name="middle"/></visual>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="mid_sleeve"/><child link="platform"/>
    <origin xyz="0.0 0.0 0.15" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.15" upper="0.15" effort="1000" velocity="100"/>
  </joint>
  <link name="platform">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.02"/></inertial>
    <visual name="platform_disk"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.2" length="0.008"/></geometry><material name="platform"/></visual>
    <visual name="plunger"><origin xyz="0.0 0.0 -0.0375" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.008" length="0.075"/></geometry><material name="middle"/></visual>
    <visual name="A1_ball"><origin xyz="-0.17320508075688776 -0.09999999999999999 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
    <visual name="A2_ball"><origin xyz="0.1732050807568877 -0.10000000000000005 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
    <visual name="A3_ball"><origin xyz="1.0106430996148606e-16 0.2 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="A1_fix" type="fixed">
    <parent link="platform"/><child link="platform_A1"/>
    <origin xyz="-0.17320508075688776 -0.09999999999999999 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="platform_A1">
  </link>
  <joint name="A2_fix" type="fixed">
    <parent link="platform"/><child link="platform_A2"/>
    <origin xyz="0.1732050807568877 -0.10000000000000005 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="platform_A2">
  </link>
  <joint name="A3_fix" type="fixed">
    <parent link="platform"/><child link="platform_A3"/>
    <origin xyz="1.0106430996148606e-16 0.2 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="platform_A3">
  </link>
  <joint name="P1" type="prismatic">
    <parent link="base"/><child link="slider1"/>
    <origin xyz="-0.21650635094610968 -0.12499999999999999 0.42450045372088185" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.42450045372088185" upper="0.7000000000000001" effort="1000" velocity="100"/>
  </joint>
  <link name="slider1">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual name="slider1_box"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 -2.6179938779914944"/><geometry><box size="0.04 0.04 0.03"/></geometry><material name="slider"/></visual>
  </link>
  <joint name="U1_a" type="revolute">
    <parent link="slider1"/><child link="cross1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.17953435137619883 -2.6179938779914944"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="cross1">
    <visual name="U1_ball"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="U1_b" type="revolute">
    <parent link="cross1"/><child link="rod1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="rod1">
    <visual name="rod1_cyl"><origin xyz="0.0 0.0 0.14" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.006" length="0.28"/></geometry><material name="rod"/></visual>
  </link>
  <joint name="rod1_tip_fix" type="fixed">
    <parent link="rod1"/><child link="rod1_tip"/>
    <origin xyz="0.0 0.0 0.28" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="rod1_tip">
  </link>
  <joint name="P2" type="prismatic">
    <parent link="base"/><child link="slider2"/>
    <origin xyz="0.21650635094610962 -0.12500000000000006 0.42450045372088185" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.42450045372088185" upper="0.7000000000000001" effort="1000" velocity="100"/>
  </joint>
  <link name="slider2">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual name="slider2_box"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 -0.5235987755982991"/><geometry><box size="0.04 0.04 0.03"/></geometry><material name="slider"/></visual>
  </link>
  <joint name="U2_a" type="revolute">
    <parent link="slider2"/><child link="cross2"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.17953435137619883 -0.5235987755982991"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="cross2">
    <visual name="U2_ball"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="U2_b" type="revolute">
    <parent link="cross2"/><child link="rod2"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="rod2">
    <visual name="rod2_cyl"><origin xyz="0.0 0.0 0.14" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.006" length="0.28"/></geometry><material name="rod"/></visual>
  </link>
  <joint name="rod2_tip_fix" type="fixed">
    <parent link="rod2"/><child link="rod2_tip"/>
    <origin xyz="0.0 0.0 0.28" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="rod2_tip">
  </link>
  <joint name="P3" type="prismatic">
    <parent link="base"/><child link="slider3"/>
    <origin xyz="1.2633038745185757e-16 0.25 0.42450045372088185" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.42450045372088185" upper="0.7000000000000001" effort="1000" velocity="100"/>
  </joint>
  <link name="slider3">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual name="slider3_box"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 1.5707963267948961"/><geometry><box size="0.04 0.04 0.03"/></geometry><material name="slider"/></visual>
  </link>
  <joint name="U3_a" type="revolute">
    <parent link="slider3"/><child link="cross3"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.17953435137619883 1.5707963267948961"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="cross3">
    <visual name="U3_ball"><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.012"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="U3_b" type="revolute">
    <parent link="cross3"/><child link="rod3"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="rod3">
    <visual name="rod3_cyl"><origin xyz="0.0 0.0 0.14" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.006" length="0.28"/></geometry><material name="rod"/></visual>
  </link>
  <joint name="rod3_tip_fix" type="fixed">
    <parent link="rod3"/><child link="rod3_tip"/>
    <origin xyz="0.0 0.0 0.28" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="rod3_tip">
  </link>
  <loop_joint name="S_A1" type="spherical">
    <link1 link="rod1_tip" xyz="0 0 0" rpy="0 0 0"/>
    <link2 link="platform_A1" xyz="0 0 0" rpy="0 0 0"/>
  </loop_joint>
  <loop_joint name="S_A2" type="spherical">
    <link1 link="rod2_tip" xyz="0 0 0" rpy="0 0 0"/>
    <link2 link="platform_A2" xyz="0 0 0" rpy="0 0 0"/>
  </loop_joint>
  <loop_joint name="S_A3" type="spherical">
    <link1 link="rod3_tip" xyz="0 0 0" rpy="0 0 0"/>
    <link2 link="platform_A3" xyz="0 0 0" rpy="0 0 0"/>
  </loop_joint>
  <transmission name="P1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="P1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="P1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="P2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="P2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="P2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="P3_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="P3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="P3_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
