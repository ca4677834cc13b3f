"""The Franka family (paper section 4, appendices B.3-B.4): a Franka Emika Panda arm under
task-space impedance control. `panda` holds the arm (settings, kinematics, contact wrench,
torques), `hexscrew` and `door` the two tasks, `xmls/` the scenes' MJCF.
"""
