"""What Block Fit and Block Push share in MJX (paper section 4, appendices A.1, B.1-B.2).

The world is a table seen from above (z up). The robot is a square block on joints
(slide x, slide y, hinge z) driven by task-space impedance (objctrl.impedance) toward the
composed delta target; walls are static boxes whose geometry is per-env data gathered from
the split's layouts by configuration id, so one compiled program steps every
configuration. Block Push adds a smaller block that slides on the table with friction and
falls (ending the episode) when its centre, or the robot's, passes the ledge.

The contact wrench on the robot is read from the simulation: the constraint force on the
robot's own three world-aligned dofs (`qfrc_constraint`), which for this joint layout is
exactly the net contact force and torque on the block. It is available under every MJX
implementation. `EndEffectorState.force` is the force the robot exerts (its negative), so
a force controller with f_d = 10 along -v pushes into a wall with normal v.

One policy step runs T control steps; each control step rebuilds the controller bank from
the state, composes the selection (or, for EE-Space, aims at the pose chosen at the policy
step), and holds the resulting torques for `substeps` physics steps.
"""

from __future__ import annotations

import abc
import dataclasses
from pathlib import Path
from typing import Callable, ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from objctrl import controllers as ctrl
from objctrl import geometry, impedance
from tasks import physics
from tasks.bank import BankVariant
from tasks.base import ControlledTask, ControlSettings, check_split, load_scene
from tasks.block import layouts as block_layouts
from tasks.block.layouts import WALL_HALF_THICKNESS, ROBOT_HALF_SIZE, wrap_angle

FIT_CONTROLLERS = ("pos-normal", "pos-error", "force-normal", "rot-x-normal", "rot-y-normal")
XMLS = Path(__file__).parent / "xmls"
# Model fields of a configuration's walls (geoms 0..W-1) and their `_wall_geometry` keys.
WALL_GEOM_FIELDS = {"geom_pos": "mid", "geom_quat": "quat", "geom_size": "size",
                    "geom_rbound": "rbound"}


@dataclasses.dataclass(frozen=True)
class BlockSettings(ControlSettings):
    """A block task's physics, controllers and rewards; defaults are Block Fit's.

    Controller gains and caps are the paper's Table 3, K_S and T its Table 4, except the
    force gains: Table 3's K_f = 1, K_I = 0 closes a force loop of gain K_S K_f = 1000
    around MJX's stiff contact, which bounces the block off the wall. The block uses the
    integral form the paper adds for the Franka: K_f = 2e-4 m/N (0.2 / K_S) and K_I = 1e-4
    (the paper's Franka value), which holds 10 +- 0.5 N (tests/test_block.py). Episode
    length (not in the paper): Fit 12 policy steps (2.4 s), enough for the scripted policy
    from the farthest start and short enough that the choice of controllers matters; Push
    60 (12 s) covers the scripted policy's five phases.
    """

    positive_fields: ClassVar[tuple[str, ...]] = ("robot_mass",)

    timestep: float = 0.01
    episode_length: int = 12
    solver_iterations: int = 8  # 4 let a block pushed at D_x into a slot wall escape
    rotation_stiffness: float = 200.0  # N m/rad: enough torque to turn against wall contact
    position_cap: float = 1.0  # D_x (m)
    force_cap: float = 0.5  # D_f
    rotation_cap_deg: float = 90.0  # D_R
    force_gain: float = 2e-4  # K_f (see above)
    contacts_per_world: int = 24  # 8 per touching box pair
    robot_mass: float = 10.0  # K_D is critical for the mass
    friction: float = 0.2  # sliding friction of every contact
    force_target: float = 10.0  # f_d (appendix A.1)
    success_distance: float = 0.16
    success_angle_deg: float = 5.0
    success_bonus: float = 1000.0
    alive_penalty: float = 0.1
    # Whether the observation lists the walls' corners and centres (appendix B). Off, its
    # size no longer follows the number of walls, and the walls reach a policy only
    # through its controllers (3-Exp-Features' rows).
    observe_walls: bool = True
    # One of `layouts.WALL_EDITS` made to every configuration's walls: a bank variant of
    # one wall more or fewer (tasks.bank; "" our layouts as they are).
    wall_edit: str = ""
    # "DX,DY,DEG": every configuration moved rigidly in the world (`layouts.parse_motion`),
    # the same task elsewhere: an evaluation of whether a policy reads the walls.
    layout_motion: str = ""

    def __post_init__(self):
        super().__post_init__()
        block_layouts.check_wall_edit(self.wall_edit)
        block_layouts.parse_motion(self.layout_motion)


def scene_spec(name: str, settings: BlockSettings, walls: int, boxes: tuple | None = None
               ) -> mujoco.MjSpec:
    """Task `name`'s scene (tasks/block/xmls/<name>.xml) with `settings`'s timestep, solver,
    friction and robot mass, and `walls` wall boxes as the world body's first geoms. The
    walls are placed per env in the MJX model (`BlockEnv.model_for`); `boxes`, one
    configuration's (centres, quaternions, half sizes), builds them in place for MuJoCo's
    own model."""
    spec = load_scene(XMLS / f"{name}.xml", settings)
    robot = spec.geom("robot")
    robot.size, robot.mass = [ROBOT_HALF_SIZE, ROBOT_HALF_SIZE, 0.1], settings.robot_mass
    placeholder = ([(0, 0, 0)] * walls, [(1, 0, 0, 0)] * walls,
                   [(1, WALL_HALF_THICKNESS, 0.1)] * walls)
    for i, (mid, quat, size) in enumerate(zip(*(boxes or placeholder))):
        spec.worldbody.add_geom(name=f"wall{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size,
                                pos=mid, quat=quat, rgba=[0.5, 0.5, 0.5, 1.0])
    for geom in spec.geoms:
        geom.friction = [settings.friction, 0.005, 0.0001]
    return spec


class BlockEnv(ControlledTask):
    """What Block Fit and Block Push share: the task contract over a block among walls;
    `BlockFit` and `BlockPush` supply their goal, metrics, reward's progress terms, scripted
    policy and extra bodies and controllers.

    `step(state, action)` is EE-Space: action in [-1, 1]^3 is a delta pose (x, y, yaw)
    scaled by D_x and D_R. `step_selection(state, order)` runs the controllers `order`
    (3 bank indices, highest priority first). The bank's index layout is
    `controller_names`: index 0 is the null controller, then one block of W per kind.

    `impl` picks MJX's physics implementation (`tasks.physics`); under "warp", `max_envs` is
    the most envs any one program steps together, which sizes Warp's contact room. A
    subclass names its configurations' file (`LAYOUTS`, tasks/block/configurations/).
    """

    LAYOUTS: ClassVar[str]

    def __init__(self, settings: BlockSettings, impl: str = "jax", max_envs: int = 1):
        self.settings = settings
        self.impl = impl
        # every split: one program serves all
        self.layouts = block_layouts.load(self.LAYOUTS, settings.wall_edit,
                                          settings.layout_motion)
        self.config_ids = self.split_ids(settings.split)
        self.num_walls = self.layouts.walls
        self._mj_model = self.scene(self.num_walls).compile()
        self._mjx_model, self._initial_data = physics.put(self._mj_model, impl, max_envs,
                                                          settings.contacts_per_world)
        self._robot_dofs = slice(0, 3)
        self.controller_names = ("null",) + tuple(
            f"{k}[{w}]" for k in self.WALL_CONTROLLERS for w in range(self.num_walls)
        ) + self.OTHER_CONTROLLERS
        inertia = self._mj_model.body_inertia[self._mj_model.body("robot").id, 2]
        self._gains = impedance.critically_damped_gains(
            settings.stiffness, settings.rotation_stiffness, settings.robot_mass, inertia)
        self._walls = self._wall_geometry()
        self._jacobian = impedance.planar_jacobian()

    # ---- Brax Env interface -------------------------------------------------------------
    @property
    def action_size(self) -> int:
        return 3

    @property
    def config_names(self) -> tuple[str, ...]:
        return self.layouts.names

    def split_ids(self, split: str) -> np.ndarray:
        """Configuration ids (indices into `layouts`) of "train", "test-small" or "test-large"."""
        check_split(split)
        return np.array([i for i, s in enumerate(self.layouts.splits) if s == split])

    def initial_data(self, rng: jax.Array, config_id: jax.Array) -> tuple[mjx.Data, dict]:
        """The robot (and any other body) at a random pose of configuration `config_id`'s
        start region (an index into `layouts`, any split)."""
        robot_key, other_key = jax.random.split(rng)
        robot = self._sample_pose(robot_key, self.layouts.robot_start, config_id)
        qpos = jnp.concatenate([robot, self.other_start(other_key, config_id)])
        return mjx.forward(self.model_for(config_id), self._place_walls(
            self._initial_data.replace(qpos=qpos), config_id)), {}

    def step(self, state: State, action: jax.Array) -> State:
        """EE-Space step: aim at current pose + action * (D_x, D_x, D_R) for T control steps."""
        action = jnp.clip(action, -1.0, 1.0)
        scale = jnp.array([self.settings.position_cap] * 2 + [np.radians(self.settings.rotation_cap_deg)])
        target = state.pipeline_state.qpos[self._robot_dofs] + action * scale

        def delta(data, slots):
            error = target - data.qpos[self._robot_dofs]
            return jnp.array([error[0], error[1], 0.0, 0.0, 0.0, error[2]]), slots

        return self.advance(state, delta)

    def robot_torques(self, data: mjx.Data, delta6: jax.Array) -> jax.Array:
        """Task-space impedance torques on the robot's joints toward `delta6` (section 3.1)."""
        return impedance.joint_torques(self._jacobian, data.qvel[self._robot_dofs], delta6,
                                       self._gains, data.qfrc_bias[self._robot_dofs])

    def apply_torques(self, data: mjx.Data, tau: jax.Array) -> mjx.Data:
        return data.replace(qfrc_applied=data.qfrc_applied.at[self._robot_dofs].set(tau))

    # ---- controllers ---------------------------------------------------------------------
    def end_effector(self, data: mjx.Data) -> ctrl.EndEffectorState:
        """The robot block as the end-effector: pose, and the force it exerts on the world."""
        x, y, yaw = data.qpos[0], data.qpos[1], data.qpos[2]
        contact = data.qfrc_constraint[self._robot_dofs]
        return ctrl.EndEffectorState(position=jnp.array([x, y, 0.0]),
                                     rotation=geometry.planar_rotation(yaw),
                                     force=-jnp.array([contact[0], contact[1], 0.0]),
                                     turnable=jnp.diag(jnp.array([0.0, 0.0, 1.0])))

    def controller_bank(self, data: mjx.Data, config_id: jax.Array,
                        ee: ctrl.EndEffectorState) -> ctrl.ControllerBank:
        """The appendix A.1 controllers of every wall, then the task's others, in
        `controller_names` order."""
        c = self.settings
        mids, normals = self._walls["mid"][config_id], self._walls["normal"][config_id]
        x_c = ee.position
        e_x, e_y = jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0])
        d_r = np.radians(c.rotation_cap_deg)
        banks = [
            ctrl.null(),
            ctrl.position_along_axis(mids, normals, c.position_gain, c.position_cap),
            ctrl.position_along_error(mids, x_c, c.position_gain, c.position_cap),
            ctrl.force_along_axis(jnp.full(self.num_walls, c.force_target), -normals,
                                  c.force_gain, c.force_cap, c.force_integral_gain),
            ctrl.rotation_align(normals, e_x, 1.0, d_r),
            ctrl.rotation_align(normals, e_y, 1.0, d_r),
        ]
        return ctrl.concatenate(banks + self.other_controllers(data, config_id, ee))

    def plot_path(self, axes, qpos: np.ndarray, config_id: int) -> None:
        """The walls, the goal and the path of each body of an episode's qpos (T+1, nq) on
        matplotlib `axes`, every few policy steps numbered (experiments.pictures.rollout)."""
        corners, end = self.layouts.corners[config_id], len(qpos) - 1
        axes.plot(corners[:, 0], corners[:, 1], color="0.3", lw=4, solid_capstyle="round")
        poses = qpos.reshape(len(qpos), -1, 3)  # the robot, then the pushed block
        for body, color in enumerate(("green", "red")[:poses.shape[1]]):
            axes.plot(poses[:, body, 0], poses[:, body, 1], "o-", color=color, ms=3)
        for t in range(0, end + 1, max(1, end // 12)):
            axes.annotate(str(t), poses[t, 0, :2], fontsize=7)
        goal = self.layouts.goal[config_id]
        axes.plot(goal[0], goal[1], "*", color="orange", ms=14)
        axes.set_aspect("equal")

    def plot_configuration(self, axes, config_id: int) -> None:
        """Configuration `config_id` on matplotlib `axes`: the wall chain (grey), the robot's
        start region (green, and `other_start_region`'s), the goal
        (experiments.pictures.figures)."""
        layouts = self.layouts
        corners = layouts.corners[config_id]
        axes.plot(corners[:, 0], corners[:, 1], color="0.3", lw=4, solid_capstyle="round")
        regions = [(layouts.robot_start[config_id], "green", "robot start")]
        for box, color, label in regions + self.other_start_regions(config_id):
            (x0, y0, _), (x1, y1, _) = box
            region = block_layouts.to_world(
                np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]),
                layouts.rotation[config_id], layouts.offset[config_id])
            axes.fill(region[:, 0], region[:, 1], color=color, alpha=0.25, label=label)
        goal = layouts.goal[config_id]
        axes.plot(goal[0], goal[1], "*", color="orange", ms=14, label="goal")

    def other_start_regions(self, config_id: int) -> list:
        """(layout-frame box, colour, label) of the other bodies' start regions."""
        return []

    def render_camera(self, config_id: int) -> tuple:
        """(lookat, distance, elevation, azimuth) of a top-down view of configuration
        `config_id`, for MuJoCo's renderer."""
        return (*self.layouts.corners[config_id].mean(0), 0.0), 3.2, -90.0, 90.0

    def controller_index(self, kind: str, wall: int | None = None) -> int:
        """Bank index of controller `kind` (a name of `controller_names`) of `wall`."""
        return self.controller_names.index(kind if wall is None else f"{kind}[{wall}]")

    def to_layout_frame(self, xy: jax.Array, config_id: jax.Array) -> jax.Array:
        """World x, y in the layout frame of configuration `config_id`."""
        return block_layouts.to_layout(xy, jnp.asarray(self.layouts.rotation)[config_id],
                                       jnp.asarray(self.layouts.offset)[config_id])

    def model_for(self, config_id: jax.Array) -> mjx.Model:
        """The MJX model with configuration `config_id`'s walls (geoms 0..W-1)."""
        m, w = self._mjx_model, slice(0, self.num_walls)
        return m.replace(**{field: getattr(m, field).at[w].set(self._walls[key][config_id])
                            for field, key in WALL_GEOM_FIELDS.items()})

    def _place_walls(self, data: mjx.Data, config_id: jax.Array) -> mjx.Data:
        """`data` with configuration `config_id`'s wall poses. MJX's JAX implementation
        recomputes every geom's pose from the model (`model_for`) at each step; MuJoCo Warp
        keeps the poses of the world body's (static) geoms from the data it was given."""
        w = slice(0, self.num_walls)
        return data.replace(geom_xpos=data.geom_xpos.at[w].set(self._walls["mid"][config_id]),
                            geom_xmat=data.geom_xmat.at[w].set(self._walls["xmat"][config_id]))

    def mj_model_for(self, config_id: int) -> mujoco.MjModel:
        """MuJoCo's own model with configuration `config_id`'s walls built in (MuJoCo fixes
        the world body's geom poses when it compiles), for rendering and native physics."""
        boxes = tuple(np.asarray(self._walls[key][config_id]) for key in ("mid", "quat", "size"))
        return self.scene(self.num_walls, boxes).compile()

    # ---- internals ------------------------------------------------------------------------
    def _wall_geometry(self) -> dict:
        corners = self.layouts.corners
        mid, direction, normal, length = block_layouts.wall_frames(corners)
        z = lambda a: np.concatenate([a, np.zeros(a.shape[:-1] + (1,), a.dtype)], -1)
        yaw = np.arctan2(direction[..., 1], direction[..., 0])
        quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)
        size = np.stack([length / 2 + WALL_HALF_THICKNESS,
                         np.full_like(length, WALL_HALF_THICKNESS), np.full_like(length, 0.1)], -1)
        to_jnp = lambda a: jnp.asarray(a, jnp.float32)
        return {"mid": to_jnp(z(mid)), "direction": to_jnp(z(direction)),
                "normal": to_jnp(z(normal)), "corner": to_jnp(z(corners[:, :-1])),
                "quat": to_jnp(quat), "xmat": to_jnp(jax.vmap(jax.vmap(
                    geometry.planar_rotation))(jnp.asarray(yaw))),
                "size": to_jnp(size),
                "rbound": to_jnp(np.linalg.norm(size, axis=-1))}

    def _sample_pose(self, rng, boxes, config_id):
        """A pose drawn uniformly from configuration `config_id`'s layout-frame box
        `boxes[config_id]` ([low, high] of x, y, yaw), in the world."""
        low, high = jnp.asarray(boxes)[config_id]
        local = jax.random.uniform(rng, (3,), minval=low, maxval=high)
        angle = jnp.asarray(self.layouts.rotation)[config_id]
        xy = block_layouts.to_world(local[:2], angle, jnp.asarray(self.layouts.offset)[config_id])
        return jnp.append(xy, local[2] + angle)

    def reward(self, previous: dict, metrics: dict) -> jax.Array:
        """Appendix B.1-B.2: the progress terms, the alive penalty and the success bonus."""
        c = self.settings
        return (self.progress(previous, metrics) - c.alive_penalty
                + c.success_bonus * metrics["success"])

    def observe(self, data: mjx.Data, config_id, metrics: dict,
                ee: ctrl.EndEffectorState) -> jax.Array:
        """Appendix B: robot pose, contact force on it, wall corners and centres (where
        `observe_walls`), then the task's own terms (`other_observations`)."""
        robot = data.qpos[:3].at[2].set(wrap_angle(data.qpos[2]))
        force = data.qfrc_constraint[:2] / self.settings.force_target
        walls = [jnp.asarray(self.layouts.corners)[config_id].ravel(),
                 self._walls["mid"][config_id][:, :2].ravel()]
        return jnp.concatenate([robot, force] + (walls if self.settings.observe_walls else [])
                               + self.other_observations(data))

    @property
    def robot_dofs(self) -> np.ndarray:
        """The block's x, y and yaw, driven by applied forces (no actuators)."""
        return np.arange(3)

    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        """`observe`'s segments: the robot's position and yaw, the contact force, the walls'
        corners and centres (where observed), then the task's own."""
        walls = self.num_walls
        own = (("position", 2), ("angle", 1), ("force", 2))
        seen = (("position", 2 * (walls + 1)), ("position", 2 * walls))
        return own + (seen if self.settings.observe_walls else ()) + self.other_observation_layout()

    @property
    def observed_force_per_newton(self) -> float:
        """The observation reads the contact force on the block, -f_c, in units of f_d."""
        return -1.0 / self.settings.force_target

    # ---- what Block Fit and Block Push each supply ---------------------------------------
    WALL_CONTROLLERS: tuple[str, ...] = FIT_CONTROLLERS  # one of each per wall
    OTHER_CONTROLLERS: tuple[str, ...] = ()  # after the walls' blocks

    def scene(self, walls: int, boxes: tuple | None = None) -> mujoco.MjSpec:
        """The task's scene (`scene_spec`) with its own bodies' settings applied."""
        return scene_spec(self.LAYOUTS, self.settings, walls, boxes)

    def other_start(self, rng, config_id) -> jax.Array:
        """qpos of those bodies at a reset."""
        return jnp.zeros(0)

    def other_controllers(self, data, config_id, ee) -> list:
        """Banks of the controllers after the walls' (`OTHER_CONTROLLERS`)."""
        return []

    def other_observations(self, data) -> list:
        return []

    def other_observation_layout(self) -> tuple[tuple[str, int], ...]:
        """`other_observations`' segments (`observation_layout`)."""
        return ()

    @abc.abstractmethod
    def progress(self, previous: dict, metrics: dict) -> jax.Array:
        """The reward's progress terms between two steps' metrics (appendix B)."""


def wall_variants() -> dict:
    """A block task's bank variants of one wall more or fewer (`layouts.WALL_EDITS`), its
    bank growing or shrinking by one wall's controllers. A policy takes them only if it
    does not observe the walls (`observe_walls=False`), whose count sets the observation's
    size."""
    return {edit: BankVariant({"wall_edit": edit}) for edit in block_layouts.WALL_EDITS if edit}


def maker(task: type, settings: Callable[..., BlockSettings]) -> Callable[..., BlockEnv]:
    """make(split, impl, max_envs, **overrides) of block task class `task` with `settings`."""
    return lambda split="train", impl="jax", max_envs=1, **overrides: task(
        settings(split=split, **overrides), impl, max_envs)
