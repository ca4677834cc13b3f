"""Franka Hex-Screw in MJX (paper section 4, appendices A.1 and B.3).

The Panda holds a hex key (three boxes, a regular hexagon in section) pointing down; a
screw whose head is a hex socket (six wall boxes round a floor box) sits on a hinge in a
base on a pedestal. The key must go into the socket and turn the screw 70 deg clockwise
seen from above (`screw_target_deg`) while pressing down and staying vertical.

The screw is held (its hinge's dry friction is `locked_friction`, four times what the wrist
can twist) unless all of the original experiments' conditions hold: the key pushes on the screw along its axis harder
than `lock_force`, its tip is within `lock_depth` of the socket floor and within
`lock_offset` of the screw's axis sideways. Then the friction drops to `free_friction` and
the key's contact with the socket walls turns the screw against the hinge's damping. The
lock is decided at every control step from that step's state (`control_model`). MuJoCo's
dry friction is a soft constraint whose give grows with the dof's inverse inertia, so the
hinge carries a rotor inertia (armature) of 1 kg m^2, which holds the screw
(experiments/results/notes/franka.md has the alternatives measured).

Configurations are the size multiplier of key and socket (their section and the socket's
depth; the key's length is fixed): train 0.9, 1.0, 1.3; test-small 0.8, 1.1, 1.2 and
test-large 0.7, 1.4, 1.5. The paper names no grouping; this is the one its tables imply:
the only split of the six test sizes under which its per-size table averages to Table 2.
Each size is one MuJoCo model compiled from the same scene; the model arrays that differ
between them are per-env data of one MJX program (`tasks.physics.config_fields`).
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

SPLIT_SCALES = {"train": (0.9, 1.0, 1.3), "test-small": (0.8, 1.1, 1.2),
                "test-large": (0.7, 1.4, 1.5)}
CONTROLLERS = ("null", "pos-vertical", "pos-error", "no-vertical-move", "force-down",
               "keep-vertical", "rotate-ccw", "rotate-cw")
FLOOR = 0.003  # thickness of the socket's floor (m)
KEY_TOP = 0.09  # where the key leaves the hand, along the hand's z (m)
START_TIP_STEPS = 2  # bring a declared easier start's tip back to its point
CURRICULUM_STREAM = 0x6375  # folded into a training reset's key for its curriculum draws



@dataclasses.dataclass(frozen=True)
class HexScrewSettings(panda.PandaSettings):
    """Hex-Screw's scene, controllers and rewards on the arm's `panda.PandaSettings`.

    The lock's conditions and the 250-step episode are the original experiments'. The
    delta is composed afresh at every control step (ours, `compose_every` = 1): the
    original's window, the delta held for ten control steps, builds the force
    controller's press ten times slower, and a ramp on the delta only scaled the push
    down (experiments/results/notes/franka.md).
    """

    positive_fields: ClassVar[tuple[str, ...]] = (
        "key_width", "key_length", "socket_depth", "wall_thickness", "socket_clearance")

    episode_length: int = 250
    force_target: float = 20.0  # f_d (appendix A.1), N
    approach_height: float = 0.02  # x_g above the screw (appendix A.1), m
    turn_deg: float = 100.0  # the turning controllers' targets, R_z(+-turn) e_x
    key_width: float = 0.01  # across flats at size 1 (m)
    key_length: float = 0.08  # m
    socket_clearance: float = 0.1  # socket across flats = key's x (1 + this)
    # A held screw holds its key (experiments.probes.key_slip): at the arm's 50 N m/rad the
    # turning
    # controllers' torque grinds the key's corners through the socket's walls
    rotation_stiffness: float = 20.0  # N m/rad
    # the key's and the socket's contacts: solref's time constant (s, at least 2 timesteps;
    # MuJoCo's 0.02 lets the key through) and solimp's dmin, dmax (MuJoCo's)
    key_contact_timeconst: float = 0.01
    key_contact_dmin: float = 0.9
    key_contact_dmax: float = 0.95
    socket_depth: float = 0.012  # at size 1 (m)
    wall_thickness: float = 0.004  # at size 1 (m)
    screw_target_deg: float = -70.0  # from the start angle, about +z
    success_angle_deg: float = 5.0
    lock_force: float = 16.0  # N along the axis
    lock_depth: float = 0.002  # m from the socket floor
    lock_offset: float = 0.0012  # m from the axis
    locked_friction: float = 50.0  # N m
    free_friction: float = 0.01  # N m
    start_joint_noise: float = 0.1  # rad, joints 1-6 about the start posture
    # 0: our start at panda.HOME (the paper gives none: the tip 10 cm above the socket's
    # top, 4.5 mm off its axis). Otherwise (m): a declared easier start, the key's
    # tip this far above the socket's top (below it where negative: in the socket, above the
    # lock's depth at every size), centred on its axis and pointing down (a CPU-sized
    # learning check; pair it with a small start_joint_noise).
    start_above_socket: float = 0.0
    start_yaw_noise_deg: float = 3.0  # the key's turn off the socket's at a reset
    # A reverse curriculum (`training_initial_data`; evaluation keeps the start above): this
    # share of training episodes starts with the tip at a height drawn uniformly from
    # [curriculum_low, curriculum_high] above the socket's top (m; in it where negative),
    # centred on its axis and pointing down, joints 1-6 moved by curriculum_joint_noise.
    curriculum_share: float = 0.0
    curriculum_low: float = -0.006
    curriculum_high: float = 0.02
    curriculum_joint_noise: float = 0.005  # rad
    approach_weight: float = 400.0
    angle_weight: float = 10.0
    alive_penalty: float = 1.0
    success_bonus: float = 1000.0
    contacts_per_world: int = 96

    def __post_init__(self):
        super().__post_init__()
        deepest = min(min(scales) for scales in SPLIT_SCALES.values()) * self.socket_depth
        for name in ("start_above_socket", "curriculum_low"):
            if getattr(self, name) <= self.lock_depth - deepest:
                raise ValueError(f"{name} must keep the tip above the lock's depth in the "
                                 f"shallowest socket (above {self.lock_depth - deepest:.4g} m)")
        if not 0.0 <= self.curriculum_share <= 1.0:
            raise ValueError(f"curriculum_share is a share of episodes, in [0, 1], not "
                             f"{self.curriculum_share}")
        if self.curriculum_high < self.curriculum_low:
            raise ValueError("curriculum_high must be at least curriculum_low")
        if self.key_contact_timeconst < 2 * self.timestep:
            raise ValueError("key_contact_timeconst must be at least 2 timesteps (MuJoCo "
                             f"raises a shorter one to {2 * self.timestep:g} s)")
        if not 0 < self.key_contact_dmin <= self.key_contact_dmax < 1:
            raise ValueError("key_contact_dmin and key_contact_dmax must satisfy "
                             "0 < dmin <= dmax < 1")
        if self.socket_clearance >= 2 / np.sqrt(3) - 1:
            raise ValueError("socket_clearance must stay below 0.155: a wider socket lets "
                             "the key's corners turn freely inside it")


def key_free_play_deg(clearance: float) -> float:
    """How far a regular hexagonal key turns in a hexagonal socket `clearance` wider across
    flats before its corners meet the walls: corner radius w / sqrt(3) against the socket's
    apothem (1 + clearance) w / 2."""
    return 30.0 - float(np.degrees(np.arccos((1 + clearance) * np.sqrt(3) / 2)))


def hexagon_boxes(across_flats: float, half_height: float, z: float,
                  radius_out: float = 0.0) -> list[tuple]:
    """(half sizes, centre, yaw) of boxes building a regular hexagonal prism of the given
    size, its flats' normals at 30 + 60 k deg: the union of the three rectangles joining
    opposite sides. With `radius_out` > 0, instead the six walls of that thickness round a
    hexagonal hole of that size."""
    apothem, side = across_flats / 2, across_flats / np.sqrt(3)
    if radius_out == 0.0:
        return [((side / 2, apothem, half_height), (0.0, 0.0, z), np.radians(60 * k))
                for k in range(3)]
    boxes = []
    for k in range(6):
        yaw = np.radians(30 + 60 * k)
        r = apothem + radius_out / 2
        boxes.append(((radius_out / 2, side / 2 + radius_out / np.sqrt(3), half_height),
                      (r * np.cos(yaw), r * np.sin(yaw), z), yaw))
    return boxes


def scene_spec(settings: HexScrewSettings, scale: float) -> mujoco.MjSpec:
    """The scene at size multiplier `scale` (tasks/franka/xmls/hexscrew.xml, its socket
    resized) with `settings`'s solver, lock friction and key, which the hand holds between
    fixed fingers (pictures only; the fingers come first in the hand, as the key's contacts
    depend on the geoms' numbering)."""
    c = settings
    spec = load_scene(panda.XMLS / "hexscrew.xml", c)
    spec.joint("screw").frictionloss = c.locked_friction
    depth = c.socket_depth * scale
    socket_width = c.key_width * scale * (1 + c.socket_clearance)
    floor_half = socket_width / 2 + c.wall_thickness * scale
    spec.geom("socket_floor").size = [floor_half, floor_half, FLOOR / 2]
    walls = hexagon_boxes(socket_width, depth / 2, FLOOR + depth / 2,
                          radius_out=c.wall_thickness * scale)
    for i, (size, pos, yaw) in enumerate(walls):
        wall = spec.geom(f"wall{i}")
        wall.size, wall.pos, wall.alt.euler = size, pos, [0.0, 0.0, yaw]
    solref = [c.key_contact_timeconst, 1.0]
    solimp = [c.key_contact_dmin, c.key_contact_dmax, 0.001, 0.5, 2.0]
    for name in ("socket_floor", "base", *(f"wall{i}" for i in range(len(walls)))):
        spec.geom(name).solref, spec.geom(name).solimp = solref, solimp
    hand, arm_class = spec.body("hand"), spec.find_default("panda")
    box = mujoco.mjtGeom.mjGEOM_BOX
    for side in (1.0, -1.0):
        hand.add_geom(default=arm_class, type=box, size=[0.01, 0.01, 0.025],
                      pos=[0.0, 0.02 * side, 0.085])
    key_half = c.key_length / 2
    for i, (size, pos, yaw) in enumerate(hexagon_boxes(c.key_width * scale, key_half,
                                                       KEY_TOP + key_half)):
        hand.add_geom(default=arm_class, name=f"key{i}", type=box, size=size, pos=pos,
                      quat=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], contype=2,
                      conaffinity=0, solref=solref, solimp=solimp, rgba=[0.2, 0.2, 0.25, 1.0])
    hand.add_site(default=arm_class, name="tip", pos=[0.0, 0.0, KEY_TOP + c.key_length],
                  size=[0.002, 0.005, 0.005])
    return spec


def mj_model(settings: HexScrewSettings, scale: float) -> mujoco.MjModel:
    """MuJoCo's model of the scene at size `scale` (for MJX, pictures and native physics)."""
    return scene_spec(settings, scale).compile()


def start_posture(model: mujoco.MjModel, socket_top: np.ndarray, height: float) -> np.ndarray:
    """The joint angles that hold the key's tip `height` above `socket_top`, pointing down,
    its x along the world's (the socket's flats)."""
    down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    return panda.solve_ik(model, socket_top + [0.0, 0.0, height], down)


class HexScrew(panda.PandaTask):
    """Franka Hex-Screw on the task contract.

    `step(state, action)` is EE-Space: action in [-1, 1]^6 is a delta pose (translation
    scaled by D_x, axis-angle rotation by D_R). `step_selection(state, order)` runs the
    controllers `order` of `CONTROLLERS` (appendix A.1), 3 indices, highest priority first.
    The tip frame's z axis points along the key; at a reset its x axis points along the
    world's x within `start_yaw_noise_deg`, matching the socket's flats.
    """

    CONTROLLERS = CONTROLLERS
    control_model_fields = ("dof_frictionloss",)  # the lock (`control_model`)

    def __init__(self, settings: HexScrewSettings, impl: str = "jax", max_envs: int = 1):
        self.settings = settings
        self.scales = tuple(s for split in SPLITS for s in SPLIT_SCALES[split])
        self._init_robot([mj_model(settings, s) for s in self.scales],
                         [split for split in SPLITS for _ in SPLIT_SCALES[split]], impl,
                         max_envs, shown=self.scales.index(1.0))
        m = self._mj_model
        screw_joint = m.joint("screw").id
        self._screw_dof = int(m.jnt_dofadr[screw_joint])
        self._screw_qpos = int(m.jnt_qposadr[screw_joint])
        # the screw's body sits on the base's top face; the floor is at one height for every size
        self._socket_floor = jnp.asarray(m.body("screw").pos + [0.0, 0.0, FLOOR], jnp.float32)
        depth = jnp.asarray(settings.socket_depth * np.asarray(self.scales), jnp.float32)
        self._socket_top = jnp.tile(self._socket_floor, (len(self.scales), 1)).at[:, 2].add(depth)
        self._start_postures = None if settings.start_above_socket == 0.0 else self._postures(
            [settings.start_above_socket])[:, 0]
        self._curriculum_postures = None if settings.curriculum_share == 0.0 else self._postures(
            [settings.curriculum_low, settings.curriculum_high])

    def _postures(self, heights) -> jax.Array:
        """(configurations, heights, 7): `start_posture` of each size at each height."""
        return jnp.asarray(np.array([[start_posture(model, np.asarray(top), h) for h in heights]
                                     for model, top in zip(self._mj_models, self._socket_top)]),
                           jnp.float32)

    # ---- Brax Env interface -------------------------------------------------------------
    @property
    def action_size(self) -> int:
        return 6

    @property
    def config_names(self) -> tuple[str, ...]:
        return tuple(f"x{s:g}" for s in self.scales)

    def initial_data(self, rng: jax.Array, config_id: jax.Array) -> tuple[mjx.Data, dict]:
        """The arm at its start posture (`start_posture`) with joints 1-6 moved by up to
        `start_joint_noise` and joint 7 turning the key to within `start_yaw_noise_deg` of
        the socket's flats. From a declared easier start, the tip is then brought back onto
        its point (`START_TIP_STEPS` Gauss-Newton steps on the tip's position), so the noise
        varies the arm's posture, not where the key starts: in the socket, a tip moved
        sideways by the noise (millimetres) would start inside the socket's walls."""
        return self._start(rng, config_id, None)

    def training_initial_data(self, rng: jax.Array, config_id: jax.Array
                              ) -> tuple[mjx.Data, dict]:
        """`initial_data`, but for a `curriculum_share` of episodes the tip starts at a
        height drawn uniformly from [curriculum_low, curriculum_high] above the socket's top,
        on its axis, the key pointing down (a reverse curriculum: starts nearer the goal,
        so that turning and inserting are met before the approach reaches them). The other
        episodes' starts are `initial_data`'s for the same `rng`."""
        c = self.settings
        if c.curriculum_share == 0.0:
            return self.initial_data(rng, config_id)
        share_key, height_key = jax.random.split(jax.random.fold_in(rng, CURRICULUM_STREAM))
        easier = jax.random.bernoulli(share_key, c.curriculum_share)
        fraction = jax.random.uniform(height_key, ())
        return self._start(rng, config_id, (easier, fraction))

    def _start(self, rng: jax.Array, config_id: jax.Array,
               curriculum: tuple[jax.Array, jax.Array] | None) -> tuple[mjx.Data, dict]:
        """`initial_data`, or where `curriculum` = (easier, fraction) has `easier`, the
        curriculum's start at `fraction` of the way from curriculum_low to curriculum_high
        (joint angles between the two heights' postures, then the tip brought onto its
        point)."""
        c = self.settings
        joint_key, yaw_key = jax.random.split(rng)
        noise = jax.random.uniform(joint_key, (panda.NUM_JOINTS,), minval=-1.0, maxval=1.0)
        noise = noise.at[6].set(0.0)
        start = (jnp.asarray(panda.HOME, jnp.float32) if self._start_postures is None
                 else self._start_postures[config_id])  # our start, or the easier one
        arm = start + c.start_joint_noise * noise
        model = self.model_for(config_id)

        def posed(arm):
            return mjx.kinematics(model, self._initial_data.replace(
                qpos=self._initial_data.qpos.at[self._arm_qpos].set(arm)))

        top = self._socket_top[config_id]
        point = top.at[2].add(c.start_above_socket)  # where the tip is brought back to
        placed = self._start_postures is not None  # whether it is (not at our start)
        if curriculum is not None:
            easier, fraction = curriculum
            low, high = self._curriculum_postures[config_id]
            arm = jnp.where(easier, low + fraction * (high - low)
                            + c.curriculum_joint_noise * noise, arm)
            height = c.curriculum_low + fraction * (c.curriculum_high - c.curriculum_low)
            point = jnp.where(easier, top.at[2].add(height), point)
            placed = easier | placed
        data = posed(arm)
        if self._start_postures is not None or curriculum is not None:
            for _ in range(START_TIP_STEPS):
                step = panda.position_step(self.tip_jacobian(data)[:3],
                                           point - data.site_xpos[self._tip_site])
                arm = arm + jnp.where(placed, step, 0.0)
                data = posed(arm)
        yaw = self.key_yaw(data)
        wanted = np.radians(c.start_yaw_noise_deg) * jax.random.uniform(
            yaw_key, (), minval=-1.0, maxval=1.0)
        joint7_up = data.xaxis[self._joint_ids[6], 2]  # near -1: the key points down
        arm = arm.at[6].add((wanted - yaw) / joint7_up)
        return mjx.forward(model, data.replace(qpos=data.qpos.at[self._arm_qpos].set(arm))), {}

    def step(self, state: State, action: jax.Array) -> State:
        """EE-Space step: aim at the tip's pose + action * (D_x, D_R) for T control steps."""
        position, quat = self.ee_space_target(state.pipeline_state, jnp.clip(action, -1.0, 1.0))
        return self.advance(state, lambda data, slots: (
            self.pose_delta(data, position, quat), slots))

    # ---- controllers ---------------------------------------------------------------------
    def controller_bank(self, data: mjx.Data, config_id: jax.Array,
                        ee: ctrl.EndEffectorState) -> ctrl.ControllerBank:
        """The appendix A.1 controllers in `CONTROLLERS` order (z up: the paper's y)."""
        c = self.settings
        up = e_z = jnp.array([0.0, 0.0, 1.0])
        e_x = jnp.array([1.0, 0.0, 0.0])
        x_g = self._socket_top[config_id] + c.approach_height * up
        d_r, turn = np.radians(c.rotation_cap_deg), np.radians(c.turn_deg)
        return self.with_distractors([
            ctrl.null(),
            ctrl.position_along_axis(x_g, up, c.position_gain, c.position_cap),
            ctrl.position_along_error(x_g, ee.position, c.position_gain, c.position_cap),
            ctrl.no_movement_along_axis(up, ee.position, c.position_gain, c.position_cap),
            ctrl.force_along_axis(c.force_target, -up, c.force_gain, c.force_cap,
                                  c.force_integral_gain),
            ctrl.rotation_align(-up, e_z, 1.0, d_r),  # the key (tip z) points down
            ctrl.rotation_align(jnp.array([np.cos(turn), np.sin(turn), 0.0]), e_x, 1.0, d_r),
            ctrl.rotation_align(jnp.array([np.cos(turn), -np.sin(turn), 0.0]), e_x, 1.0, d_r),
        ])

    def controller_index(self, name: str) -> int:
        return CONTROLLERS.index(name)

    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection: above the screw, vertical (pos-error, keep-vertical);
        centred within 0.3 mm, press the key in (force-down, pos-error, keep-vertical) and
        go on pressing while within 1.5 mm of the axis, inside the socket or coming down
        to it; back to the approach where the key sits on the socket's rim, until centred
        again (a key lifted off the rim is rising, so it does not fall straight back onto
        the rim); once the screw is free, turn it clockwise while pressing (force-down,
        keep-vertical, rotate-cw), and press without turning within a degree of its
        target."""
        data, config_id = state.pipeline_state, state.info["config"]
        ee = self.end_effector(data)
        i = self.controller_index
        top = self._socket_top[config_id]
        offset = geometry.safe_norm(ee.position[:2] - top[:2])
        approach = jnp.array([i("pos-error"), i("keep-vertical"), i("null")])
        insert = jnp.array([i("force-down"), i("pos-error"), i("keep-vertical")])
        turn = jnp.array([i("force-down"), i("keep-vertical"), i("rotate-cw")])
        hold = jnp.array([i("force-down"), i("keep-vertical"), i("null")])
        inserted = self.lock_conditions(data, ee).all()
        on_rim = (-ee.force[2] > 5.0) & (ee.position[2] > top[2] - 0.002)
        ready = (offset < 3e-4) & (state.metrics["tilt"] < np.radians(2.0)) & ~on_rim
        rising = (self.tip_jacobian(data)[2] @ data.qvel[self._arm_dofs]) > 0.0
        inside = ee.position[2] < top[2]
        descending = ((ee.position[2] < top[2] + 0.01) & (offset < 0.0015) & ~on_rim
                      & (inside | ~rising))
        near = state.metrics["screw_angle_error"] < np.radians(1.0)
        return jnp.where(inserted, jnp.where(near, hold, turn),
                         jnp.where(ready | descending, insert, approach))

    # ---- physics: the lock -------------------------------------------------------------
    def lock_conditions(self, data: mjx.Data, ee: ctrl.EndEffectorState | None = None
                        ) -> jax.Array:
        """(axial push > lock_force, tip within lock_depth of the floor, tip within
        lock_offset of the axis): all three free the screw. The floor is at one height for
        every size (the socket's depth grows upward)."""
        c = self.settings
        ee = self.end_effector(data) if ee is None else ee
        floor = self._socket_floor
        tip = ee.position
        return jnp.stack([-ee.force[2] > c.lock_force,
                          tip[2] - floor[2] < c.lock_depth,
                          geometry.safe_norm(tip[:2] - floor[:2]) < c.lock_offset])

    def control_model(self, model: mjx.Model, data: mjx.Data, config_id: jax.Array
                      ) -> mjx.Model:
        """`model` with the screw held or free, as the lock's conditions in `data` say."""
        c = self.settings
        free = self.lock_conditions(data).all()
        friction = jnp.where(free, c.free_friction, c.locked_friction)
        return model.replace(dof_frictionloss=model.dof_frictionloss.at[self._screw_dof].set(
            friction))

    # ---- rewards and observations ------------------------------------------------------
    def screw_angle(self, data: mjx.Data) -> jax.Array:
        return data.qpos[self._screw_qpos]

    def screw_angle_error(self, data: mjx.Data) -> jax.Array:
        return jnp.abs(self.screw_angle(data) - np.radians(self.settings.screw_target_deg))

    def key_yaw(self, data: mjx.Data) -> jax.Array:
        """The angle about +z of the tip frame's x axis."""
        x_axis = data.site_xmat[self._tip_site].reshape(3, 3)[:, 0]
        return geometry.safe_atan2(x_axis[1], x_axis[0], geometry.safe_norm(x_axis[:2]) > 0)

    def metrics(self, data: mjx.Data, config_id, ee: ctrl.EndEffectorState) -> dict:
        """Appendix B.3's progress terms (phi_d: tip to socket floor; phi_theta), the key's
        tilt rho, the screw's angle and success."""
        c = self.settings
        tip = data.site_xpos[self._tip_site]
        tilt = jnp.arccos(jnp.clip(-data.site_xmat[self._tip_site].reshape(3, 3)[2, 2], -1.0, 1.0))
        angle_error = self.screw_angle_error(data)
        return {"approach_distance": jnp.linalg.norm(tip - self._socket_floor),
                "screw_angle_error": angle_error, "tilt": tilt,
                "screw_angle": self.screw_angle(data),
                "success": (angle_error < np.radians(c.success_angle_deg)).astype(jnp.float32)}

    def reward(self, previous: dict, metrics: dict) -> jax.Array:
        """Appendix B.3: progress toward the floor and the target angle, the tilt and alive
        penalties and the success bonus."""
        c = self.settings
        return (c.approach_weight * (previous["approach_distance"] - metrics["approach_distance"])
                + c.angle_weight * (previous["screw_angle_error"] - metrics["screw_angle_error"])
                - metrics["tilt"] - c.alive_penalty + c.success_bonus * metrics["success"])

    def observe(self, data: mjx.Data, config_id, metrics: dict,
                ee: ctrl.EndEffectorState) -> jax.Array:
        """Appendix B.3: joint angles, the tip's position and quaternion, the contact force
        on the tool (in units of f_d) and the screw's position, all in the base's frame (the
        world's). The Hex-Screw robot holds its key fixed, so no gripper width."""
        return jnp.concatenate([self.arm_qpos(data), ee.position, data.xquat[self._hand],
                                ee.force / self.settings.force_target,
                                self._socket_top[config_id]])

    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        return (("angle", 7), ("position", 3), ("quaternion", 4), ("force", 3),
                ("position", 3))


def _make(split="train", impl="jax", max_envs=1, **overrides) -> HexScrew:
    return HexScrew(HexScrewSettings(split=split, **overrides), impl, max_envs)


# Table 5's Hex-Screw column; the original's repeat rule (a -0.1 penalty). The presets'
# sizes are ours: on a CPU an env step costs 20 physics steps of a 7-link arm, so the CPU
# preset is a smoke run (400 env steps a seed, one evaluation episode per size). The GPU
# preset takes Door's learning settings (value loss unclipped, clip decayed per update), the
# policy's and value's gradients clipped apart (after the first 1000-point successes the
# value's gradient would otherwise shrink the policy's below Adam's epsilon), and a budget
# one H100 trains in about 15 minutes under JAX physics (35k env steps/s).
TASKS = (
    TaskSpec("hexscrew", make=_make, settings=HexScrewSettings,
             paper_ppo=dict(num_steps=450, vf_coef=0.5, num_minibatches=30,
                            time_limit="terminal", repeats="penalty", repeat_penalty=0.1),
             gpu_preset=dict(num_envs=512, num_steps=100, num_minibatches=64,
                             total_env_steps=3_072_000, value_clip="off",
                             clip_decay_every="update", grad_clip="apart"),
             cpu_preset=dict(num_envs=8, num_steps=25, num_minibatches=5,
                             total_env_steps=400, eval_episodes=1),
             gpu_preset_tuning="Door's settings, and gradients clipped apart: one seed on "
             "a CPU from the in-socket start stalled after its first successes with one "
             "clip (value loss 1e3, KL 1e-5) and learnt with two",
             # ours: four times the GPU preset's env steps a seed, about 6 % of the
             # original's 2e8, for 3-Exp-Single from our start without the curriculum
             variants={"long": dict(total_env_steps="12288000")},
             bank_variants=panda.bank_variants(
                 spare=("rotate-ccw", "no-vertical-move"),
                 duplicated=("pos-error", "force-down", "keep-vertical", "rotate-cw"))),
)
