<?xml version="1.0"?>
<!-- A planar four-bar written by hand following docs/closedchain.md: pivots A = (0, 0, 0) and
     D = (0.35, 0, 0) in the x-y plane, joint axes +z. Crank AB = 0.1 m (actuated), coupler BC = 0.35 m,
     rocker DC = 0.3 m; uniform bars (centre of mass mid-way, m L^2 / 12 about z). Assembled at zero with
     the crank at 60 degrees and C above the line BD: coupler 37.402239 deg, rocker
     94.198417 deg (computed from the loop beforehand). The revolute joint at C is cut. -->
<robot name="fourbar_handwritten">
  <link name="ground"/>
  <link name="crank">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="3.3333333333333337e-06" ixy="0" ixz="0" iyy="0.00033333333333333343" iyz="0" izz="0.00033333333333333343"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.012 0.012"/></geometry>
    </visual>
  </link>
  <link name="coupler">
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="6.6666666666666675e-06" ixy="0" ixz="0" iyy="0.008166666666666666" iyz="0" izz="0.008166666666666666"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <geometry><box size="0.35 0.012 0.012"/></geometry>
    </visual>
  </link>
  <link name="rocker">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="5e-06" ixy="0" ixz="0" iyy="0.0045" iyz="0" izz="0.0045"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.012 0.012"/></geometry>
    </visual>
  </link>
  <joint name="crank_joint" type="revolute">
    <parent link="ground"/>
    <child link="crank"/>
    <origin xyz="0 0 0" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="100" velocity="100"/>
  </joint>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank"/>
    <child link="coupler"/>
    <origin xyz="0.1 0 0" rpy="0 0 -0.39440533052391624"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="100" velocity="100"/>
  </joint>
  <joint name="rocker_joint" type="revolute">
    <parent link="ground"/>
    <child link="rocker"/>
    <origin xyz="0.35 0 0" rpy="0 0 1.644072520071723"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="100" velocity="100"/>
  </joint>
  <loop_joint name="C" type="spherical">
    <link1 link="coupler" xyz="0.35 0 0" rpy="0 0 0"/>
    <link2 link="rocker" xyz="0.3 0 0" rpy="0 0 0"/>
  </loop_joint>
  <transmission name="crank_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="crank_joint"/>
  </transmission>
</robot>
