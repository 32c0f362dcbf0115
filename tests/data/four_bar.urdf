<?xml version="1.0"?>
<!-- A planar four-bar written by hand (tests/test_mjcf.py): ground pivots A = (0, 0, 0) and
     D = (0.8, 0, 0), crank AB 0.3 m, coupler BC 0.9 m, rocker DC 0.6 m, all axes +y, gravity -z.
     At zero joint angles the crank lies along +x and the loop is closed at C = (1.0, 0, sqrt(0.32)).
     The cut revolute at C is declared as a spherical <loop_joint> (a planar loop: one of its three
     rows is redundant); the crank is actuated. -->
<robot name="four_bar">
  <link name="ground"/>
  <joint name="crank_joint" type="revolute">
    <parent link="ground"/><child link="crank"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="100"/>
  </joint>
  <link name="crank">
    <inertial><origin xyz="0.15 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.0075"/></inertial>
  </link>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank"/><child link="coupler"/>
    <origin xyz="0.3 0 0" rpy="0 -0.6796738189082439 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="100"/>
  </joint>
  <link name="coupler">
    <inertial><origin xyz="0.45 0 0" rpy="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.135" iyz="0" izz="0.135"/></inertial>
  </link>
  <joint name="coupler_tip_fix" type="fixed">
    <parent link="coupler"/><child link="coupler_tip"/><origin xyz="0.9 0 0" rpy="0 0 0"/>
  </joint>
  <link name="coupler_tip"/>
  <joint name="rocker_joint" type="revolute">
    <parent link="ground"/><child link="rocker"/>
    <origin xyz="0.8 0 0" rpy="0 0.339836909454122 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="100"/>
  </joint>
  <link name="rocker">
    <inertial><origin xyz="0 0 0.3" rpy="0 0 0"/><mass value="1.5"/>
      <inertia ixx="0.045" ixy="0" ixz="0" iyy="0.045" iyz="0" izz="0.0001"/></inertial>
  </link>
  <joint name="rocker_tip_fix" type="fixed">
    <parent link="rocker"/><child link="rocker_tip"/><origin xyz="0 0 0.6" rpy="0 0 0"/>
  </joint>
  <link name="rocker_tip"/>
  <loop_joint name="cut_C" type="spherical">
    <link1 link="coupler_tip" xyz="0 0 0" rpy="0 0 0"/>
    <link2 link="rocker_tip" xyz="0 0 0" rpy="0 0 0"/>
  </loop_joint>
  <transmission name="crank_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="crank_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="crank_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
