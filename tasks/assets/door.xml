<!-- Franka Door-Opening (tasks/door.py fills in its placeholders): the arm of panda.xml with
     its two-finger gripper, and a door: a pole, a panel on a hinge at the pole, a lever
     handle on an axle near the panel's free edge, and a latch bolt in that edge. The bolt
     slides in the panel, coupled to the handle's angle by an equality constraint (a
     door's spindle), so that only a handle turned near its stop draws it out of the strike,
     a fixed block beside the free edge; the handle's spring turns it back when released.
     Contact classes: the fingers (contype 2) touch the lever and the panel (conaffinity
     2); the bolt (contype 4) touches the strike (conaffinity 4); nothing else collides.
     Frames: the panel's body sits on the hinge axis (z up, its free edge toward -y); the
     handle's body frame is the paper's r (r_x along the lever, r_y up at rest, r_z the
     panel's normal into the door), its origin the axle's centre at the lever's depth. -->
<mujoco model="door">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="$timestep" iterations="$iterations" ls_iterations="$ls_iterations"/>
  <size memory="8M"/>
  <include file="panda.xml"/>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <geom name="pole" type="box" size="$pole_size" pos="$pole_pos" contype="0" conaffinity="0"
          rgba="0.4 0.3 0.2 1"/>
    <geom name="strike" type="box" size="$strike_size" pos="$strike_pos" contype="0"
          conaffinity="4" rgba="0.4 0.3 0.2 1"/>
    <body name="panel" pos="$hinge_pos">
      <inertial pos="$panel_centre" mass="$panel_mass" diaginertia="$panel_inertia"/>
      <joint name="panel" type="hinge" axis="0 0 1" range="-1.5707963 0" damping="$panel_damping"
             frictionloss="$panel_friction"/>
      <geom name="panel" type="box" size="$panel_size" pos="$panel_centre" contype="0"
            conaffinity="2" rgba="0.75 0.6 0.4 1"/>
      <body name="handle" pos="$handle_pos" xyaxes="0 1 0 0 0 1">
        <inertial pos="0.04 0 0" mass="0.1" diaginertia="1.5e-4 1.5e-4 1.5e-5"/>
        <joint name="handle" type="hinge" axis="0 0 -1" range="0 1.5707963"
               stiffness="$handle_stiffness" springref="$handle_springref" damping="0.05"
               armature="0.01"/>
        <geom name="axle" type="cylinder" size="0.012 $axle_half" pos="0 0 $axle_half"
              contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
        <geom name="lever" type="box" size="$lever_half" pos="$lever_pos" contype="0"
              conaffinity="2" friction="1 0.005 0.0001" rgba="0.6 0.6 0.65 1"/>
        <site name="grasp" pos="$grasp_pos" size="0.004"/>
      </body>
      <body name="bolt" pos="$bolt_pos">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
        <joint name="bolt" type="slide" axis="0 1 0" range="0 $bolt_travel" damping="1"/>
        <geom name="bolt" type="box" size="$bolt_half" pos="$bolt_geom_pos" contype="4"
              conaffinity="0" rgba="0.6 0.6 0.65 1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="spindle" joint1="bolt" joint2="handle" polycoef="0 $bolt_per_rad 0 0 0"/>
  </equality>
  <actuator>
    <motor name="finger_left" joint="finger_left" ctrlrange="-$grip_force $grip_force"/>
    <motor name="finger_right" joint="finger_right" ctrlrange="-$grip_force $grip_force"/>
  </actuator>
</mujoco>
