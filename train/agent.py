"""A method's policy acting on a task (paper section 3.3 and section 4, "Compared
Approaches"): which network, what it observes, and how its output becomes a controller
selection or an EE-Space step.

Every function here acts on one env (callers `vmap`). The task is reached only through
the env interface: `observation_size`, `action_size`, `num_controllers`, `step`,
`step_selection` and, for 3-Exp-Features, `controller_features`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from objctrl import actions
from objctrl.compose import NUM_SLOTS
from train.config import ConfigError, TrainConfig
from train.envs import AVAILABLE
from train.networks import (ActorCritic, Categorical, ControllerFeaturesActorCritic,
                            FeatureInput, MASKED_LOGIT)


class Agent:
    """The network of `config.method` and its adapters for `env`."""

    def __init__(self, config: TrainConfig, env):
        self.config, self.env = config, env
        self.method = config.method
        n = env.num_controllers
        if self.method != "ee-space" and n == 0:
            raise ConfigError(f"task {config.task!r} has no controllers: train it with method "
                              f"ee-space")
        # EE-Space acts in the env's own action space: a Gaussian, or for an env with
        # `discrete_actions` (a gymnax one, say) a categorical over those actions.
        self.discrete_actions = int(getattr(env, "discrete_actions", 0) or 0)
        self.gaussian = (self.method == "3-priority"
                         or (self.method == "ee-space" and not self.discrete_actions))
        self.combinations = (jnp.asarray(actions.valid_combinations(n))
                             if self.method == "3-combo" else None)
        if self.method == "ee-space":
            self.num_outputs = self.discrete_actions or env.action_size
        elif self.method == "3-combo":
            self.num_outputs = int(self.combinations.shape[0])
        else:
            self.num_outputs = n
        encoding = {"exp-single": n, "exp-multi": (NUM_SLOTS - 1) * n}.get(self.method, 0)
        self.input_size = env.observation_size + encoding
        self.network = (ControllerFeaturesActorCritic(config.features_pool)
                        if self.method == "exp-features"
                        else ActorCritic(self.num_outputs, self.gaussian, config.hidden))

    @property
    def expanded(self) -> bool:
        return self.config.expanded

    def init(self, key: jax.Array, state) -> dict:
        """Network parameters, initialised on the input built from one env `state`."""
        inputs, _ = self.policy_input(state.obs, state, jnp.zeros(NUM_SLOTS, jnp.int32), 0)
        return self.network.init(key, inputs)

    def policy_input(self, obs: jax.Array, state, selected: jax.Array, filled: int):
        """(network input, valid-action mask or None) at Expanded-MDP sub-step `filled` (0
        for the other methods): the normalised observation `obs` plus the method's encoding
        of the selections made so far. The repeat-masking rule masks actions, and so do
        the controllers an episode hides (`state.info[AVAILABLE]`, 3-Exp-Features under
        `train.envs.HidingControllers`; a state without it shows the whole bank)."""
        n, available = self.env.num_controllers, None
        if self.method == "exp-single":
            inputs = jnp.concatenate([obs, actions.single_hot(selected, filled, n)])
        elif self.method == "exp-multi":
            inputs = jnp.concatenate([obs, actions.multi_hot(selected, filled, n)])
        elif self.method == "exp-features":
            features = self.env.controller_features(state)
            made = (jnp.arange(NUM_SLOTS - 1) < filled).astype(jnp.float32)
            previous = jax.nn.one_hot(selected[:NUM_SLOTS - 1], n) @ features  # rows, no gather
            available = state.info.get(AVAILABLE)
            inputs = FeatureInput(obs, features, previous * made[:, None], made, available)
        else:
            inputs = obs
        mask = available
        if self.expanded and self.config.repeats == "mask":
            unrepeated = ~actions.repeat_mask(selected, filled, n)
            mask = unrepeated if available is None else unrepeated & available
        return inputs, mask

    def distribution(self, params, inputs, mask):
        """(action distribution, value) for one input; masked actions get no probability."""
        dist, value = self.network.apply(params, inputs)
        if mask is not None:
            dist = Categorical(jnp.where(mask, dist.logits, MASKED_LOGIT))
        return dist, value

    def repeat_penalty(self, selected: jax.Array, filled: int, action: jax.Array) -> jax.Array:
        """The original's reward for re-selecting a non-null controller (penalty rule only)."""
        if self.config.repeats != "penalty":
            return jnp.float32(0.0)
        repeated = actions.repeat_mask(selected, filled, self.env.num_controllers)[action]
        return -self.config.repeat_penalty * repeated.astype(jnp.float32)

    def selection(self, action: jax.Array) -> jax.Array:
        """The controller order (N_c bank indices, highest priority first) that a
        1-Ctrlr, 3-Priority or 3-Combo action selects."""
        if self.method == "1-ctrlr":
            return actions.single_controller(action)
        if self.method == "3-priority":
            return actions.top_priorities(action)
        if self.method == "3-combo":
            return self.combinations[action]
        raise ValueError(f"{self.method} has no one-action selection (EE-Space moves the "
                         f"end-effector; Expanded-MDP methods select over sub-steps)")

    def env_step(self, state, action: jax.Array):
        """One environment step from a non-expanded method's action."""
        if self.method == "ee-space":
            return self.env.step(state, action)
        return self.env.step_selection(state, self.selection(action))
