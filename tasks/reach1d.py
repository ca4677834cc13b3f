"""Reach1D: a tiny built-in task with the block tasks' interface, for testing the learner.

A point on a line (the world x axis) must reach a goal. It is kinematic (no MJX, so it
compiles in seconds): the composed translation delta, or the EE-Space action times D_x,
moves the point directly. Controllers: null, a position attractor to the goal and one to
the origin, composed by objctrl. Configurations are goal ranges: train |g| <= 0.5,
test-small 0.5-0.7, test-large 0.7-0.9, either side.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from objctrl import controllers as ctrl
from objctrl.compose import compose, init_integrals
from tasks import TaskSpec
from tasks.bank import size_variants
from tasks.base import SPLITS, Task, check_split, end_policy_step

GOAL_RANGES = np.array([[0.0, 0.5], [0.5, 0.7], [0.7, 0.9]], np.float32)
STEP_CAP = 0.2  # D_x
SUCCESS_DISTANCE = 0.1
EPISODE_LENGTH = 10


class Reach1D(Task):
    """The task contract with `step` (EE-Space, action in [-1, 1]) and `step_selection`."""

    config_names = ("|g|<0.5", "|g|=0.5-0.7", "|g|=0.7-0.9")
    config_ids = np.array([0])
    episode_length = EPISODE_LENGTH
    controller_names = ("null", "pos-to-goal", "pos-to-origin")

    @property
    def observation_size(self) -> int:
        return 2

    @property
    def action_size(self) -> int:
        return 1

    @property
    def backend(self) -> str:
        return "jax"

    def split_ids(self, split: str) -> np.ndarray:
        check_split(split)
        return np.array([SPLITS.index(split)])

    def reset(self, rng: jax.Array) -> State:
        return self.reset_to(rng, jnp.int32(0))

    def reset_to(self, rng: jax.Array, config_id: jax.Array) -> State:
        position_key, goal_key, side_key = jax.random.split(rng, 3)
        low, high = jnp.asarray(GOAL_RANGES)[config_id]
        side = jnp.where(jax.random.bernoulli(side_key), 1.0, -1.0)
        goal = side * jax.random.uniform(goal_key, minval=low, maxval=high)
        position = jax.random.uniform(position_key, minval=-1.0, maxval=1.0)
        pipeline = {"position": position, "goal": goal}
        info = {"config": jnp.asarray(config_id, jnp.int32), "steps": jnp.int32(0),
                "truncation": jnp.float32(0.0)}
        return State(pipeline_state=pipeline, obs=jnp.stack([position, goal]),
                     reward=jnp.float32(0.0), done=jnp.float32(0.0),
                     metrics=self._metrics(position, goal), info=info)

    def step(self, state: State, action: jax.Array) -> State:
        return self._move(state, STEP_CAP * jnp.clip(action[0], -1.0, 1.0))

    def step_selection(self, state: State, order: jax.Array) -> State:
        bank, ee = self._bank(state), self._end_effector(state)
        delta, _, _ = compose(bank, order, ee, init_integrals())
        return self._move(state, delta[0])

    def controller_features(self, state: State) -> jax.Array:
        return ctrl.features(self._bank(state), self._end_effector(state), force_scale=1.0)

    def _end_effector(self, state: State) -> ctrl.EndEffectorState:
        position = state.pipeline_state["position"]
        return ctrl.EndEffectorState(position=jnp.array([position, 0.0, 0.0]),
                                     rotation=jnp.eye(3), force=jnp.zeros(3))

    def _bank(self, state: State) -> ctrl.ControllerBank:
        goal = state.pipeline_state["goal"]
        x = jnp.array([1.0, 0.0, 0.0])
        return ctrl.concatenate([
            ctrl.null(),
            ctrl.position_along_axis(jnp.array([goal, 0.0, 0.0]), x, 1.0, STEP_CAP),
            ctrl.position_along_axis(jnp.zeros(3), x, 1.0, STEP_CAP)])

    def _move(self, state: State, delta: jax.Array) -> State:
        goal = state.pipeline_state["goal"]
        position = jnp.clip(state.pipeline_state["position"] + delta, -1.0, 1.0)
        metrics = self._metrics(position, goal)
        reward = (10.0 * (state.metrics["goal_distance"] - metrics["goal_distance"]) - 0.1
                  + 10.0 * metrics["success"])
        done, info = end_policy_step(state.info, EPISODE_LENGTH, metrics["success"])
        return state.replace(pipeline_state={"position": position, "goal": goal},
                             obs=jnp.stack([position, goal]), reward=reward, done=done,
                             metrics=metrics, info=info)

    @staticmethod
    def _metrics(position, goal) -> dict:
        distance = jnp.abs(position - goal)
        return {"goal_distance": distance,
                "success": (distance < SUCCESS_DISTANCE).astype(jnp.float32),
                "overflow": jnp.float32(0.0)}  # no physics, so never out of contact room


# Our test task's PPO settings (the paper has no such column).
TASKS = (TaskSpec("reach1d", make=lambda split="train", impl="jax", max_envs=1: Reach1D(),
                  paper_ppo=dict(num_steps=32, vf_coef=0.5, num_minibatches=4,
                                 time_limit="terminal"),
                  gpu_preset=dict(num_steps=32, total_env_steps=1_000_000),
                  bank_variants=size_variants(
                      spare=("pos-to-origin", "pos-to-goal"),
                      duplicated=("pos-to-goal", "pos-to-origin", "pos-to-goal",
                                  "pos-to-origin"))),)
