"""Block Fit (paper section 4, appendix B.1): fit the robot block into a slot at the goal
pose, among the walls of tasks/block/configurations/blockfit.json.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from tasks import TaskSpec, shifts
from tasks.bank import size_variants
from tasks.block.base import BlockSettings, BlockEnv, maker, wall_variants
from tasks.block.layouts import LAYOUT_DIR, ROBOT_HALF_SIZE, WALL_HALF_THICKNESS, angle_error

# wall numbers of the chain (tasks/block/layouts.py `_fit`)
SHELF, STEP, ROOF, GOAL_WALL, FLOOR = range(5)
CLEAR_M = 0.02  # the scripted policy's margin past a corner or above the floor (m)


@dataclasses.dataclass(frozen=True)
class BlockFitSettings(BlockSettings):
    """Block Fit's settings: those of every block task, and how its goal angle is judged.

    `goal_symmetry` 1 compares the block's yaw with the goal's by their absolute
    difference, as appendix B.1's reward and success do; 4 (ours, a named setting) counts
    the square block's four ways into a square slot as the same."""

    goal_symmetry: int = 1

    def __post_init__(self):
        super().__post_init__()
        if self.goal_symmetry not in (1, 4):
            raise ValueError(f"goal_symmetry must be 1 (the paper's absolute angle "
                             f"difference) or 4 (a square's), got {self.goal_symmetry}")


class BlockFit(BlockEnv):
    """Block Fit (appendix B.1): bring the robot block to the goal pose in the slot."""

    LAYOUTS = "blockfit"

    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection, proof the task is solvable with its controllers. On
        the shelf's side of its far corner: press on the shelf and slide along it (the
        nullspace of its force) toward the floor's middle, out past the corner; past it,
        drop straight onto the floor (position along the floor's normal alone); on the
        floor or in the slot, press on the floor and slide to the goal wall. The block's
        x axis is kept on the goal wall's normal throughout (the goal's angle)."""
        data, config_id = state.pipeline_state, state.info["config"]
        walls = jax.tree.map(lambda a: a[config_id], self._walls)
        xy, clearance = data.qpos[:2], ROBOT_HALF_SIZE + WALL_HALF_THICKNESS + CLEAR_M
        along_shelf = walls["direction"][SHELF, :2]
        corner = jnp.maximum(walls["corner"][STEP, :2] @ along_shelf,
                             walls["corner"][ROOF, :2] @ along_shelf)  # the far corner
        past_corner = xy @ along_shelf - corner > clearance
        height = lambda wall: (xy - walls["mid"][wall, :2]) @ walls["normal"][wall, :2]
        slot_depth = jnp.linalg.norm(walls["corner"][GOAL_WALL, :2] - walls["corner"][ROOF, :2])
        in_slot = (height(GOAL_WALL) < slot_depth) & (height(ROOF) > 0)  # under the roof
        on_floor = (height(FLOOR) < clearance + CLEAR_M) | in_slot
        index = self.controller_index
        align = index("rot-x-normal", GOAL_WALL)
        slide = jnp.array([index("force-normal", SHELF), index("pos-error", FLOOR), align])
        drop = jnp.array([index("pos-normal", FLOOR), align, 0])
        enter = jnp.array([index("force-normal", FLOOR), index("pos-error", GOAL_WALL), align])
        return jnp.where(on_floor, enter, jnp.where(past_corner, drop, slide))

    def plot_configuration(self, axes, config_id: int) -> None:
        super().plot_configuration(axes, config_id)
        goal_wall = self.layouts.corners[config_id][GOAL_WALL:GOAL_WALL + 2]  # orange
        axes.plot(goal_wall[:, 0], goal_wall[:, 1], color="orange", lw=4)

    def metrics(self, data, config_id, ee) -> dict:
        """Appendix B.1's progress terms (distance and angle to the goal) and success."""
        goal, robot, c = jnp.asarray(self.layouts.goal)[config_id], data.qpos[:3], self.settings
        distance = jnp.linalg.norm(robot[:2] - goal[:2])
        angle = angle_error(robot[2], goal[2], c.goal_symmetry)
        success = (distance < c.success_distance) & (angle < np.radians(c.success_angle_deg))
        return {"goal_distance": distance, "goal_angle": angle,
                "success": success.astype(jnp.float32)}

    def progress(self, previous: dict, metrics: dict) -> jax.Array:
        return (10.0 * (previous["goal_distance"] - metrics["goal_distance"])
                + 5.0 * (previous["goal_angle"] - metrics["goal_angle"]))


def _budget_variants(budget: dict) -> dict:
    """The CPU `budget` variant; it with the walls out of the observation (`budget-blind`)
    and with controllers hidden in training as well (`budget-blind-hiding`): the
    3-Exp-Features policies that take other banks; and it trained over the shifts'
    training ranges (`budget-randomised`), for the transfer evaluation."""
    blind = {**budget, "task.observe_walls": "false"}
    return {"budget": budget, "budget-blind": blind,
            "budget-blind-hiding": {**blind, "hide_controllers": "0.3"},
            "budget-randomised": {**budget, "task.randomize": shifts.TRAINING}}


# Table 5's column, and our GPU preset: the paper gives no number of envs. On a GPU
# `num_steps` is shortened from the paper's to one episode so that a thousand envs per seed
# still give many updates.
TASKS = (
    TaskSpec("blockfit", make=maker(BlockFit, BlockFitSettings), settings=BlockFitSettings,
             paper_ppo=dict(num_steps=500, vf_coef=0.5, num_minibatches=50,
                            time_limit="terminal"),
             gpu_preset=dict(num_steps=24, total_env_steps=1_000_000),
             variants=_budget_variants(dict(seeds="3", num_envs="64", num_steps="24",
                                            num_minibatches="8", total_env_steps="245760",
                                            eval_episodes="16")),
             configuration_files=(LAYOUT_DIR / "blockfit.json",),
             bank_variants=size_variants(
                 spare=("rot-y-normal[0]", "rot-y-normal[1]"),
                 duplicated=("force-normal[0]", "pos-error[4]", "rot-x-normal[3]",
                             "pos-normal[4]")) | wall_variants()),
)
