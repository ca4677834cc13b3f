"""The envs the learner trains on: the one place `train` meets `tasks` (by the registry,
never by a task's name), and the batched-state helpers PPO's rollout uses."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper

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


AVAILABLE = "available"  # info key: (N,) bool, the controllers an episode may select


class HidingControllers(Wrapper):
    """`env` whose every training episode hides each non-null controller of the bank with
    chance `probability`, for the whole episode: its `info[AVAILABLE]` is False there and
    True elsewhere (the null controller, index 0, always shows). Evaluation's resets
    (`reset_to`) hide none. The policy reads the flags (`train.agent.Agent.policy_input`);
    the physics never sees them, since a hidden controller is never selected."""

    def __init__(self, env, probability: float):
        super().__init__(env)
        self.probability = probability

    def reset(self, rng: jax.Array) -> State:
        hide_key, rng = jax.random.split(rng)
        hidden = jax.random.bernoulli(hide_key, self.probability, (self.env.num_controllers,))
        return _with_available(self.env.reset(rng), ~hidden.at[0].set(False))

    def reset_to(self, rng: jax.Array, config_id: jax.Array) -> State:
        return _with_available(self.env.reset_to(rng, config_id),
                               jnp.ones(self.env.num_controllers, bool))

    def step_selection(self, state: State, order: jax.Array) -> State:
        return _with_available(self.env.step_selection(state, order), state.info[AVAILABLE])


def _with_available(state: State, available: jax.Array) -> State:
    return state.replace(info={**state.info, AVAILABLE: available})


def hiding_controllers(env, config: TrainConfig):
    """`env` under `HidingControllers` where `config.hide_controllers` asks for it."""
    return HidingControllers(env, config.hide_controllers) if config.hide_controllers else env


def shared_leaves(env):
    """A tree shaped as `env`'s state, True at each leaf that every env of a batch shares
    (MuJoCo Warp's contact buffer and counts, which its vmap leaves unbatched), False at
    each one that holds a value per env."""
    one = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    batch = jax.eval_shape(jax.vmap(env.reset), jax.random.split(jax.random.PRNGKey(0), 2))
    return jax.tree.map(lambda single, batched: single.ndim == batched.ndim, one, batch)


def where_done(env, done: jax.Array, fresh, states):
    """Each env's state from `fresh` where `done`, else from `states` (batched states of
    `env`); leaves shared by every env are kept from `states`, since the next physics step
    rewrites them."""

    def pick(shared, f, s):
        if shared:
            return s
        return jnp.where(done.reshape(done.shape + (1,) * (s.ndim - 1)), f, s)

    return jax.tree.map(pick, shared_leaves(env), fresh, states)


def reset_done(env, states, key):
    """Batched `states` with every finished episode restarted from a fresh reset of `env`
    (one key of `key`'s split per env), as PPO's rollout restarts them."""
    fresh = jax.vmap(env.reset)(jax.random.split(key, states.done.shape[0]))
    return where_done(env, states.done > 0, fresh, states)


def first_env(env, states):
    """The state of the first env of batched `states` (shared leaves as they are)."""
    return jax.tree.map(lambda shared, s: s if shared else s[0], shared_leaves(env), states)
