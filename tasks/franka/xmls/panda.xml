<!-- Franka Emika Panda written for objctrl from the numbers of its published kinematics
     (modified DH, Craig convention), joint and torque limits and identified inertials.
     Body i is DH link frame i: pos = (a_{i-1}, -sin(alpha_{i-1}) d_i, cos(alpha_{i-1}) d_i),
     quat = RotX(alpha_{i-1}); each joint turns about its link frame's z.
     Inertias are the identified values as published: each set is positive definite and
     its principal moments meet the triangle inequality, so none is changed.
     Geoms of the links are capsules for pictures only (contype 0): the tasks need no
     arm-to-world contact, and a contact-free arm keeps MJX fast. Torque actuators clip at
     the Panda's limits. A task adds its tool to the hand (tasks/franka: Hex-Screw's key
     held by fixed fingers, Door's gripper.xml). The keyframe `home` is the arm's reset
     posture (tasks.franka.panda.HOME): the tool points straight down. -->
<mujoco>
  <default>
    <default class="panda">
      <joint type="hinge" axis="0 0 1" limited="true" armature="0.1" damping="1"/>
      <geom type="capsule" contype="0" conaffinity="0" group="1" rgba="0.95 0.95 0.95 1"/>
      <motor ctrllimited="true"/>
    </default>
  </default>
  <worldbody>
    <body name="link0" childclass="panda">
      <geom fromto="0 0 0 0 0 0.2" size="0.06"/>
      <body name="link1" pos="0 0 0.333">
        <inertial pos="0.00387 0.00208 0" mass="4.9707"
                  fullinertia="0.70337 0.70661 0.00912 -0.00014 0.00677 0.01917"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom fromto="0 0 -0.13 0 0 0" size="0.06"/>
        <body name="link2" quat="0.707106781 -0.707106781 0 0">
          <inertial pos="-0.00314 -0.02872 0.0035" mass="0.6469"
                    fullinertia="0.00796 0.02811 0.02599 -0.00392 0.01025 0.0007"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom fromto="0 0 0 0 -0.316 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="0.707106781 0.707106781 0 0">
            <inertial pos="0.02752 0.03925 -0.0665" mass="3.2286"
                      fullinertia="0.03724 0.03615 0.01083 -0.00476 -0.0114 -0.01281"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom fromto="0 0 -0.1 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="0.707106781 0.707106781 0 0">
              <inertial pos="-0.05317 0.10442 0.02745" mass="3.5879"
                        fullinertia="0.02585 0.01955 0.02832 0.0078 -0.00133 0.00864"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom fromto="0 0 0 -0.0825 0.1 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.707106781 -0.707106781 0 0">
                <inertial pos="-0.01195 0.04106 -0.03844" mass="1.226"
                          fullinertia="0.03555 0.02947 0.00863 -0.00212 -0.00404 0.00023"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom fromto="0 0 -0.26 0 0.08 -0.1" size="0.05"/>
                <body name="link6" quat="0.707106781 0.707106781 0 0">
                  <inertial pos="0.06015 -0.01412 -0.01052" mass="1.6666"
                            fullinertia="0.00196 0.00435 0.00543 0.00011 -0.00116 0.00034"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom fromto="0 0 0 0.088 0 0" size="0.05"/>
                  <body name="link7" pos="0.088 0 0" quat="0.707106781 0.707106781 0 0">
                    <inertial pos="0.01052 -0.00425 0.0616" mass="0.7355"
                              fullinertia="0.01252 0.01003 0.00481 -0.00043 -0.0012 -0.00074"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom fromto="0 0 0 0 0 0.09" size="0.045"/>
                    <body name="flange" pos="0 0 0.107">
                      <body name="hand" quat="0.923879533 0 0 -0.382683432">
                        <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                        <geom type="box" size="0.02 0.1 0.03" pos="0 0 0.03"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor class="panda" name="joint1" joint="joint1" ctrlrange="-87 87"/>
    <motor class="panda" name="joint2" joint="joint2" ctrlrange="-87 87"/>
    <motor class="panda" name="joint3" joint="joint3" ctrlrange="-87 87"/>
    <motor class="panda" name="joint4" joint="joint4" ctrlrange="-87 87"/>
    <motor class="panda" name="joint5" joint="joint5" ctrlrange="-12 12"/>
    <motor class="panda" name="joint6" joint="joint6" ctrlrange="-12 12"/>
    <motor class="panda" name="joint7" joint="joint7" ctrlrange="-12 12"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0 -1.5707963267948966 0 1.5707963267948966 0.7853981633974483"/>
  </keyframe>
</mujoco>
