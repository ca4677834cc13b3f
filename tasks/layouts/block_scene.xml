<!-- The block tasks' scene (paper section 4): a top-down table with no gravity, the robot
     block on slide x, slide y and hinge z joints, wall boxes ($walls, placed per env by
     tasks/block.py) and any further bodies ($bodies: Block Push's pushed block). -->
<mujoco model="$model">
  <option timestep="$timestep" gravity="0 0 0" iterations="$iterations"
          ls_iterations="$ls_iterations"/>
  <default><geom friction="$friction 0.005 0.0001"/></default>
  <worldbody>
    $walls
    <body name="robot" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="robot" type="box" size="$half $half 0.1" mass="$mass"
            rgba="0.2 0.7 0.2 1"/>
    </body>$bodies
  </worldbody>
</mujoco>
