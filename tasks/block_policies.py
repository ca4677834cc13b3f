"""Hand-written controller-selection policies of the block tasks: a fixed rule per phase,
no learning. They prove each block task solvable with its own controllers (paper
appendix A.1); `BlockEnv.scripted_policy` runs the task's, and `python -m
experiments.scripted --task blockfit` measures it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from tasks.block_layouts import (PUSHED_HALF_SIZE, ROBOT_HALF_SIZE, WALL_HALF_THICKNESS,
                                 square_angle_error)

# Wall numbers of the chains in tasks/block_layouts.py.
FIT_LEFT_SHELF, FIT_GOAL_WALL, FIT_RIGHT_SHELF = 0, 2, 4
PUSH_STOP_WALL, PUSH_TOP_WALL, PUSH_VERTICAL_WALL = 0, 1, 2


def fit_policy(env, state) -> jax.Array:
    """Block Fit. Away from the slot: land on the nearer shelf (its normal first) and slide
    toward the goal wall in that shelf's nullspace; above the slot and aligned: go for the
    goal wall. Above the slot but turned more than 8 deg, press only toward the shelf line,
    lightly enough for the rotation controller to turn the block into the slot. The
    block's x axis is kept on the goal wall's normal throughout."""
    data, config_id = state.pipeline_state, state.info["config"]
    x = env.to_layout_frame(data.qpos[:2], config_id)[0]
    shelf = jnp.where(x < 0, FIT_LEFT_SHELF, FIT_RIGHT_SHELF)
    pos_normal = env.controller_index("pos-normal", 0) + shelf  # one index per wall
    to_goal = env.controller_index("pos-error", FIT_GOAL_WALL)
    align = env.controller_index("rot-x-normal", FIT_GOAL_WALL)
    goal_yaw = jnp.asarray(env.layouts.goal)[config_id, 2]
    aligned = square_angle_error(data.qpos[2], goal_yaw) < jnp.radians(8.0)
    over_slot = jnp.abs(x) < 0.05
    enter = jnp.where(aligned, jnp.array([to_goal, align, 0]), jnp.stack([pos_normal, align, 0]))
    return jnp.where(over_slot, enter, jnp.stack([pos_normal, to_goal, align]))


def push_policy(env, state) -> jax.Array:
    """Block Push, in the layout frame, one rule per phase chosen from the state:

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
    robot = env.to_layout_frame(data.qpos[:2], config_id)
    pushed = env.to_layout_frame(data.qpos[3:5], config_id)
    corners = jnp.asarray(env.layouts.corners)[config_id]
    corner = env.to_layout_frame(corners[PUSH_VERTICAL_WALL], config_id)
    foot = env.to_layout_frame(corners[PUSH_VERTICAL_WALL + 1], config_id)
    wall_x = corner[0] + (robot[1] - corner[1]) * (foot[0] - corner[0]) / (foot[1] - corner[1])
    lifted = pushed[1] > corner[1] + 0.15  # the block's bottom clears the top wall
    over_top = (pushed[0] < corner[0]) & (pushed[1] > corner[1])
    on_wall = robot[0] < wall_x + WALL_HALF_THICKNESS + ROBOT_HALF_SIZE + 0.03
    under_block = (robot[0] < pushed[0] + PUSHED_HALF_SIZE + ROBOT_HALF_SIZE + 0.02) & (
        robot[1] < corner[1] + 0.05)
    stop_top = env.to_layout_frame(corners[PUSH_STOP_WALL], config_id)[1]
    # high enough to press the block down: 0.1 above it, or as high as rising along the
    # stop wall goes (its top corner), where a block resting high would keep it below
    risen = robot[1] > jnp.minimum(pushed[1] + 0.1, stop_top - 0.02)
    above_block = risen & (robot[0] > pushed[0])
    goal = env.to_layout_frame(jnp.asarray(env.layouts.goal)[config_id, :2], config_id)
    high_at_stop = (pushed[0] < goal[0] + 0.03) & (pushed[1] > goal[1] + 0.03)

    index = env.controller_index
    align_wall = index("rot-x-normal", PUSH_VERTICAL_WALL)
    align_top = index("rot-y-normal", PUSH_TOP_WALL)
    toward = index("pos-toward-pushed")
    onto_wall = jnp.array([index("force-normal", PUSH_VERTICAL_WALL), align_wall, 0])
    climb = jnp.array([index("force-normal", PUSH_VERTICAL_WALL),
                       index("pos-side", PUSH_VERTICAL_WALL), align_wall])
    step_right = jnp.array([index("pos-side", PUSH_VERTICAL_WALL),
                            index("curl-corner", PUSH_STOP_WALL), align_wall])
    sweep = jnp.array([index("curl-corner", PUSH_VERTICAL_WALL), toward, align_wall])
    press_down = jnp.array([toward, align_top, 0])
    along_top = jnp.array([index("pos-normal", PUSH_TOP_WALL), index("pos-side", PUSH_TOP_WALL),
                           align_top])
    rise = jnp.array([index("pos-side", PUSH_STOP_WALL), align_top, 0])
    order = jnp.where(on_wall, climb, onto_wall)
    order = jnp.where(lifted, jnp.where(under_block, step_right, sweep), order)
    settle = jnp.where(above_block, press_down, jnp.where(high_at_stop, rise, along_top))
    return jnp.where(over_top, settle, order)


POLICIES = {"blockfit": fit_policy, "blockpush": push_policy}
