"""The tasks the learner trains on, by name: the one place `train` meets `tasks`."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from train.config import TASKS, TrainConfig


def make_env(task: str, impl: str = "jax", worlds: int = 1):
    """The environment of `task` (its train split for resets; every split for evaluation),
    its physics under MJX implementation `impl` for batches of up to `worlds` envs."""
    if task in ("blockfit", "blockpush"):
        from tasks import block
        return block.make(task, impl=impl, worlds=worlds)
    if task == "reach1d":
        from train.reach1d import Reach1D
        return Reach1D()
    raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")


def make_train_env(config: TrainConfig):
    """The env of `config`'s run under `config.impl`, Warp's contact room sized for the
    largest batch its program steps at once: every seed's envs, or every seed's evaluation
    episodes of every configuration."""
    env = make_env(config.task)
    if config.impl == "jax":
        return env
    from train.ppo import evaluation_ids

    evaluation = len(evaluation_ids(env)) * config.eval_episodes
    return make_env(config.task, config.impl, config.seeds * max(config.num_envs, evaluation))


def where_done(env, done: jax.Array, fresh, states):
    """Each env's state from `fresh` where `done`, else from `states` (batched states of
    `env`). Leaves that every env of the batch shares, which have no batch axis (MuJoCo
    Warp's contact buffer and counts: its vmap leaves them unbatched), are kept from
    `states`; the next physics step rewrites them."""
    single = jax.tree.leaves(jax.eval_shape(env.reset, jax.random.PRNGKey(0)))

    def pick(f, s, one):
        if s.ndim == one.ndim:  # shared by every env
            return s
        return jnp.where(done.reshape(done.shape + (1,) * (s.ndim - 1)), f, s)

    leaves = [pick(f, s, one) for f, s, one in zip(jax.tree.leaves(fresh),
                                                  jax.tree.leaves(states), single)]
    return jax.tree.unflatten(jax.tree.structure(states), leaves)
