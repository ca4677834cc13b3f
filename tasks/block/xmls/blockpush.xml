<!-- Block Push's scene: the robot block (block.xml) and the pushed block, which slides on
     the table against dry friction on its joints (the table's, in N and N m); its walls
     are a configuration's (tasks/block/configurations/blockpush.json), added by
     tasks/block/base.py, which also sets the pushed block's mass and friction. -->
<mujoco model="blockpush">
  <include file="block.xml"/>
  <option iterations="12"/>
  <worldbody>
    <body name="pushed" pos="0 0 0">
      <joint name="px" type="slide" axis="1 0 0" frictionloss="5" damping="2"/>
      <joint name="py" type="slide" axis="0 1 0" frictionloss="5" damping="2"/>
      <joint name="pyaw" type="hinge" axis="0 0 1" frictionloss="0.25" damping="0.02"/>
      <geom name="pushed" type="box" size="0.05 0.05 0.08" mass="1" rgba="0.8 0.2 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
