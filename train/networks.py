"""Policy and value networks (appendix C.2 and C.3) and their action distributions.

Networks take one unbatched input (callers `vmap`), so the controller-features network can
reduce over its controller axis without caring about batch axes.
"""

from __future__ import annotations

from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

MASKED_LOGIT = -1e9  # finite, so masked-out actions give no NaN in softmax or entropy


class Categorical(NamedTuple):
    logits: jax.Array

    def log_prob(self, action):
        return jnp.take_along_axis(jax.nn.log_softmax(self.logits), action[..., None], -1)[..., 0]

    def entropy(self):
        log_p = jax.nn.log_softmax(self.logits)
        return -jnp.sum(jnp.exp(log_p) * log_p, -1)

    def sample(self, key):
        return jax.random.categorical(key, self.logits)

    def mode(self):
        return jnp.argmax(self.logits, -1)


class Gaussian(NamedTuple):
    """Diagonal Gaussian; the action adapter clips samples to the action bounds."""

    mean: jax.Array
    log_std: jax.Array

    def log_prob(self, action):
        z = (action - self.mean) * jnp.exp(-self.log_std)
        return jnp.sum(-0.5 * z**2 - self.log_std - 0.5 * np.log(2 * np.pi), -1)

    def entropy(self):
        return jnp.sum(jnp.broadcast_to(self.log_std + 0.5 * np.log(2 * np.pi * np.e),
                                        self.mean.shape), -1)

    def sample(self, key):
        return self.mean + jnp.exp(self.log_std) * jax.random.normal(key, self.mean.shape)

    def mode(self):
        return self.mean


class FeatureInput(NamedTuple):
    """3-Exp-Features input: observation, every controller's features, the features of
    the selections made so far in this expanded step (zero rows where not yet made) and,
    where an episode hides controllers, which rows it shows (None: all)."""

    obs: jax.Array  # (D,)
    controllers: jax.Array  # (N, F)
    previous: jax.Array  # (N_c - 1, F)
    previous_mask: jax.Array  # (N_c - 1,) 1 where that selection was made
    available: jax.Array | None = None  # (N,) bool: False where the episode hides a row


def _init(gain: float):
    """Weights of std gain / sqrt(fan_in): the scale of stable-baselines' orthogonal init
    with that gain. (Orthogonal init itself, a QR per layer, hung XLA:CPU inside the
    seed-vmapped training program.)"""
    return nn.initializers.variance_scaling(gain**2, "fan_in", "normal")


def _mlp(x, width: int, layers: int = 2):
    for _ in range(layers):
        x = nn.tanh(nn.Dense(width, kernel_init=_init(np.sqrt(2)))(x))
    return x


class ActorCritic(nn.Module):
    """Separate policy and value MLPs of 2 x `hidden` (appendix C.2). Categorical logits
    over `num_outputs` actions, or a Gaussian over `num_outputs` dims with a learnt
    state-independent log std."""

    num_outputs: int
    gaussian: bool
    hidden: int = 256

    @nn.compact
    def __call__(self, obs):
        head = nn.Dense(self.num_outputs, kernel_init=_init(0.01))
        out = head(_mlp(obs, self.hidden))
        value = nn.Dense(1, kernel_init=_init(1.0))(_mlp(obs, self.hidden))
        if self.gaussian:
            log_std = self.param("log_std", nn.initializers.zeros, (self.num_outputs,))
            return Gaussian(out, log_std), value[0]
        return Categorical(out), value[0]


FEATURE_POOLS = ("sum", "mean")  # how 3-Exp-Features' value pools over the controllers


class ControllerFeaturesActorCritic(nn.Module):
    """3-Exp-Features (appendix C.3): a shared controller encoder (2 x 64) embeds every
    controller and each previous selection; an observation encoder (2 x 64) embeds the
    observation with the previous selections' embeddings; each controller's embedding
    joined with it is scored through one hidden layer of 32. The value is a linear map of
    those 32-d hidden outputs pooled over the controllers: their sum (`pool="sum"`, the
    paper's), whose scale grows with N, or their mean (`pool="mean"`), which a bank of
    any size, or the same bank with its rows repeated, leaves at one scale. Takes any
    number N. Rows that `x.available` hides are left out of the pool, so the value is the
    one the bank without them gives; their logits are the agent's to mask."""

    pool: str = "sum"

    @nn.compact
    def __call__(self, x: FeatureInput):
        encoder = _ControllerEncoder()
        previous = encoder(x.previous) * x.previous_mask[:, None]
        observed = _mlp(jnp.concatenate([x.obs, previous.ravel(), x.previous_mask]), 64)
        controllers = encoder(x.controllers)
        joined = jnp.concatenate(
            [controllers, jnp.broadcast_to(observed, (controllers.shape[0], 64))], -1)
        hidden = nn.tanh(nn.Dense(32, kernel_init=_init(np.sqrt(2)))(joined))
        logits = nn.Dense(1, kernel_init=_init(0.01))(hidden)[:, 0]
        shown = jnp.ones(hidden.shape[0], bool) if x.available is None else x.available
        pooled = jnp.where(shown[:, None], hidden, 0.0).sum(0)
        if self.pool == "mean":
            pooled = pooled / jnp.maximum(shown.sum(), 1)
        value = nn.Dense(1, kernel_init=_init(1.0))(pooled)[0]
        return Categorical(logits), value


class _ControllerEncoder(nn.Module):
    @nn.compact
    def __call__(self, features):
        return _mlp(features, 64)
