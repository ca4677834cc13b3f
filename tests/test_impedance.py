"""Task-space impedance on a free planar body simulated in MJX (paper section 3.2)."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from objctrl import impedance

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first

PLANAR_BODY = """
<mujoco>
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="body">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.15 0.15 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"""


def _simulate(target_pose, stiffness, steps):
    model = mujoco.MjModel.from_xml_string(PLANAR_BODY)
    inertia = model.body_inertia[1, 2]
    gains = impedance.critically_damped_gains(stiffness, stiffness * inertia, mass=1.0,
                                              rotational_inertia=inertia)
    jacobian = impedance.planar_jacobian()
    mx = mjx.put_model(model)

    def control_step(data, _):
        pose = data.qpos
        delta = jnp.array([target_pose[0] - pose[0], target_pose[1] - pose[1], 0.0,
                           0.0, 0.0, target_pose[2] - pose[2]])
        tau = impedance.joint_torques(jacobian, data.qvel, delta, gains, data.qfrc_bias)
        data = mjx.step(mx, data.replace(qfrc_applied=tau))
        return data, data.qpos

    _, poses = jax.jit(lambda d: jax.lax.scan(control_step, d, None, length=steps))(
        mjx.make_data(mx))
    return np.asarray(poses), model.opt.timestep


def test_critically_damped_impedance_reaches_pose_without_overshoot():
    target = np.array([0.4, -0.3, 0.8])
    stiffness = 1000.0  # paper's K_S (Table 4); K_D = 2 sqrt(K_S m), critical
    poses, dt = _simulate(target, stiffness, steps=500)
    progress = poses / target  # each axis goes 0 -> 1
    t = np.arange(1, len(poses) + 1) * dt
    omega = np.sqrt(stiffness)  # per unit inertia on every axis
    critical = 1.0 - (1.0 + omega * t) * np.exp(-omega * t)  # exact critically damped step
    assert np.all(progress <= 1.0 + 1e-3), "overshoot beyond a critically damped response"
    assert np.all(np.diff(progress, axis=0) >= -1e-6), "response is not monotone"
    np.testing.assert_allclose(progress, np.repeat(critical[:, None], 3, 1), atol=0.02)
    np.testing.assert_allclose(poses[-1], target, atol=1e-3)


def test_delta_caps_limit_the_commanded_wrench():
    gains = impedance.critically_damped_gains(1000.0, 10.0, 1.0, 0.01,
                                              max_translation=0.05, max_rotation=0.1)
    wrench = impedance.task_space_wrench(jnp.array([3.0, 4.0, 0.0, 0.0, 0.0, 2.0]),
                                         jnp.zeros(6), gains)
    np.testing.assert_allclose(wrench, [30.0, 40.0, 0.0, 0.0, 0.0, 1.0], rtol=1e-5)
