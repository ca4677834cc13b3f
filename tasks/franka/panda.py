"""The Franka Emika Panda of the Franka tasks (paper section 4, appendix A.3; Table 4).

tasks/franka/xmls/panda.xml is our MJCF of the arm, which each task's scene includes and
whose hand it gives a tool. `PandaTask` is the robot half of a Franka task on the task
contract: the end-effector is a site at the tool's tip, driven by task-space impedance
(`objctrl.impedance`) through the arm's torque actuators, and the contact wrench on the
tool is read from the simulation's constraint forces on the arm's joints, which both MJX
implementations expose (`tool_wrench`). A Franka task adds its scene, controllers,
rewards and resets.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from objctrl import controllers as ctrl
from objctrl import geometry, impedance
from tasks import physics
from tasks.bank import BankVariant, size_variants
from tasks.base import ControlledTask, ControlSettings, check_split

XMLS = Path(__file__).parent / "xmls"  # the arm's and the Franka scenes' MJCF
NUM_JOINTS = 7
# The arm's reset posture: the tool points straight down, the flange 0.55 m in front of
# the base at 0.62 m height.
HOME = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi / 2, np.pi / 4])
# The tool pointing forward (+x), the hand's x axis along +y and its y axis up.
FORWARD = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi, -np.pi / 4])
TORQUE_LIMITS = np.array([87.0] * 4 + [12.0] * 3)


@dataclasses.dataclass(frozen=True)
class PandaSettings(ControlSettings):
    """What every Franka task's settings hold: `ControlSettings` (whose defaults are the
    Franka's) and the arm's impedance.

    Gains and caps are the paper's Table 3 (D_x 0.03 m, D_f 1e-4 m, D_R 10 deg, K_x = K_f
    = 1, K_I = 1e-4), K_S and T its Table 4; the translational damping and the control
    timestep (0.01 s in 2 physics steps) the original experiments'. Rotational stiffness is
    ours: at D_R = 10 deg it asks 8.7 N m, within the wrist's 12 N m. A task's settings add
    its scene, rewards and episode.
    """

    damping: float = 250.0  # N s/m
    rotation_damping: float = 5.0  # N m s/rad
    posture_stiffness: float = 10.0  # N m/rad, in the Jacobian's nullspace
    posture_damping: float = 2.0
    # Whether the bank ends with `DISTRACTORS`, controllers the task does not need (the
    # bank variants of tasks.bank on which 3-Exp-Features is evaluated).
    distractor_controllers: bool = False


def solve_ik(model: mujoco.MjModel, position: np.ndarray, rotation: np.ndarray,
             start: np.ndarray = HOME, iterations: int = 300, tolerance: float = 1e-5,
             max_step: float = 0.1) -> np.ndarray:
    """Arm joint angles placing the `tip` site at `position` with frame `rotation` (3 x 3),
    by damped least squares from `start` (steps of at most `max_step` rad a joint) within
    the joint limits (MuJoCo, on the CPU); a ValueError if the pose is out of reach."""
    data = mujoco.MjData(model)
    site = model.site("tip").id
    joints = [model.joint(f"joint{i + 1}") for i in range(NUM_JOINTS)]
    qpos = np.array([int(j.qposadr[0]) for j in joints])
    dofs = np.array([int(j.dofadr[0]) for j in joints])
    limits = np.array([j.range for j in joints])
    q = np.array(start, float)
    jacobian = np.zeros((6, model.nv))
    target_quat, quat, turn = np.zeros(4), np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(target_quat, np.asarray(rotation, float).ravel())
    for _ in range(iterations):
        data.qpos[qpos] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mju_mat2Quat(quat, data.site_xmat[site])
        mujoco.mju_subQuat(turn, target_quat, quat)  # in the site's frame
        error = np.concatenate([position - data.site_xpos[site],
                                data.site_xmat[site].reshape(3, 3) @ turn])
        if np.linalg.norm(error) < tolerance:
            return q
        mujoco.mj_jacSite(model, data, jacobian[:3], jacobian[3:], site)
        j = jacobian[:, dofs]
        step = j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(6), error)
        step *= min(1.0, max_step / np.abs(step).max())
        q = np.clip(q + step, limits[:, 0], limits[:, 1])
    raise ValueError(f"no joint angles reach the tip pose at {position} (error "
                     f"{np.linalg.norm(error):.2e} after {iterations} steps)")


def hinge_jacobian(anchors: jax.Array, axes: jax.Array, point: jax.Array) -> jax.Array:
    """The 6 x n Jacobian (rows: linear, angular) at `point` of a serial chain of n hinges
    with world anchors and unit axes (n, 3): column i is (a_i x (p - o_i), a_i)."""
    linear = jnp.cross(axes, point - anchors)
    return jnp.concatenate([linear.T, axes.T], axis=0)


def position_step(jacobian: jax.Array, error: jax.Array, damping: float = 1e-6) -> jax.Array:
    """The least-norm joint step moving a point by `error` (3,) to first order, on its 3 x n
    position Jacobian (damped least squares)."""
    return jacobian.T @ jnp.linalg.solve(jacobian @ jacobian.T + damping * jnp.eye(3), error)


LIMIT_MARGIN = 1e-3  # rad: a joint this near its limit may carry the limit's force


def off_limits(qpos: jax.Array, joint_range: jax.Array, margin: float = LIMIT_MARGIN):
    """Which joints are more than `margin` inside their range (MuJoCo's limit constraint,
    of zero margin, acts only at or past the range's ends)."""
    return (qpos > joint_range[:, 0] + margin) & (qpos < joint_range[:, 1] - margin)


WRENCH_RTOL = 1e-3  # singular values of J below this fraction of its largest fix no w


def tool_wrench(jacobian: jax.Array, joint_constraint_force: jax.Array, free: jax.Array,
                rtol: float = WRENCH_RTOL) -> jax.Array:
    """The wrench (force, torque about the tool point) that the world exerts on the tool,
    from the constraint forces on the arm's joints: the least-squares w of J^T w = qfrc
    over the joints `free` of their limits (`off_limits`), its least-norm part where
    those equations do not fix it.

    Every contact on the tool maps to the joints as J^T w, so w is exact while the arm
    touches the world only with its tool. A joint at its limit also carries the limit's
    constraint force, so its equation is left out. The remaining Jacobian can be singular
    (joint 6 at its limit with joint 2 near 0, where joints 1 and 3 share an axis: its
    smallest singular value 1e-4), so w comes from J's pseudo-inverse cut at `rtol` of
    its largest singular value, not from the normal equations, whose float32 square of
    such a J returns kilonewtons of rounding and NaN."""
    jacobian = jacobian * free[None, :]
    return jnp.linalg.pinv(jacobian.T, rtol=rtol) @ (joint_constraint_force * free)


DISTRACTORS = ("distractor-tilt", "distractor-push")
DISTRACTOR_FORCE = 10.0  # N, the distractor push's f_d


def distractor_bank(settings: PandaSettings) -> ctrl.ControllerBank:
    """Two controllers of appendix A.1's kinds that no Franka task needs: a rotation that
    turns the tool's z toward the world's x, and a push of `DISTRACTOR_FORCE` along the
    world's x, with the task's gains and caps."""
    e_x, e_z = np.eye(3, dtype=np.float32)[[0, 2]]
    return ctrl.concatenate([
        ctrl.rotation_align(e_x, e_z, 1.0, np.radians(settings.rotation_cap_deg)),
        ctrl.force_along_axis(DISTRACTOR_FORCE, e_x, settings.force_gain, settings.force_cap,
                              settings.force_integral_gain)])


def bank_variants(spare: tuple[str, str], duplicated: tuple[str, str, str, str]) -> dict:
    """A Franka task's banks of other sizes: `tasks.bank.size_variants` (k - 2 to k + 4),
    and "distractors" (k + 2: `DISTRACTORS` added) and "distractors-and-2-duplicates"
    (k + 4)."""
    distractors = {"distractor_controllers": True}
    return {**size_variants(spare, duplicated), "distractors": BankVariant(distractors),
            "distractors-and-2-duplicates": BankVariant(distractors,
                                                        duplicate=tuple(duplicated[:2]))}


class PandaTask(ControlledTask):
    """A Franka task's robot: the arm of panda.xml with the task's tool, whose tip site
    `tip` is the end-effector of section 3.1 (x_c, R_c; R_c's z axis points along the
    tool), the force f_c it exerts on the world, and impedance torques toward a 6D delta.

    The subclass sets `self.settings` (a `PandaSettings`) and calls `_init_robot` with its
    configurations' MuJoCo models; it may set `home`, the posture the nullspace spring
    pulls toward.
    """

    home: np.ndarray = HOME
    CONTROLLERS: tuple[str, ...]  # the task's bank, in order

    @property
    def controller_names(self) -> tuple[str, ...]:
        """`CONTROLLERS`, then `DISTRACTORS` where the settings add them."""
        return self.CONTROLLERS + (DISTRACTORS if self.settings.distractor_controllers else ())

    def with_distractors(self, banks: list) -> ctrl.ControllerBank:
        """The task's `banks` concatenated, then `distractor_bank` where the settings ask."""
        extra = [distractor_bank(self.settings)] if self.settings.distractor_controllers else []
        return ctrl.concatenate(banks + extra)

    def _init_robot(self, models: list, splits: tuple[str, ...], impl: str, max_envs: int,
                    shown: int = 0) -> None:
        """One MJX program for the configurations' MuJoCo `models` (of one scene; `splits`
        names each one's split): the arrays that differ between them are per-env data
        (`tasks.physics.config_fields`), model `shown` is the one of pictures; then the
        arm's ids and impedance gains."""
        self.impl, self.splits = impl, tuple(splits)
        self._mj_models = tuple(models)
        self._mj_model = m = models[shown]
        self._mjx_model, self._initial_data = physics.put(m, impl, max_envs,
                                                          self.settings.contacts_per_world)
        self._config_fields = physics.config_fields(models, self._mjx_model)
        self.config_ids = self.split_ids(self.settings.split)
        self._tip_site = m.site("tip").id
        self._hand = m.body("hand").id
        self._joint_ids = np.array([m.joint(f"joint{i + 1}").id for i in range(NUM_JOINTS)])
        self._arm_dofs = np.asarray(m.jnt_dofadr[self._joint_ids])
        self._arm_qpos = np.asarray(m.jnt_qposadr[self._joint_ids])
        self._arm_range = jnp.asarray(m.jnt_range[self._joint_ids], jnp.float32)
        self._actuators = np.array([m.actuator(f"joint{i + 1}").id for i in range(NUM_JOINTS)])
        c = self.settings
        self._gains = impedance.ImpedanceGains(
            stiffness=jnp.array([c.stiffness] * 3 + [c.rotation_stiffness] * 3, jnp.float32),
            damping=jnp.array([c.damping] * 3 + [c.rotation_damping] * 3, jnp.float32))

    def split_ids(self, split: str) -> np.ndarray:
        check_split(split)
        return np.array([i for i, s in enumerate(self.splits) if s == split])

    def mj_model_for(self, config_id: int) -> mujoco.MjModel:
        """MuJoCo's own model of configuration `config_id`."""
        return self._mj_models[int(config_id)]

    def render_camera(self, config_id: int) -> tuple:
        """A view of the whole scene (MuJoCo's own centre and extent of the model) from the
        front left of the arm, a little above it."""
        stat = self._mj_models[int(config_id)].stat
        return np.asarray(stat.center), 1.2 * float(stat.extent), -20.0, 60.0

    def model_for(self, config_id: jax.Array) -> mjx.Model:
        """The MJX model of configuration `config_id`."""
        return physics.with_config(self._mjx_model, self._config_fields, config_id)

    def arm_qpos(self, data: mjx.Data) -> jax.Array:
        return data.qpos[self._arm_qpos]

    def tip_jacobian(self, data: mjx.Data) -> jax.Array:
        """The 6 x 7 Jacobian of the tip site over the arm's joints."""
        return hinge_jacobian(data.xanchor[self._joint_ids], data.xaxis[self._joint_ids],
                              data.site_xpos[self._tip_site])

    def end_effector(self, data: mjx.Data) -> ctrl.EndEffectorState:
        """The tip's pose and the force the tool exerts on the world (minus the wrench on it)."""
        free = off_limits(self.arm_qpos(data), self._arm_range)
        wrench = tool_wrench(self.tip_jacobian(data), data.qfrc_constraint[self._arm_dofs], free)
        return ctrl.EndEffectorState(position=data.site_xpos[self._tip_site],
                                     rotation=data.site_xmat[self._tip_site].reshape(3, 3),
                                     force=-wrench[:3])

    def robot_torques(self, data: mjx.Data, delta6: jax.Array) -> jax.Array:
        """tau = J^T (K_S Delta - K_D J qdot) + bias, plus a posture spring toward HOME in
        the Jacobian's nullspace (the arm's seventh degree of freedom), clipped to the
        Panda's torque limits."""
        c = self.settings
        jacobian = self.tip_jacobian(data)
        qvel, bias = data.qvel[self._arm_dofs], data.qfrc_bias[self._arm_dofs]
        posture = (c.posture_stiffness * (jnp.asarray(self.home, jnp.float32) - self.arm_qpos(data))
                   - c.posture_damping * qvel)
        tau = (impedance.joint_torques(jacobian, qvel, delta6, self._gains, bias)
               + impedance.nullspace_projector(jacobian) @ posture)
        return jnp.clip(tau, -TORQUE_LIMITS, TORQUE_LIMITS)

    def apply_torques(self, data: mjx.Data, tau: jax.Array) -> mjx.Data:
        return data.replace(ctrl=data.ctrl.at[self._actuators].set(tau))

    def ee_space_target(self, data: mjx.Data, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        """EE-Space's target pose (position, quaternion) for `action` in [-1, 1]^6: the
        tip's pose moved by action[:3] D_x and turned by the world axis-angle action[3:] D_R."""
        c = self.settings
        position = data.site_xpos[self._tip_site] + c.position_cap * action[:3]
        turn = np.radians(c.rotation_cap_deg) * action[3:]
        return position, geometry.quat_mul(geometry.axis_angle_to_quat(turn),
                                           data.xquat[self._hand])

    def pose_delta(self, data: mjx.Data, position: jax.Array, quat: jax.Array) -> jax.Array:
        """The 6D delta (translation, world axis-angle) from the tip's pose in `data` to the
        pose (`position`, `quat`); the tip frame's orientation is the hand's."""
        inverse = data.xquat[self._hand] * jnp.array([1.0, -1.0, -1.0, -1.0])
        return jnp.concatenate([position - data.site_xpos[self._tip_site],
                                geometry.quat_to_axis_angle(geometry.quat_mul(quat, inverse))])
