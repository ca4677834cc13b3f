<!-- Franka Hex-Screw (tasks/hexscrew.py fills in its placeholders): the arm of panda.xml with a
     hex key, and a screw on a hinge whose head is a hex socket, in a base on a pedestal.
     Only the key touches the world (contype 2 against conaffinity 2: the socket, its floor
     and the base). The task sets the screw hinge's dry friction at every control step,
     high while the screw is held. -->
<mujoco model="hexscrew">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="$timestep" iterations="$iterations" ls_iterations="$ls_iterations"/>
  <size memory="8M"/>
  <include file="panda.xml"/>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <geom name="pedestal" type="box" size="0.08 0.08 $pedestal_half" pos="$x $y $pedestal_half"
          contype="0" conaffinity="0" rgba="0.4 0.3 0.2 1"/>
    <geom name="base" type="box" size="0.06 0.06 0.01" pos="$x $y $base_z" contype="0"
          conaffinity="2" rgba="0.5 0.5 0.5 1"/>
    <body name="screw" pos="$x $y $base_top">
      <inertial pos="0 0 0.01" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
      <joint name="screw" type="hinge" axis="0 0 1" frictionloss="$locked_friction"
             damping="1" armature="1"/>
      <geom name="socket_floor" type="box" size="$floor_half" pos="0 0 $floor_z" contype="0"
            conaffinity="2" rgba="0.7 0.6 0.2 1"/>
      $walls
    </body>
  </worldbody>
</mujoco>
