<!-- Block Fit's scene: the robot block (block.xml); its walls are a configuration's
     (tasks/block/configurations/blockfit.json), added by tasks/block/base.py. -->
<mujoco model="blockfit">
  <include file="block.xml"/>
</mujoco>
