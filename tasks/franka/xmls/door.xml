<!-- Franka Door-Opening's scene at the first train configuration (tasks/franka/door.py
     attaches the gripper, gripper.xml, to the hand and sets each configuration's handle
     position and its settings by editing the model, mujoco.MjSpec): the arm of panda.xml,
     and a door: a pole, a panel on a hinge at the pole, a lever handle on an axle near the
     panel's free edge, and a latch bolt in that edge. The bolt slides in the panel,
     coupled to the handle's angle by an equality constraint (a door's spindle), so that
     only a handle turned near its stop draws it out of the strike, a fixed block beside
     the free edge; the handle's spring turns it back when released.
     Contact classes: the fingers (contype 2) touch the lever and the panel (conaffinity
     2); the bolt (contype 4) touches the strike (conaffinity 4); nothing else collides.
     Frames: the panel's body sits on the hinge axis (z up, its free edge toward -y); the
     handle's body frame is the paper's r (r_x along the lever, r_y up at rest, r_z the
     panel's normal into the door), its origin the axle's centre at the lever's depth. -->
<mujoco model="door">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" iterations="4" ls_iterations="8"/>
  <size memory="8M"/>
  <include file="panda.xml"/>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <geom name="pole" type="box" size="0.0425 0.0175 0.46" pos="0.7175 0.3045 0.61" contype="0"
          conaffinity="0" rgba="0.4 0.3 0.2 1"/>
    <geom name="strike" type="box" size="0.015 0.019 0.16" pos="0.6955 -0.171 0.71" contype="0"
          conaffinity="4" rgba="0.4 0.3 0.2 1"/>
    <body name="panel" pos="0.7175 0.285 0">
      <inertial pos="0 -0.2175 0.605" mass="3" diaginertia="0.25433125 0.20733125 0.0476125"/>
      <joint name="panel" type="hinge" axis="0 0 1" range="-1.5707963 0" damping="1"
             frictionloss="0.2"/>
      <geom name="panel" type="box" size="0.0175 0.2175 0.455" pos="0 -0.2175 0.605" contype="0"
            conaffinity="2" rgba="0.75 0.6 0.4 1"/>
      <body name="handle" pos="-0.0775 -0.385 0.62" xyaxes="0 1 0 0 0 1">
        <inertial pos="0.04 0 0" mass="0.1" diaginertia="1.5e-4 1.5e-4 1.5e-5"/>
        <joint name="handle" type="hinge" axis="0 0 -1" range="0 1.5707963" stiffness="0.3"
               springref="-0.3490658503988659" damping="0.05" armature="0.01"/>
        <geom name="axle" type="cylinder" size="0.012 0.03" pos="0 0 0.03" contype="0"
              conaffinity="0" rgba="0.3 0.3 0.3 1"/>
        <geom name="lever" type="box" size="0.06 0.01 0.015" pos="0.05 0 0" contype="0"
              conaffinity="2" friction="1 0.005 0.0001" rgba="0.6 0.6 0.65 1"/>
        <site name="grasp" pos="0.08 0 0" size="0.004"/>
      </body>
      <body name="bolt" pos="0 -0.435 0.62">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
        <joint name="bolt" type="slide" axis="0 1 0" range="0 0.03" damping="1"/>
        <geom name="bolt" type="box" size="0.006 0.015 0.008" pos="0 -0.005 0" contype="4"
              conaffinity="0" rgba="0.6 0.6 0.65 1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="spindle" joint1="bolt" joint2="handle" polycoef="0 0.012133223896888022 0 0 0"/>
  </equality>
</mujoco>
