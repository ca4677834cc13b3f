<!-- The block tasks' robot (paper section 4): a top-down table with no gravity and the robot
     block on slide x, slide y and hinge z joints. Each task's scene (blockfit.xml,
     blockpush.xml) includes it; tasks/block/base.py adds a configuration's walls and sets
     the task's settings (timestep, solver, friction, mass) by editing the model
     (mujoco.MjSpec). Opened as it is, the values are Block Fit's defaults. -->
<mujoco model="block">
  <option timestep="0.01" gravity="0 0 0" iterations="8" ls_iterations="8"/>
  <default><geom friction="0.2 0.005 0.0001"/></default>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="robot" type="box" size="0.15 0.15 0.1" mass="10" rgba="0.2 0.7 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
