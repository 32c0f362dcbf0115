<mujoco model="closures_handwritten">
  <!-- An MJCF file written by hand (tests/test_mjcf.py), with the cases Pinocchio 4.1's parser gets
       wrong and pus3sp's reader must get right (MuJoCo's semantics):
       * connect "coupler_pin": body semantics, body1 a jointless body (its anchor is in that body's
         frame), body2's point taken where it is at qpos0, with a hinge whose ref makes qpos0 != 0;
       * connect "arm_pin": site semantics, site2 on the root body, rotated by Euler angles;
       * weld "flap_hold": body semantics, body2 the world, relative pose taken at qpos0.
       Angles are in degrees (MuJoCo's default). -->
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="base">
      <site name="ground_pt" pos="0.2 0.3 -0.4" euler="10 20 30"/>
      <body name="crank">
        <joint name="crank_j" type="hinge" axis="0 1 0" ref="30"/>
        <inertial pos="0.15 0 0" mass="1" diaginertia="0.0001 0.0075 0.0075"/>
        <body name="coupler" pos="0.3 0 0" euler="0 -40 0">
          <joint name="coupler_j" type="hinge" axis="0 1 0"/>
          <inertial pos="0.45 0 0" mass="2" diaginertia="0.0002 0.135 0.135"/>
          <body name="coupler_tip" pos="0.9 0 0" euler="0 0 90"/>
        </body>
      </body>
      <body name="rocker" pos="0.8 0 0">
        <joint name="rocker_j" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.3" mass="1.5" diaginertia="0.045 0.045 0.0001"/>
      </body>
      <body name="arm" pos="0.2 0.3 0">
        <joint name="arm_ball" type="ball"/>
        <inertial pos="0 0 -0.2" mass="0.5" diaginertia="0.007 0.007 0.0001"/>
        <site name="arm_tip" pos="0 0 -0.4"/>
      </body>
      <body name="flap" pos="-0.3 0 0.1">
        <joint name="flap_j" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0.05 0" mass="0.2" diaginertia="0.0001 0.0001 0.0001"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_pin" body1="coupler_tip" body2="rocker" anchor="0 0.02 0"/>
    <connect name="arm_pin" site1="arm_tip" site2="ground_pt"/>
    <weld name="flap_hold" body1="flap" anchor="0.1 0 0"/>
  </equality>
  <actuator>
    <motor name="crank_motor" joint="crank_j"/>
  </actuator>
</mujoco>
