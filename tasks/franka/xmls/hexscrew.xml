<!-- Franka Hex-Screw's scene at size 1 (tasks/franka/hexscrew.py): the arm of panda.xml, and
     a screw on a hinge whose head is a hex socket (a floor box and six wall boxes), in a
     base on a pedestal. The task adds the hex key to the hand and sets each
     configuration's socket size and its settings by editing the model (mujoco.MjSpec).
     Only the key touches the world (contype 2 against conaffinity 2: the socket, its floor
     and the base). The task sets the screw hinge's dry friction at every control step,
     high while the screw is held. -->
<mujoco model="hexscrew">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" iterations="4" ls_iterations="8"/>
  <size memory="8M"/>
  <include file="panda.xml"/>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <geom name="pedestal" type="box" size="0.08 0.08 0.165" pos="0.55 0 0.165" contype="0"
          conaffinity="0" rgba="0.4 0.3 0.2 1"/>
    <geom name="base" type="box" size="0.06 0.06 0.01" pos="0.55 0 0.33" contype="0"
          conaffinity="2" rgba="0.5 0.5 0.5 1"/>
    <body name="screw" pos="0.55 0 0.34">
      <inertial pos="0 0 0.01" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
      <joint name="screw" type="hinge" axis="0 0 1" frictionloss="50" damping="1" armature="1"/>
      <geom name="socket_floor" type="box" size="0.0095 0.0095 0.0015" pos="0 0 0.0015"
            contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall0" type="box" size="0.002 0.00548482756 0.006" pos="0.00649519053 0.00375 0.009"
            euler="0 0 0.523598776" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall1" type="box" size="0.002 0.00548482756 0.006" pos="0 0.0075 0.009"
            euler="0 0 1.57079633" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall2" type="box" size="0.002 0.00548482756 0.006" pos="-0.00649519053 0.00375 0.009"
            euler="0 0 2.61799388" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall3" type="box" size="0.002 0.00548482756 0.006" pos="-0.00649519053 -0.00375 0.009"
            euler="0 0 3.66519143" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall4" type="box" size="0.002 0.00548482756 0.006" pos="0 -0.0075 0.009"
            euler="0 0 4.71238898" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      <geom name="wall5" type="box" size="0.002 0.00548482756 0.006" pos="0.00649519053 -0.00375 0.009"
            euler="0 0 5.75958653" contype="0" conaffinity="2" rgba="0.7 0.6 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
