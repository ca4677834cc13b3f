"""Hand-written controller-selection policies: a fixed rule per phase, no learning.

They prove each block task solvable with its own controllers (paper appendix A.1), and
`python -m tasks.scripted --task blockfit [--impls jax warp] [--native N] [--set K=V]`
prints their success per configuration (under each MJX implementation, on the same
starts, and with `--native` under MuJoCo's own physics on the first N of them, the
reference both MJX implementations approximate; `--set` changes a key of the task's
config, such as its solver iterations, for all of them).
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from tasks import physics
from tasks.block import BlockEnv, square_angle_error
from tasks.block_layouts import PUSHED_HALF_SIZE, ROBOT_HALF_SIZE, WALL_HALF_THICKNESS

# Wall numbers of the chains in tasks/block_layouts.py.
FIT_LEFT_SHELF, FIT_GOAL_WALL, FIT_RIGHT_SHELF = 0, 2, 4
PUSH_STOP_WALL, PUSH_TOP_WALL, PUSH_VERTICAL_WALL = 0, 1, 2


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


def rollout_success(env: BlockEnv, policy, keys: jax.Array, config_ids: jax.Array):
    """(whether each episode, one per key and configuration id, ends in success, whether it
    ran out of the physics' contact room: `tasks.physics`)."""

    def episode(key, config_id):
        state = env.reset_to(key, config_id)

        def step(carry, _):
            state, alive, solved = carry
            state = env.step_selection(state, policy(env, state))
            solved = solved | (alive & (state.metrics["success"] > 0))
            alive = alive & (state.done == 0)
            return (state, alive, solved), None

        (state, _, solved), _ = jax.lax.scan(step, (state, jnp.bool_(True), jnp.bool_(False)),
                                             None, length=env.config.episode_length)
        return solved, state.metrics["overflow"]

    return jax.vmap(episode)(keys, config_ids)


def start_keys(env: BlockEnv, starts: int, seed: int = 0) -> jax.Array:
    """The reset keys of `starts` starts on each configuration of `env`'s split, one row
    per configuration: every physics compared draws the same starts from them."""
    keys = jax.random.split(jax.random.PRNGKey(seed), len(env.config_ids) * starts)
    return keys.reshape(len(env.config_ids), starts, *keys.shape[1:])


def success_per_config(env: BlockEnv, starts: int, seed: int = 0) -> dict[str, float]:
    """Success rate of the task's scripted policy on each configuration of `env`'s split;
    an episode that ran out of contact room raises instead of counting. Each configuration
    is one batch of `starts` episodes through one compiled program: on XLA's CPU backend a
    single batch of every configuration's episodes (11 x 256 Block Push starts) stalled,
    every thread idle, where batches of up to 2048 ran."""
    run = jax.jit(lambda k, c: rollout_success(env, POLICIES[env.config.task], k, c))
    rates = {}
    for config_id, keys in zip(env.config_ids, start_keys(env, starts, seed)):
        solved, overflowed = run(keys, jnp.full(starts, config_id))
        if jnp.any(overflowed > 0):
            raise RuntimeError(f"{int(overflowed.sum())} scripted episodes ran out of contact "
                               f"room under impl={env.impl}; raise contacts_per_world")
        rates[env.layouts.names[config_id]] = float(solved.mean())
    return rates


def native_success_per_config(env: BlockEnv, starts: int, native: int, seed: int = 0
                               ) -> dict[str, float]:
    """Success of the task's scripted policy on the first `native` of the `starts` starts
    per configuration (`start_keys`, as `success_per_config` draws them), with MuJoCo's own
    (C) physics stepping each configuration's scene (`BlockEnv.mj_model_for`). The rule,
    controllers and impedance torques run in JAX on every control step's state
    (`mjx.put_data`), so only the physics differs; a Python loop of a few jitted calls per
    control step."""
    policy = POLICIES[env.config.task]
    reset = jax.jit(env.reset_to)
    act = jax.jit(lambda state, data: policy(env, state.replace(pipeline_state=data)))
    @jax.jit
    def ended(data, config_id):
        metrics = env.metrics(data, config_id)
        return metrics["success"] > 0, metrics["fell"] > 0

    @jax.jit
    def torques(data, config_id, order, carry):
        delta6, carry = env.selection_delta(data, config_id, order, carry)
        return env.robot_torques(data, delta6), carry

    def episode(model, key, config_id) -> bool:
        state = reset(key, config_id)
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = state.pipeline_state.qpos, state.pipeline_state.qvel
        mujoco.mj_forward(model, data)
        carry = state.info["carry"]
        for _ in range(env.episode_length):
            order = act(state, mjx.put_data(model, data))
            for _ in range(env.config.control_steps):
                tau, carry = torques(mjx.put_data(model, data), config_id, order, carry)
                data.qfrc_applied[:3] = np.asarray(tau)  # the robot's x, y, yaw joints
                mujoco.mj_step(model, data, nstep=env.config.substeps)
            success, fell = ended(mjx.put_data(model, data), config_id)
            if success or fell:
                return bool(success)
        return False

    rates = {}
    for config_id, keys in zip(env.config_ids, start_keys(env, starts, seed)):
        model = env.mj_model_for(int(config_id))
        solved = [episode(model, key, config_id) for key in keys[:native]]
        rates[env.layouts.names[config_id]] = float(np.mean(solved))
    return rates


def main() -> None:
    import dataclasses
    import json
    from pathlib import Path

    import objctrl
    from tasks import block
    from train.__main__ import parse_overrides
    from train.config import ConfigError, typed_overrides
    from train.run import code_revision

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", choices=sorted(POLICIES), default="blockfit")
    parser.add_argument("--split", default="train")
    parser.add_argument("--starts", type=int, default=64, help="starts per configuration")
    parser.add_argument("--impls", nargs="+", default=["jax"], choices=physics.IMPLS,
                        help="MJX implementations to compare, each on the same starts")
    parser.add_argument("--native", type=int, default=0, metavar="N",
                        help="also run the first N starts per configuration with MuJoCo's "
                             "own physics (slow: a Python loop over control steps)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a key of the task's config (e.g. "
                        "solver_iterations=8) for every physics compared")
    parser.add_argument("--out", type=Path, help="write the rates per impl as JSON here")
    args = parser.parse_args()
    try:
        overrides = typed_overrides(block.BlockConfig, parse_overrides(args.overrides),
                                    fixed=("task", "split"))
    except ConfigError as error:
        parser.error(str(error))
    objctrl.enable_compilation_cache()
    rates, jax_env = {}, block.make(args.task, args.split, **overrides)
    runs = [(impl, args.starts, lambda impl=impl: success_per_config(
        jax_env if impl == "jax" else block.make(args.task, args.split, impl, args.starts,
                                                 **overrides),
        args.starts)) for impl in args.impls]
    if args.native:
        runs.append(("native", args.native, lambda: native_success_per_config(
            jax_env, args.starts, args.native)))
    for physics_name, starts, run in runs:
        rates[physics_name] = run()
        for name, rate in rates[physics_name].items():
            print(f"{args.task} {args.split} config {name} {physics_name}: scripted success "
                  f"{rate:.3f}", flush=True)
        print(f"{args.task} {args.split} {physics_name}: mean scripted success "
              f"{np.mean(list(rates[physics_name].values())):.3f} over {starts} starts per "
              f"configuration", flush=True)
    if args.out:
        device = jax.devices()[0]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"task": args.task, "split": args.split,
                                        "starts": args.starts, "native_starts": args.native,
                                        "device": device.device_kind,
                                        "revision": code_revision(),
                                        "task_config": dataclasses.asdict(jax_env.config),
                                        "success": rates},
                                       indent=1))


if __name__ == "__main__":
    main()
