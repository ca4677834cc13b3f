"""Any gymnax environment as a Brax `Env` the contract adapts (`tasks.base.Adapted`):
`tasks.make("gymnax:CartPole-v1")`, or an import path to a factory that returns a gymnax
environment (or gymnax.make's (environment, params) pair).

gymnax steps with a key and its params, `step(key, state, action, params)`; the adapter
keeps the key in the state's info and the params on itself, and steps with `step_env`
(gymnax's step without its automatic reset: the trainer resets finished envs). An episode
that gymnax ends at its own time limit (`max_steps_in_episode`) is a truncation, not a
termination: the contract's time limit of that many steps ends it instead. A discrete
action space is `discrete_actions` actions (an integer action); a continuous one is
clipped to its bounds. gymnax is an optional dependency (`pip install gymnax`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State


def is_gymnax(env) -> bool:
    """Whether `env` is a gymnax environment (or gymnax.make's (environment, params))."""
    try:
        from gymnax.environments.environment import Environment
    except ImportError:
        return False
    return isinstance(env, Environment) or (isinstance(env, tuple) and len(env) == 2
                                            and isinstance(env[0], Environment))


class Gymnax(Env):
    """gymnax environment `env` with `params` (its defaults where None) on Brax's `Env`."""

    backend = "jax"

    def __init__(self, env, params=None):
        self._env = env
        self._params = env.default_params if params is None else params
        space = env.action_space(self._params)
        self.discrete_actions = int(space.n) if hasattr(space, "n") else 0
        self._low = None if self.discrete_actions else jnp.asarray(space.low, jnp.float32)
        self._high = None if self.discrete_actions else jnp.asarray(space.high, jnp.float32)
        self._action_shape = () if self.discrete_actions else tuple(space.shape)
        self.episode_length = int(getattr(self._params, "max_steps_in_episode", 1000))

    @classmethod
    def make(cls, name: str, **params):
        """The gymnax environment registered as `name`, its params changed by `params`."""
        import gymnax

        env, defaults = gymnax.make(name)
        return cls(env, defaults.replace(**params) if params else defaults)

    @property
    def observation_size(self) -> int:
        return int(np.prod(self._env.observation_space(self._params).shape))

    @property
    def action_size(self) -> int:
        return 1 if self.discrete_actions else int(np.prod(self._action_shape))

    def reset(self, rng: jax.Array) -> State:
        key, reset_key = jax.random.split(rng)
        obs, inner = self._env.reset(reset_key, self._params)
        return State(pipeline_state=inner, obs=jnp.ravel(obs).astype(jnp.float32),
                     reward=jnp.float32(0.0), done=jnp.float32(0.0), metrics={},
                     info={"key": key})

    def step(self, state: State, action: jax.Array) -> State:
        key, step_key = jax.random.split(state.info["key"])
        if self.discrete_actions:
            action = jnp.asarray(action, jnp.int32).reshape(())
        else:
            action = jnp.clip(action, self._low, self._high).reshape(self._action_shape)
        obs, inner, reward, done, _ = self._env.step_env(step_key, state.pipeline_state, action,
                                                         self._params)
        timed_out = getattr(inner, "time", 0) >= self.episode_length
        terminal = jnp.logical_and(done, jnp.logical_not(timed_out))
        return state.replace(pipeline_state=inner, obs=jnp.ravel(obs).astype(jnp.float32),
                             reward=jnp.asarray(reward, jnp.float32),
                             done=terminal.astype(jnp.float32),
                             info={**state.info, "key": key})
