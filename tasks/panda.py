"""The Franka Emika Panda of the Franka tasks (paper section 4, appendix A.3; Table 4).

`robot_xml(tool)` is our MJCF of the arm (tasks/assets/panda.xml) with a task's tool in the
hand. `PandaTask` is the robot half of a Franka task on the task contract: the
end-effector is a site at the tool's tip, driven by task-space impedance
(`objctrl.impedance`) through the arm's torque actuators, and the contact wrench on the
tool is read from the simulation's constraint forces on the arm's joints, which both MJX
implementations expose (`tool_wrench`). A Franka task adds its scene, controllers,
rewards and resets.
"""

from __future__ import annotations

from pathlib import Path
from string import Template

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from objctrl import controllers as ctrl
from objctrl import impedance
from tasks.base import ControlledTask

ROBOT = Template((Path(__file__).parent / "assets" / "panda.xml").read_text())
NUM_JOINTS = 7
# The arm's reset posture: the tool points straight down, the flange 0.55 m in front of
# the base at 0.62 m height.
HOME = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi / 2, np.pi / 4])
TORQUE_LIMITS = np.array([87.0] * 4 + [12.0] * 3)


def robot_xml(tool: str = "") -> str:
    """The arm's MJCF (an `<include>`-able `<mujoco>`), with `tool` (MJCF geoms and sites)
    fixed in the hand's frame, whose z axis points out of the flange."""
    return ROBOT.substitute(tool=tool)


def hinge_jacobian(anchors: jax.Array, axes: jax.Array, point: jax.Array) -> jax.Array:
    """The 6 x n Jacobian (rows: linear, angular) at `point` of a serial chain of n hinges
    with world anchors and unit axes (n, 3): column i is (a_i x (p - o_i), a_i)."""
    linear = jnp.cross(axes, point - anchors)
    return jnp.concatenate([linear.T, axes.T], axis=0)


def tool_wrench(jacobian: jax.Array, joint_constraint_force: jax.Array,
                regularisation: float = 1e-9) -> jax.Array:
    """The wrench (force, torque about the tool point) that the world exerts on the tool,
    from the constraint forces on the arm's joints: the least-squares w of J^T w = qfrc.

    Every contact on the tool maps to the joints as J^T w, so w is exact while the arm
    touches the world only with its tool and no joint is at its limit (whose constraint
    force also shows in qfrc)."""
    normal = jacobian @ jacobian.T + regularisation * jnp.eye(6)
    return jnp.linalg.solve(normal, jacobian @ joint_constraint_force)


class PandaTask(ControlledTask):
    """A Franka task's robot: the arm of `robot_xml` with the task's tool, whose tip site
    `tip` is the end-effector of section 3.1 (x_c, R_c; R_c's z axis points along the
    tool), the force f_c it exerts on the world, and impedance torques toward a 6D delta.

    The subclass sets `self._mj_model`, `self.config` (with `stiffness`,
    `rotation_stiffness`, `damping`, `rotation_damping`, `posture_stiffness` and
    `posture_damping`) and calls `_init_robot()`.
    """

    def _init_robot(self) -> None:
        m = self._mj_model
        self._tip_site = m.site("tip").id
        self._joint_ids = np.array([m.joint(f"joint{i + 1}").id for i in range(NUM_JOINTS)])
        self._arm_dofs = np.asarray(m.jnt_dofadr[self._joint_ids])
        self._arm_qpos = np.asarray(m.jnt_qposadr[self._joint_ids])
        self._actuators = np.array([m.actuator(f"joint{i + 1}").id for i in range(NUM_JOINTS)])
        c = self.config
        self._gains = impedance.ImpedanceGains(
            stiffness=jnp.array([c.stiffness] * 3 + [c.rotation_stiffness] * 3, jnp.float32),
            damping=jnp.array([c.damping] * 3 + [c.rotation_damping] * 3, jnp.float32))

    def arm_qpos(self, data: mjx.Data) -> jax.Array:
        return data.qpos[self._arm_qpos]

    def tip_jacobian(self, data: mjx.Data) -> jax.Array:
        """The 6 x 7 Jacobian of the tip site over the arm's joints."""
        return hinge_jacobian(data.xanchor[self._joint_ids], data.xaxis[self._joint_ids],
                              data.site_xpos[self._tip_site])

    def end_effector(self, data: mjx.Data) -> ctrl.EndEffectorState:
        """The tip's pose and the force the tool exerts on the world (minus the wrench on it)."""
        wrench = tool_wrench(self.tip_jacobian(data), data.qfrc_constraint[self._arm_dofs])
        return ctrl.EndEffectorState(position=data.site_xpos[self._tip_site],
                                     rotation=data.site_xmat[self._tip_site].reshape(3, 3),
                                     force=-wrench[:3])

    def robot_torques(self, data: mjx.Data, delta6: jax.Array) -> jax.Array:
        """tau = J^T (K_S Delta - K_D J qdot) + bias, plus a posture spring toward HOME in
        the Jacobian's nullspace (the arm's seventh degree of freedom), clipped to the
        Panda's torque limits."""
        c = self.config
        jacobian = self.tip_jacobian(data)
        qvel, bias = data.qvel[self._arm_dofs], data.qfrc_bias[self._arm_dofs]
        posture = (c.posture_stiffness * (jnp.asarray(HOME, jnp.float32) - self.arm_qpos(data))
                   - c.posture_damping * qvel)
        tau = (impedance.joint_torques(jacobian, qvel, delta6, self._gains, bias)
               + impedance.nullspace_projector(jacobian) @ posture)
        return jnp.clip(tau, -TORQUE_LIMITS, TORQUE_LIMITS)

    def apply_torques(self, data: mjx.Data, tau: jax.Array) -> mjx.Data:
        return data.replace(ctrl=data.ctrl.at[self._actuators].set(tau))
