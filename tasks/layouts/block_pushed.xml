    <body name="pushed" pos="0 0 0">
      <joint name="px" type="slide" axis="1 0 0" frictionloss="$friction" damping="2"/>
      <joint name="py" type="slide" axis="0 1 0" frictionloss="$friction" damping="2"/>
      <joint name="pyaw" type="hinge" axis="0 0 1" frictionloss="$yaw_friction" damping="0.02"/>
      <geom name="pushed" type="box" size="$half $half 0.08" mass="$mass"
            rgba="0.8 0.2 0.2 1"/>
    </body>
