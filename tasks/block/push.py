"""Block Push (paper section 4, appendix B.2): push a smaller block into the stop-wall
corner without either block passing the ledge, among the walls of
tasks/block/configurations/blockpush.json. The pushed block slides on the table with
friction (tasks/block/xmls/blockpush.xml).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State
from mujoco import mjx

from objctrl import controllers as ctrl
from tasks import TaskSpec
from tasks.bank import size_variants
from tasks.block.base import FIT_CONTROLLERS, BlockSettings, BlockEnv, maker, wall_variants
from tasks.block.layouts import (LAYOUT_DIR, PUSHED_HALF_SIZE, ROBOT_HALF_SIZE,
                                 WALL_HALF_THICKNESS, wrap_angle)

STOP_WALL, TOP_WALL, VERTICAL_WALL = 0, 1, 2  # wall numbers of the chain (tasks/block/layouts.py)


@dataclasses.dataclass(frozen=True)
class BlockPushSettings(BlockSettings):
    """Block Push: Table 3's D_x = 0.5, D_f = 0.1, D_R = 120 deg; appendix B.2 rewards. At
    12 solver iterations MJX's JAX solver converges on the contact states that decide a
    push (experiments/results/notes/framework.md, "History moved from the README")."""

    positive_fields: ClassVar[tuple[str, ...]] = ("robot_mass", "pushed_mass")

    episode_length: int = 60
    position_cap: float = 0.5
    force_cap: float = 0.1
    rotation_cap_deg: float = 120.0
    success_distance: float = 0.05
    success_bonus: float = 200.0
    contacts_per_world: int = 48
    solver_iterations: int = 12
    pushed_mass: float = 1.0
    pushed_friction: float = 5.0  # table friction on the pushed block (N, N m)


class BlockPush(BlockEnv):
    """Block Push (appendix B.2): push the smaller block into the stop-wall corner without
    either block passing the ledge."""

    LAYOUTS = "blockpush"
    WALL_CONTROLLERS = FIT_CONTROLLERS + ("pos-side", "curl-corner")
    OTHER_CONTROLLERS = ("pos-toward-pushed",)

    def scene(self, walls: int, boxes: tuple | None = None) -> mujoco.MjSpec:
        """The scene with the pushed block's mass and table friction (its yaw's over the
        block's half size)."""
        spec, c = super().scene(walls, boxes), self.settings
        pushed = spec.geom("pushed")
        pushed.size, pushed.mass = [PUSHED_HALF_SIZE, PUSHED_HALF_SIZE, 0.08], c.pushed_mass
        for joint, friction in (("px", c.pushed_friction), ("py", c.pushed_friction),
                                ("pyaw", c.pushed_friction * PUSHED_HALF_SIZE)):
            spec.joint(joint).frictionloss = friction
        return spec

    def other_start(self, rng, config_id) -> jax.Array:
        return self._sample_pose(rng, self.layouts.pushed_start, config_id)

    def other_start_regions(self, config_id: int) -> list:
        return [(self.layouts.pushed_start[config_id], "red", "pushed start")]

    def other_controllers(self, data, config_id, ee) -> list:
        c = self.settings
        corners, directions = self._walls["corner"][config_id], self._walls["direction"][config_id]
        side = -directions  # along the wall toward its first corner (appendix A.1)
        return [
            ctrl.position_along_axis(corners, side, c.position_gain, c.position_cap),
            ctrl.curl(corners, jnp.array([0.0, 0.0, 1.0]), side, ee.position, c.position_gain,
                      c.position_cap),
            ctrl.position_along_error(self.pushed_pose(data)[None, :3].at[:, 2].set(0.0),
                                      ee.position, c.position_gain, c.position_cap),
        ]

    def other_observations(self, data) -> list:
        pushed = self.pushed_pose(data)
        return [pushed.at[2].set(wrap_angle(pushed[2]))]

    def other_observation_layout(self) -> tuple[tuple[str, int], ...]:
        return (("position", 2), ("angle", 1))

    def pushed_pose(self, data: mjx.Data) -> jax.Array:
        return data.qpos[3:6]

    def metrics(self, data, config_id, ee) -> dict:
        """Appendix B.2's progress terms (the pushed block to the goal, the robot to the
        pushed block), success and failure (either block past the ledge)."""
        goal, robot, c = jnp.asarray(self.layouts.goal)[config_id], data.qpos[:3], self.settings
        pushed = self.pushed_pose(data)
        distance = jnp.linalg.norm(pushed[:2] - goal[:2])
        ledge = jnp.asarray(self.layouts.ledge)[config_id]
        fell = ((self.to_layout_frame(pushed, config_id)[0] > ledge)
                | (self.to_layout_frame(robot, config_id)[0] > ledge))
        return {"goal_distance": distance, "goal_angle": jnp.float32(0.0),
                "success": (distance < c.success_distance).astype(jnp.float32),
                "failure": fell.astype(jnp.float32),
                "robot_to_pushed": jnp.linalg.norm(robot[:2] - pushed[:2])}

    def progress(self, previous: dict, metrics: dict) -> jax.Array:
        return (10.0 * (previous["goal_distance"] - metrics["goal_distance"])
                + 10.0 * (previous["robot_to_pushed"] - metrics["robot_to_pushed"]))

    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection, proof the task is solvable with its controllers: in the
        layout frame, one rule per phase chosen from the state:

        1. below the pushed block, off the vertical wall: force into the wall (move onto it);
        2. on the wall, block below the top corner: force into the wall and position up along
           it, which lifts the block past the corner (the robot stops at corner height);
        3. block lifted, robot under it: hold corner height along the wall, and in that
           nullspace curl around the stop wall's top corner (which here moves right) until
           the robot is clear of the block;
        4. then curl around the top corner, attracted toward the block in the curl's
           nullspace: the robot's face sweeps the block over the top wall;
        5. block over the top wall: from above it, attract toward the block (pushing it down
           onto the top wall and left); level with it, hold onto the top wall and position
           along it into the stop-wall corner, the goal; if the block reached the stop wall
           above the goal, rise along the stop wall to get above it (or to its top corner).
        """
        data, config_id = state.pipeline_state, state.info["config"]
        robot = self.to_layout_frame(data.qpos[:2], config_id)
        pushed = self.to_layout_frame(data.qpos[3:5], config_id)
        corners = jnp.asarray(self.layouts.corners)[config_id]
        corner = self.to_layout_frame(corners[VERTICAL_WALL], config_id)
        foot = self.to_layout_frame(corners[VERTICAL_WALL + 1], config_id)
        wall_x = corner[0] + (robot[1] - corner[1]) * (foot[0] - corner[0]) / (foot[1] - corner[1])
        lifted = pushed[1] > corner[1] + 0.15  # the block's bottom clears the top wall
        over_top = (pushed[0] < corner[0]) & (pushed[1] > corner[1])
        on_wall = robot[0] < wall_x + WALL_HALF_THICKNESS + ROBOT_HALF_SIZE + 0.03
        under_block = (robot[0] < pushed[0] + PUSHED_HALF_SIZE + ROBOT_HALF_SIZE + 0.02) & (
            robot[1] < corner[1] + 0.05)
        stop_top = self.to_layout_frame(corners[STOP_WALL], config_id)[1]
        # high enough to press the block down: 0.1 above it, or as high as rising along the
        # stop wall goes (its top corner), where a block resting high would keep it below
        risen = robot[1] > jnp.minimum(pushed[1] + 0.1, stop_top - 0.02)
        above_block = risen & (robot[0] > pushed[0])
        goal = self.to_layout_frame(jnp.asarray(self.layouts.goal)[config_id, :2], config_id)
        high_at_stop = (pushed[0] < goal[0] + 0.03) & (pushed[1] > goal[1] + 0.03)

        index = self.controller_index
        align_wall = index("rot-x-normal", VERTICAL_WALL)
        align_top = index("rot-y-normal", TOP_WALL)
        toward = index("pos-toward-pushed")
        onto_wall = jnp.array([index("force-normal", VERTICAL_WALL), align_wall, 0])
        climb = jnp.array([index("force-normal", VERTICAL_WALL),
                           index("pos-side", VERTICAL_WALL), align_wall])
        step_right = jnp.array([index("pos-side", VERTICAL_WALL),
                                index("curl-corner", STOP_WALL), align_wall])
        sweep = jnp.array([index("curl-corner", VERTICAL_WALL), toward, align_wall])
        press_down = jnp.array([toward, align_top, 0])
        along_top = jnp.array([index("pos-normal", TOP_WALL), index("pos-side", TOP_WALL),
                               align_top])
        rise = jnp.array([index("pos-side", STOP_WALL), align_top, 0])
        order = jnp.where(on_wall, climb, onto_wall)
        order = jnp.where(lifted, jnp.where(under_block, step_right, sweep), order)
        settle = jnp.where(above_block, press_down, jnp.where(high_at_stop, rise, along_top))
        return jnp.where(over_top, settle, order)


# Table 5's column, and our GPU preset, tuned on 3-Exp-Multi alone and used for every method
# (experiments/results/notes/framework.md): minibatches of 384 transitions, PPO2's per-update clip
# schedule and an unclipped value loss.
TASKS = (
    TaskSpec("blockpush", make=maker(BlockPush, BlockPushSettings), settings=BlockPushSettings,
             paper_ppo=dict(num_steps=240, vf_coef=0.1, num_minibatches=30,
                            time_limit="terminal"),
             gpu_preset=dict(num_envs=512, num_steps=60, num_minibatches=240,
                             total_env_steps=4_000_000, clip_decay_every="update",
                             value_clip="off"),
             gpu_preset_tuning="tuned on 3-Exp-Multi alone, then used for every method",
             configuration_files=(LAYOUT_DIR / "blockpush.json",),
             bank_variants=size_variants(
                 spare=("rot-y-normal[3]", "curl-corner[3]"),
                 duplicated=("force-normal[2]", "pos-side[2]", "rot-x-normal[2]",
                             "pos-toward-pushed")) | wall_variants()),
)
