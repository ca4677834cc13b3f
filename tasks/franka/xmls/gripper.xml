<!-- Door-Opening's two-finger gripper (tasks/franka/door.py attaches it to the Panda's hand
     with the name prefix "finger_"): slide joints opening along the hand's +-y, force-driven
     by motors; each finger's pad grips by friction and its tip carries an inward lip. The
     geoms' class is the arm's (panda.xml): pictures' group 1, touching only what has
     conaffinity 2. -->
<mujoco model="gripper">
  <default>
    <joint type="slide" damping="100" armature="0.5" range="0 0.04"/>
    <geom type="box" conaffinity="0" group="1" rgba="0.95 0.95 0.95 1" contype="2"/>
  </default>
  <worldbody>
    <body name="left">
      <inertial pos="0 0.01 0.09" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
      <joint name="left" axis="0 1 0"/>
      <geom name="pad_left" size="0.01 0.005 0.03" pos="0 0.005 0.09"
            friction="1 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
      <geom name="lip_left" size="0.01 0.009 0.005" pos="0 0.001 0.125"/>
    </body>
    <body name="right">
      <inertial pos="0 -0.01 0.09" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
      <joint name="right" axis="0 -1 0"/>
      <geom name="pad_right" size="0.01 0.005 0.03" pos="0 -0.005 0.09"
            friction="1 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
      <geom name="lip_right" size="0.01 0.009 0.005" pos="0 -0.001 0.125"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="left" joint="left" ctrlrange="-30 30"/>
    <motor name="right" joint="right" ctrlrange="-30 30"/>
  </actuator>
</mujoco>
