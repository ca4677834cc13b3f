"""Hand-written controller-selection policies: a fixed rule per phase, no learning.

They prove each block task solvable with its own controllers (paper appendix A.1), and
`python -m tasks.scripted --task blockfit` prints their success per configuration.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

from tasks.block import BlockEnv, square_angle_error

# Wall numbers of the chains in tasks/block_layouts.py.
FIT_LEFT_SHELF, FIT_GOAL_WALL, FIT_RIGHT_SHELF = 0, 2, 4
PUSH_TOP_WALL, PUSH_VERTICAL_WALL = 1, 2


def fit_policy(env: BlockEnv, state) -> jax.Array:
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


def push_policy(env: BlockEnv, state) -> jax.Array:
    """Block Push. Get under the pushed block; press into the vertical wall while moving up
    along it; past its top corner, curl around the corner; then along the top wall."""
    data, config_id = state.pipeline_state, state.info["config"]
    robot = env.to_layout_frame(data.qpos[:2], config_id)
    pushed = env.to_layout_frame(data.qpos[3:5], config_id)
    corner_y = env.to_layout_frame(jnp.asarray(env.layouts.corners)[config_id, 2], config_id)[1]
    under = robot[1] < pushed[1] - 0.1
    force_in = env.controller_index("force-normal", PUSH_VERTICAL_WALL)
    up_wall = env.controller_index("pos-side", PUSH_VERTICAL_WALL)
    curl = env.controller_index("curl-corner", PUSH_VERTICAL_WALL)
    along_top = env.controller_index("pos-side", PUSH_TOP_WALL)
    onto_top = env.controller_index("pos-normal", PUSH_TOP_WALL)
    align = env.controller_index("rot-x-normal", PUSH_VERTICAL_WALL)
    toward = env.controller_index("pos-toward-pushed")
    approach = jnp.array([toward, align, 0])
    climb = jnp.array([force_in, up_wall, align])
    around = jnp.array([curl, align, 0])
    across = jnp.array([onto_top, along_top, align])
    order = jnp.where(under, climb, approach)
    order = jnp.where(pushed[1] > corner_y + 0.1, around, order)
    return jnp.where(robot[1] > corner_y + 0.17, across, order)


POLICIES = {"blockfit": fit_policy, "blockpush": push_policy}


def rollout_success(env: BlockEnv, policy, keys: jax.Array, config_ids: jax.Array):
    """Whether each episode (one per key and configuration id) ends in success."""

    def episode(key, config_id):
        state = env.reset_to(key, config_id)

        def step(carry, _):
            state, alive, solved = carry
            state = env.step_selection(state, policy(env, state))
            solved = solved | (alive & (state.metrics["success"] > 0))
            alive = alive & (state.done == 0)
            return (state, alive, solved), None

        (_, _, solved), _ = jax.lax.scan(step, (state, jnp.bool_(True), jnp.bool_(False)),
                                         None, length=env.config.episode_length)
        return solved

    return jax.vmap(episode)(keys, config_ids)


def success_per_config(env: BlockEnv, starts: int, seed: int = 0):
    """Success rate of the task's scripted policy on each configuration of `env`'s split."""
    n = env.num_configs
    config_ids = jnp.repeat(jnp.arange(n), starts)
    keys = jax.random.split(jax.random.PRNGKey(seed), n * starts)
    solved = jax.jit(lambda k, c: rollout_success(env, POLICIES[env.config.task], k, c))(
        keys, config_ids)
    return dict(zip(env.layouts.names, jnp.reshape(solved, (n, starts)).mean(1).tolist()))


def main() -> None:
    import objctrl
    from tasks import block

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", choices=sorted(POLICIES), default="blockfit")
    parser.add_argument("--split", default="train")
    parser.add_argument("--starts", type=int, default=64)
    args = parser.parse_args()
    objctrl.enable_compilation_cache()
    env = block.make(args.task, args.split)
    for name, rate in success_per_config(env, args.starts).items():
        print(f"{args.task} {args.split} config {name}: scripted success {rate:.3f}")


if __name__ == "__main__":
    main()
