"""Block Fit (paper section 4, appendix B.1): fit the robot block into a slot at the goal
angle, among the walls of tasks/block/configurations/blockfit.json.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from tasks import TaskSpec, shifts
from tasks.bank import size_variants
from tasks.block.base import BlockSettings, BlockEnv, maker, wall_variants
from tasks.block.layouts import square_angle_error

LEFT_SHELF, GOAL_WALL, RIGHT_SHELF = 0, 2, 4  # wall numbers of the chain (tasks/block/layouts.py)


class BlockFit(BlockEnv):
    """Block Fit (appendix B.1): fit the robot block into the slot at the goal angle."""

    LAYOUTS = "blockfit"

    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection, proof the task is solvable with its controllers. Away
        from the slot: land on the nearer shelf (its normal first) and slide toward the goal
        wall in that shelf's nullspace (the left shelf's line where a layout lacks the right
        shelf); above the slot and aligned: go for the goal wall.
        Above the slot but turned more than 8 deg, press only toward the shelf line, lightly
        enough for the rotation controller to turn the block into the slot. The block's x
        axis is kept on the goal wall's normal throughout."""
        data, config_id = state.pipeline_state, state.info["config"]
        x = self.to_layout_frame(data.qpos[:2], config_id)[0]
        # the nearer shelf; the left one's line where the layout has no right shelf
        shelf = jnp.where((x < 0) | (self.num_walls <= RIGHT_SHELF), LEFT_SHELF, RIGHT_SHELF)
        pos_normal = self.controller_index("pos-normal", 0) + shelf  # one index per wall
        to_goal = self.controller_index("pos-error", GOAL_WALL)
        align = self.controller_index("rot-x-normal", GOAL_WALL)
        goal_yaw = jnp.asarray(self.layouts.goal)[config_id, 2]
        aligned = square_angle_error(data.qpos[2], goal_yaw) < jnp.radians(8.0)
        over_slot = jnp.abs(x) < 0.05
        enter = jnp.where(aligned, jnp.array([to_goal, align, 0]), jnp.stack([pos_normal, align, 0]))
        return jnp.where(over_slot, enter, jnp.stack([pos_normal, to_goal, align]))

    def plot_configuration(self, axes, config_id: int) -> None:
        super().plot_configuration(axes, config_id)
        goal_wall = self.layouts.corners[config_id][2:4]  # the slot's floor (orange)
        axes.plot(goal_wall[:, 0], goal_wall[:, 1], color="orange", lw=4)

    def metrics(self, data, config_id, ee) -> dict:
        """Appendix B.1's progress terms (distance and angle to the goal) and success."""
        goal, robot, c = jnp.asarray(self.layouts.goal)[config_id], data.qpos[:3], self.settings
        distance = jnp.linalg.norm(robot[:2] - goal[:2])
        angle = square_angle_error(robot[2], goal[2])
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
    TaskSpec("blockfit", make=maker(BlockFit, BlockSettings), settings=BlockSettings,
             paper_ppo=dict(num_steps=500, vf_coef=0.5, num_minibatches=50,
                            time_limit="terminal"),
             gpu_preset=dict(num_steps=24, total_env_steps=1_000_000),
             variants=_budget_variants(dict(seeds="3", num_envs="64", num_steps="24",
                                            num_minibatches="8", total_env_steps="245760",
                                            eval_episodes="16", checkpoint_every="40")),
             bank_variants=size_variants(
                 spare=("rot-y-normal[0]", "rot-y-normal[1]"),
                 duplicated=("pos-error[2]", "rot-x-normal[2]", "pos-normal[0]",
                             "pos-normal[4]")) | wall_variants()),
)
