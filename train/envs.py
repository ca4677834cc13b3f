"""The envs the learner trains on: the one place `train` meets `tasks` (by the registry,
never by a task's name), and the batched-state helpers PPO's rollout uses."""

from __future__ import annotations

import jax
import jax.numpy as jnp

import tasks
from tasks.base import evaluation_ids
from train.config import TrainConfig


def make_env(task: str, impl: str = "jax", max_envs: int = 1, **settings):
    """The env of registered task `task` (or import path `package.module:factory`), its
    train split for resets and every split for evaluation, its physics under MJX
    implementation `impl` for batches of up to `max_envs` envs, its config changed by
    `settings`."""
    return tasks.make(task, impl=impl, max_envs=max_envs, **settings)


def make_train_env(config: TrainConfig):
    """The env of `config`'s run under `config.impl`, Warp's contact room sized for the
    largest batch its program steps at once: every seed's envs, or every seed's evaluation
    episodes of every configuration."""
    env = make_env(config.task, **config.task_settings)
    if config.impl == "jax":
        return env
    evaluation = len(evaluation_ids(env)) * config.eval_episodes
    return make_env(config.task, config.impl, config.seeds * max(config.num_envs, evaluation),
                    **config.task_settings)


def _single_state_leaves(env) -> list:
    """Shapes of one env's state leaves: a batched leaf has one axis more; a leaf that
    every env of a batch shares (MuJoCo Warp's contact buffer and counts, which its vmap
    leaves unbatched) has none."""
    return jax.tree.leaves(jax.eval_shape(env.reset, jax.random.PRNGKey(0)))


def where_done(env, done: jax.Array, fresh, states):
    """Each env's state from `fresh` where `done`, else from `states` (batched states of
    `env`); leaves shared by every env are kept from `states`, since the next physics step
    rewrites them."""

    def pick(f, s, one):
        if s.ndim == one.ndim:
            return s
        return jnp.where(done.reshape(done.shape + (1,) * (s.ndim - 1)), f, s)

    leaves = [pick(f, s, one) for f, s, one in zip(jax.tree.leaves(fresh),
                                                  jax.tree.leaves(states),
                                                  _single_state_leaves(env))]
    return jax.tree.unflatten(jax.tree.structure(states), leaves)


def reset_done(env, states, key):
    """Batched `states` with every finished episode restarted from a fresh reset of `env`
    (one key of `key`'s split per env), as PPO's rollout restarts them."""
    fresh = jax.vmap(env.reset)(jax.random.split(key, states.done.shape[0]))
    return where_done(env, states.done > 0, fresh, states)


def first_env(env, states):
    """The state of the first env of batched `states` (shared leaves as they are)."""
    leaves = [s if s.ndim == one.ndim else s[0]
              for s, one in zip(jax.tree.leaves(states), _single_state_leaves(env))]
    return jax.tree.unflatten(jax.tree.structure(states), leaves)
