"""Franka Door-Opening in MJX (paper section 4, appendices A.1 and B.4).

The Panda with a two-finger gripper faces a door (tasks/franka/xmls/door.xml): a panel on a
hinge at a pole, opening toward the robot, with a lever handle on an axle near its free
edge. The robot must grasp the lever, turn it down to its stop (90 deg,
`handle_target_deg`) and pull the panel open 35 deg (`panel_target_deg`, success within
`success_angle_deg`). A latch bolt in the panel's free edge, driven by the handle's
spindle (an equality constraint of bolt travel to handle angle), keeps the panel shut in
its strike until the handle is turned past `latch_release_deg`; the handle's spring turns
it back when released. The fingers' pads grip the lever by friction; their tips carry
inward lips, which a pulled lever slides along the pads to, and between which it stays
clamped.

The controllers are appendix A.1's (reach the grasp point, curl about the axle in the
panel's plane, a 50 N pull, three axis alignments with the handle's frame) plus null and
the gripper's close and open. A gripper row moves nothing: the highest-priority gripper
row of a selection sets the gripper's command, which holds until another changes it.

Configurations place the handle on the panel (its axle's distance from the free edge and
its height): 4 train, and the paper's test A, B (test-small, within the train ranges) and
C (test-large, above them).

The start is ours, after the original experiments' (which started the arm at one posture
and sampled the door's pose in front of it, the gripper pointing down): the tip's pose
relative to the door is sampled, and the handle's frame is not given. A reset draws one
of `start_postures` tip poses of its configuration: the tool turned `start_turn_deg` from
the handle's frame about the lever's axis, toward pointing down (at 90 deg), the tip
`start_distance` in front of the grasp point; each pose is moved by up to
`start_position_range` along each axis, turned about the vertical by up to
`start_yaw_range_deg` and further about the lever's axis by up to `start_tilt_range_deg`;
their joint angles are solved once (`start_postures`), and every joint is moved by up to
`start_joint_noise`. Every configuration draws the same relative poses.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from objctrl import controllers as ctrl
from objctrl import geometry
from tasks import TaskSpec
from tasks.base import SPLITS, load_scene
from tasks.franka import panda

# (axle's distance from the panel's free edge, axle height), m; test A, B, C as the paper's tab:door_open_gen_result.
HANDLE_POSITIONS = {"train": ((0.05, 0.62), (0.09, 0.62), (0.05, 0.74), (0.09, 0.74)),
                    "test-small": ((0.07, 0.68), (0.05, 0.68)),
                    "test-large": ((0.07, 0.80),)}
START_LIMIT_MARGIN = 0.02  # rad every start keeps inside the arm's joint range, noise included
CONFIG_NAMES = ("train-1", "train-2", "train-3", "train-4", "A", "B", "C")
CONTROLLERS = ("null", "pos-grasp", "curl", "pull", "align-x", "align-y", "align-z",
               "close", "open")
LEVER_LENGTH = 0.12  # along r_x (m): door.xml's lever
STRIKE_GAP = 0.002  # door.xml's gap between the free edge and the strike (m)
FINGER_TRAVEL = 0.04  # each finger's opening (m)
TIP_Z = 0.10  # the tip site (the pads' grasp centre) along the hand's z
HOME_DISTANCE = 0.15  # the nullspace posture's tip in front of the grasp point, aligned (m)
START_SEED = 0  # of the start poses' draw (numpy), the same in every process


@dataclasses.dataclass(frozen=True)
class DoorSettings(panda.PandaSettings):
    """Door-Opening's scene, gripper, controllers and rewards on the arm's
    `panda.PandaSettings`.

    The pull force is appendix A.1's; the 70-step episode, the handle's and panel's
    targets and the reward weights are the original experiments' and appendix B.4's. The
    door's masses, springs and latch are ours.
    """

    positive_fields: ClassVar[tuple[str, ...]] = (
        "grip_force", "grasp_offset", "bolt_throw", "panel_mass", "start_distance",
        "start_postures")

    episode_length: int = 70
    pull_force: float = 50.0  # f_d (appendix A.1), N
    grip_force: float = 30.0  # N per finger
    grasp_offset: float = 0.08  # the grasp point along the lever from the axle (m)
    handle_target_deg: float = 90.0
    panel_target_deg: float = 35.0
    success_angle_deg: float = 5.0
    latch_release_deg: float = 85.0  # the handle angle past which the bolt clears
    bolt_throw: float = 0.02  # how far the bolt stands out of the free edge (m)
    handle_stiffness: float = 0.3  # N m/rad, the handle's return spring
    handle_preload_deg: float = 20.0  # the spring's rest angle below the handle's stop
    panel_mass: float = 3.0  # kg
    panel_damping: float = 1.0  # N m s/rad
    panel_friction: float = 0.2  # N m
    # the start (ours: the module docstring): the nominal tip in front of the grasp point
    # (m), the ranges of the sampled relative pose, how many poses a configuration draws
    # (and solves) once, and the joint noise of each reset
    start_distance: float = 0.25
    start_turn_deg: float = 60.0
    start_position_range: float = 0.03  # m, each axis
    start_yaw_range_deg: float = 30.0
    start_tilt_range_deg: float = 20.0
    start_postures: int = 32
    start_joint_noise: float = 0.02  # rad, every joint
    approach_weight: float = 10.0
    handle_weight: float = 10.0
    panel_weight: float = 100.0
    alive_penalty: float = 0.01
    force_penalty: float = 0.001  # per N of contact force on the gripper
    success_bonus: float = 100.0

    def __post_init__(self):
        super().__post_init__()
        if not 0 < self.latch_release_deg < 90:
            raise ValueError("latch_release_deg must lie between 0 and the handle's stop "
                             f"(90), got {self.latch_release_deg}")
        if not 0 < self.grasp_offset < LEVER_LENGTH:
            raise ValueError(f"grasp_offset must lie on the lever (0 to {LEVER_LENGTH} m)")
        for name in ("start_position_range", "start_yaw_range_deg", "start_tilt_range_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} is a range's half-width, not {getattr(self, name)}")
        if not isinstance(self.start_postures, int):
            raise ValueError(f"start_postures must be an integer, got {self.start_postures}")


def scene_spec(settings: DoorSettings, position: tuple[float, float]) -> mujoco.MjSpec:
    """The door (tasks/franka/xmls/door.xml) with the handle's axle at `position` (distance
    from the panel's free edge, height), `settings`'s door and solver settings, and the
    gripper (gripper.xml) in the hand with the tip site between its pads."""
    c = settings
    spec = load_scene(panda.XMLS / "door.xml", c)
    thickness, width, height = 2 * np.asarray(spec.geom("panel").size)
    panel = spec.body("panel")
    panel.mass = c.panel_mass
    panel.inertia = c.panel_mass / 12 * np.array(
        [width ** 2 + height ** 2, thickness ** 2 + height ** 2, width ** 2 + thickness ** 2])
    spec.joint("panel").damping = [c.panel_damping, 0.0, 0.0]  # MuJoCo: polynomial coefficients
    spec.joint("panel").frictionloss = c.panel_friction
    edge_distance, axle_z = position
    handle = spec.body("handle")
    handle.pos = [handle.pos[0], -width + edge_distance, axle_z]
    spec.joint("handle").stiffness = [c.handle_stiffness, 0.0, 0.0]  # linear
    spec.joint("handle").springref = -np.radians(c.handle_preload_deg)
    spec.site("grasp").pos = [c.grasp_offset, 0.0, 0.0]
    spec.body("bolt").pos = [0.0, -width, axle_z]
    bolt = spec.geom("bolt")
    bolt.pos = [0.0, bolt.size[1] - c.bolt_throw, 0.0]
    spec.joint("bolt").range = [0.0, 1.5 * c.bolt_throw]
    spindle = spec.equality("spindle")  # bolt = polycoef[1] x handle angle
    polycoef = np.array(spindle.data)
    polycoef[1] = (c.bolt_throw - STRIKE_GAP) / np.radians(c.latch_release_deg)
    spindle.data = polycoef
    gripper = mujoco.MjSpec.from_file(str(panda.XMLS / "gripper.xml"))
    for joint in gripper.joints:
        joint.range = [0.0, FINGER_TRAVEL]
    for motor in gripper.actuators:
        motor.ctrlrange = [-c.grip_force, c.grip_force]
    hand = spec.body("hand")
    spec.attach(gripper, frame=hand.add_frame(), prefix="finger_")
    hand.add_site(name="tip", pos=[0.0, 0.0, TIP_Z], size=[0.004, 0.005, 0.005])
    return spec


def mj_model(settings: DoorSettings, position: tuple[float, float]) -> mujoco.MjModel:
    """MuJoCo's model of the door with the handle at `position` (for MJX and pictures)."""
    return scene_spec(settings, position).compile()


def grasp_frame(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(the grasp point, the handle's frame r_x, r_y, r_z as columns) of the closed door."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return (data.site_xpos[model.site("grasp").id].copy(),
            data.xmat[model.body("handle").id].reshape(3, 3).copy())


def aligned_posture(model: mujoco.MjModel, distance: float) -> np.ndarray:
    """The arm's joint angles at which the tip stands `distance` in front of the closed
    door's grasp point with the handle's frame."""
    grasp, frame = grasp_frame(model)
    return panda.solve_ik(model, grasp - distance * frame[:, 2], frame, start=panda.FORWARD)


def start_poses(settings: DoorSettings, grasp: np.ndarray, frame: np.ndarray, count: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(positions (count, 3), rotations (count, 3, 3)): draws of the tip's start pose about
    the nominal one (the module docstring) relative to the grasp point `grasp` and the
    handle's frame `frame`, in the order START_SEED's generator gives them."""
    c = settings
    rng = np.random.default_rng(START_SEED)
    r_x, _, r_z = frame.T
    positions = (grasp - c.start_distance * r_z
                 + rng.uniform(-1.0, 1.0, (count, 3)) * c.start_position_range)
    yaw = np.radians(c.start_yaw_range_deg) * rng.uniform(-1.0, 1.0, count)
    tilt = np.radians(c.start_turn_deg + c.start_tilt_range_deg * rng.uniform(-1.0, 1.0, count))
    turn = lambda axis, angle: np.asarray(geometry.axis_angle_to_matrix(
        jnp.asarray(angle * axis, jnp.float32)), float)
    up = np.cross(r_z, r_x)  # the vertical, r_y at rest
    rotations = np.array([turn(up, a) @ turn(r_x, b) @ frame for a, b in zip(yaw, tilt)])
    return positions, rotations


def start_postures(model: mujoco.MjModel, settings: DoorSettings) -> np.ndarray:
    """(start_postures, 7): the joint angles (the arm's inverse kinematics from the
    tool-down `panda.HOME`) of the first `start_postures` of `start_poses` that the arm
    reaches within its joint ranges; a draw it cannot reach is skipped, so the starts are
    uniform over the reachable part of the ranges. A ValueError if fewer than half of the
    draws are reachable."""
    wanted = settings.start_postures
    postures = []
    for position, rotation in zip(*start_poses(settings, *grasp_frame(model), 2 * wanted)):
        try:
            postures.append(panda.solve_ik(model, position, rotation, start=panda.HOME))
        except ValueError:
            continue
        if len(postures) == wanted:
            return np.array(postures)
    raise ValueError(f"the arm reaches {len(postures)} of {2 * wanted} drawn start poses: "
                     f"narrow the start ranges or bring start_distance nearer")


def check_start_margin(starts: np.ndarray, joint_range: np.ndarray, noise: float) -> None:
    """A ValueError unless every start posture, moved by up to `noise` a joint, stays
    START_LIMIT_MARGIN inside the joints' range (a limit's force is no contact force)."""
    gap = np.minimum(starts - joint_range[:, 0], joint_range[:, 1] - starts).min() - noise
    if gap < START_LIMIT_MARGIN:
        raise ValueError(f"a start posture with start_joint_noise={noise} comes within "
                         f"{gap:.3f} rad of a joint limit (at least {START_LIMIT_MARGIN})")


class Door(panda.PandaTask):
    """Franka Door-Opening on the task contract.

    `step(state, action)` is EE-Space: action in [-1, 1]^7, a delta pose (translation
    scaled by D_x, axis-angle rotation by D_R) and the gripper (close where action[6] > 0).
    `step_selection(state, order)` runs the controllers `order` of `CONTROLLERS`, 3
    indices, highest priority first. The tip frame's axes match the handle's r_x, r_y,
    r_z when aligned: its z points along the fingers, its y is the fingers' closing axis.
    """

    CONTROLLERS = CONTROLLERS

    def __init__(self, settings: DoorSettings, impl: str = "jax", max_envs: int = 1):
        self.settings = settings
        self.positions = tuple(p for split in SPLITS for p in HANDLE_POSITIONS[split])
        splits = [split for split in SPLITS for _ in HANDLE_POSITIONS[split]]
        models = [mj_model(settings, p) for p in self.positions]
        starts = np.array([start_postures(m, settings) for m in models])
        check_start_margin(starts, models[0].jnt_range[:panda.NUM_JOINTS],
                           settings.start_joint_noise)
        self._start_postures = jnp.asarray(starts, jnp.float32)  # (configurations, K, 7)
        self.home = np.mean([aligned_posture(m, HOME_DISTANCE)
                             for m, s in zip(models, splits) if s == "train"], axis=0)
        self._init_robot(models, splits, impl, max_envs)
        m = self._mj_model
        fingers = [m.joint(f"finger_{side}") for side in ("left", "right")]
        self._finger_qpos = np.array([int(f.qposadr[0]) for f in fingers])
        self._finger_actuators = np.array([m.actuator(f"finger_{side}").id
                                           for side in ("left", "right")])
        self._panel_qpos = int(m.joint("panel").qposadr[0])
        self._handle_qpos = int(m.joint("handle").qposadr[0])
        self._handle_body = m.body("handle").id
        self._grasp_site = m.site("grasp").id

    # ---- Brax Env interface -------------------------------------------------------------
    @property
    def action_size(self) -> int:
        return 7

    @property
    def config_names(self) -> tuple[str, ...]:
        return CONFIG_NAMES

    def initial_data(self, rng: jax.Array, config_id: jax.Array) -> tuple[mjx.Data, dict]:
        """The door shut, the gripper open (commanded so: `info["gripper"]` 0), the arm at
        one of the configuration's start postures drawn uniformly, every joint moved by up
        to `start_joint_noise`."""
        pick_key, noise_key = jax.random.split(rng)
        pick = jax.random.randint(pick_key, (), 0, self._start_postures.shape[1])
        noise = jax.random.uniform(noise_key, (panda.NUM_JOINTS,), minval=-1.0, maxval=1.0)
        arm = self._start_postures[config_id, pick] + self.settings.start_joint_noise * noise
        qpos = (self._initial_data.qpos.at[self._arm_qpos].set(arm)
                .at[self._finger_qpos].set(FINGER_TRAVEL))
        data = mjx.forward(self.model_for(config_id), self._initial_data.replace(qpos=qpos))
        return self.with_gripper(data, jnp.float32(0.0)), {"gripper": jnp.float32(0.0)}

    def step(self, state: State, action: jax.Array) -> State:
        """EE-Space step: aim at the tip's pose + action[:6] * (D_x, D_R) for T control
        steps with the gripper closed where action[6] > 0, else open."""
        action = jnp.clip(action, -1.0, 1.0)
        state = self.command_gripper(state, (action[6] > 0).astype(jnp.float32))
        position, quat = self.ee_space_target(state.pipeline_state, action[:6])
        return self.advance(state, lambda data, slots: (
            self.pose_delta(data, position, quat), slots))

    def step_selection(self, state: State, order: jax.Array) -> State:
        """Set the gripper as the selection's highest-priority gripper row says (or keep
        its command), then run the controllers `order` for one policy step."""
        return super().step_selection(
            self.command_gripper(state, self.gripper_command(order, state.info["gripper"])),
            order)

    # ---- the gripper ---------------------------------------------------------------------
    def gripper_command(self, order: jax.Array, current: jax.Array) -> jax.Array:
        """1.0 (closed) or 0.0 (open): the first close or open row of `order`, else
        `current`."""
        close, open_ = order == CONTROLLERS.index("close"), order == CONTROLLERS.index("open")
        first = jnp.argmax(close | open_)
        return jnp.where((close | open_).any(), close[first].astype(jnp.float32), current)

    def with_gripper(self, data: mjx.Data, closed: jax.Array) -> mjx.Data:
        """`data` with the fingers' motors pushing closed (closed = 1) or open."""
        force = jnp.where(closed > 0, -self.settings.grip_force, self.settings.grip_force)
        return data.replace(ctrl=data.ctrl.at[self._finger_actuators].set(force))

    def command_gripper(self, state: State, closed: jax.Array) -> State:
        return state.replace(pipeline_state=self.with_gripper(state.pipeline_state, closed),
                             info={**state.info, "gripper": closed})

    def gripper_width(self, data: mjx.Data) -> jax.Array:
        """The gap between the finger pads (m)."""
        return data.qpos[self._finger_qpos].sum()

    # ---- controllers ---------------------------------------------------------------------
    def handle_frame(self, data: mjx.Data) -> jax.Array:
        """The handle's axes r_x, r_y, r_z as the columns of a 3 x 3 matrix."""
        return data.xmat[self._handle_body].reshape(3, 3)

    def controller_bank(self, data: mjx.Data, config_id: jax.Array,
                        ee: ctrl.EndEffectorState) -> ctrl.ControllerBank:
        """The appendix A.1 controllers in `CONTROLLERS` order; the gripper's rows are null
        rows (their effect is `gripper_command`'s)."""
        c = self.settings
        r = self.handle_frame(data)
        r_x, r_y, r_z = r[:, 0], r[:, 1], r[:, 2]
        x_g, x_h = data.site_xpos[self._grasp_site], data.xpos[self._handle_body]
        d_r = np.radians(c.rotation_cap_deg)
        e_x, e_y, e_z = np.eye(3, dtype=np.float32)
        return self.with_distractors([
            ctrl.null(),
            ctrl.position_along_error(x_g, ee.position, c.position_gain, c.position_cap),
            ctrl.curl(x_h, -r_z, -r_y, ee.position, c.position_gain, c.position_cap),
            ctrl.force_along_axis(c.pull_force, -r_z, c.force_gain, c.force_cap,
                                  c.force_integral_gain),
            ctrl.rotation_align(r_x, e_x, 1.0, d_r),
            ctrl.rotation_align(r_y, e_y, 1.0, d_r),
            ctrl.rotation_align(r_z, e_z, 1.0, d_r),
            ctrl.null(2),
        ])

    @property
    def force_scale(self) -> float:
        """The pull's force target f_d (N): Door's only force controller."""
        return self.settings.pull_force

    def controller_features(self, state: State) -> jax.Array:
        """Appendix C.3's rows; a gripper row's target and error hold the pads' gap that
        its command aims at and that gap's error (the rows are otherwise null rows)."""
        features = super().controller_features(state)
        width = self.gripper_width(state.pipeline_state)
        rows = jnp.array([CONTROLLERS.index("close"), CONTROLLERS.index("open")])
        targets = jnp.array([0.0, 2 * FINGER_TRAVEL])
        target_column, error_column = 4, 10  # after the 4 kind columns; after target, axis
        return (features.at[rows, target_column].set(targets)
                .at[rows, error_column].set(targets - width))

    def controller_index(self, name: str) -> int:
        return CONTROLLERS.index(name)

    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection: with the gripper open and the tip more than 10 cm from
        the grasp point, first turn the tool into the handle's frame where it is more than
        10 deg off, closing in meanwhile (align-z, align-y, pos-grasp); aligned but more
        than 1.5 cm above or below the lever and over 2 cm in front of it, curl about the
        axle to the lever's height, so the open fingers come in level with it (curl,
        align-z, align-y); then reach the grasp point (pos-grasp, align-z, align-y); there,
        close on the lever (close, pos-grasp, align-y); holding it, turn it down (curl,
        align-y, align-z) until the latch is clear, then pull the door open pressing the
        handle down (pull, curl, align-y). A gripper closed away from the lever opens
        again."""
        i = self.controller_index
        metrics, data = state.metrics, state.pipeline_state
        closed = state.info["gripper"] > 0
        at_grasp = metrics["approach_distance"] < 0.006
        holding = closed & (metrics["approach_distance"] < 0.04)
        unlatched = metrics["handle_angle"] > np.radians(self.settings.latch_release_deg + 2.0)
        opening = metrics["panel_angle"] > np.radians(1.0)
        misaligned = (metrics["approach_distance"] > 0.1) & (
            self.misalignment(data) > np.radians(10.0))
        _, height, depth = self.handle_frame(data).T @ (
            data.site_xpos[self._tip_site] - data.site_xpos[self._grasp_site])
        off_height = (jnp.abs(height) > 0.015) & (depth < -0.02)
        align = jnp.array([i("align-z"), i("align-y"), i("pos-grasp")])
        level = jnp.array([i("curl"), i("align-z"), i("align-y")])
        approach = jnp.array([i("pos-grasp"), i("align-z"), i("align-y")])
        reach = jnp.where(misaligned, align, jnp.where(off_height, level, approach))
        reopen = jnp.array([i("open"), i("pos-grasp"), i("align-z")])
        grasp = jnp.array([i("close"), i("pos-grasp"), i("align-y")])
        turn = jnp.array([i("curl"), i("align-y"), i("align-z")])
        pull = jnp.array([i("pull"), i("curl"), i("align-y")])
        return jnp.where(holding, jnp.where(unlatched | opening, pull, turn),
                         jnp.where(closed, reopen, jnp.where(at_grasp, grasp, reach)))

    def misalignment(self, data: mjx.Data) -> jax.Array:
        """The larger angle between the tip frame's y and z axes and the handle's r_y, r_z."""
        tip, handle = data.site_xmat[self._tip_site].reshape(3, 3), self.handle_frame(data)
        cosines = jnp.sum(tip[:, 1:] * handle[:, 1:], axis=0)
        return jnp.arccos(jnp.clip(cosines.min(), -1.0, 1.0))

    # ---- rewards and observations ------------------------------------------------------
    def metrics(self, data: mjx.Data, config_id, ee: ctrl.EndEffectorState) -> dict:
        """Appendix B.4's progress terms (phi_d: tip to grasp point; phi_theta, phi_rho:
        the handle's and panel's distance to their targets), the contact force on the
        gripper (`ee`, the end-effector in `data`) and success."""
        c = self.settings
        handle = data.qpos[self._handle_qpos]
        panel = -data.qpos[self._panel_qpos]  # opening toward the robot is negative
        panel_error = jnp.abs(panel - np.radians(c.panel_target_deg))
        return {"approach_distance": jnp.linalg.norm(data.site_xpos[self._tip_site]
                                                     - data.site_xpos[self._grasp_site]),
                "handle_angle": handle, "panel_angle": panel,
                "handle_error": jnp.abs(handle - np.radians(c.handle_target_deg)),
                "panel_error": panel_error,
                "contact_force": jnp.linalg.norm(ee.force),
                "success": (panel_error < np.radians(c.success_angle_deg)).astype(jnp.float32)}

    def reward(self, previous: dict, metrics: dict) -> jax.Array:
        """Appendix B.4: progress toward the grasp point and the handle's and panel's
        targets, the alive and contact-force penalties and the success bonus."""
        c = self.settings
        progress = lambda name: previous[name] - metrics[name]
        return (c.approach_weight * progress("approach_distance")
                + c.handle_weight * progress("handle_error")
                + c.panel_weight * progress("panel_error")
                - c.alive_penalty - c.force_penalty * metrics["contact_force"]
                + c.success_bonus * metrics["success"])

    def observe(self, data: mjx.Data, config_id, metrics: dict,
                ee: ctrl.EndEffectorState) -> jax.Array:
        """Appendix B.4: joint angles, the gripper's width, the tip's position and
        quaternion, the contact force on the gripper (in units of the pull force), the
        panel's opening and the grasp point's position, in the base's frame (the world's)."""
        return jnp.concatenate([self.arm_qpos(data), self.gripper_width(data)[None],
                                ee.position, data.xquat[self._hand],
                                ee.force / self.settings.pull_force,
                                metrics["panel_angle"][None],
                                data.site_xpos[self._grasp_site]])

    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        return (("angle", 7), ("position", 1), ("position", 3), ("quaternion", 4),
                ("force", 3), ("angle", 1), ("position", 3))


def _make(split="train", impl="jax", max_envs=1, **overrides) -> Door:
    return Door(DoorSettings(split=split, **overrides), impl, max_envs)


# Table 5's Door column; the original's repeat rule, whose penalty is 0 on Door. The
# presets are ours, the CPU preset a smoke run as Hex-Screw's. The GPU preset's value loss
# is unclipped and its clip range decays once per update (PPO2's schedule), the settings
# that learn where Table 5's value clipping and per-epoch decay do not
# (experiments/results/notes/franka.md).
TASKS = (
    TaskSpec("door", make=_make, settings=DoorSettings,
             poses="the tip's start sampled relative to the handle, not aligned with it",
             paper_ppo=dict(num_steps=480, vf_coef=0.5, num_minibatches=50,
                            time_limit="terminal", repeats="penalty", repeat_penalty=0.0),
             gpu_preset=dict(num_envs=512, num_steps=70, num_minibatches=64,
                             total_env_steps=1_433_600, value_clip="off",
                             clip_decay_every="update"),
             cpu_preset=dict(num_envs=8, num_steps=35, num_minibatches=5,
                             total_env_steps=560, eval_episodes=1),
             gpu_preset_tuning="3-Exp-Single, 8 seeds on an H200 at these settings solved "
             "train and test-small (1.000) and test-large at 0.840; used for every method",
             variants={"budget": dict(seeds="3", num_envs="32", num_steps="70",
                                      num_minibatches="16", total_env_steps="100800",
                                      value_clip="off", clip_decay_every="update",
                                      eval_episodes="8"),
                       # ours: the lever's return spring doubled (1.15 N m at its stop),
                       # which the scripted policy still turns on every configuration
                       "stiff-handle": {"task.handle_stiffness": "0.6"}},
             bank_variants=panda.bank_variants(
                 spare=("align-x", "open"),
                 duplicated=("pos-grasp", "curl", "align-y", "close"))),
)
