"""Brax's own PPO (`brax.training.agents.ppo.train`) on a block task's EE-Space action
space: the peer that `make bench` sets our PPO beside, with the same number of envs,
unroll length (our `num_steps`), env steps per update, minibatches, epochs, discount,
lambda, learning rate, entropy and value coefficients, gradient clip, observation
normalisation and 2x256 tanh networks (`train/config.py`)."""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State, Wrapper

from train.config import TrainConfig
from train.envs import make_train_env, where_done


def replicate(value, devices):
    """`jax.device_put_replicated`, which JAX removed and Brax 0.14 still calls: one copy
    of `value` per device along a new leading axis, as `pmap` takes it."""
    return jax.device_put(jax.tree.map(lambda x: jnp.stack([x] * len(devices)), value))


class FreshResetWrapper(Wrapper):
    """Vectorised env whose finished episodes restart from a fresh `reset` (a new
    configuration, start and controller state), as our PPO's rollouts do; Brax's own
    AutoResetWrapper would return every env to its first start and keep the task's
    progress metrics of the episode that ended. A finished step shows its own metrics
    (Brax's evaluator reads success there); the fresh episode's wait in `info` until the
    next step, whose progress reward is measured from them. The env ends its own
    episodes; the episode sums Brax's training metrics read (`episode_metrics`,
    `episode_done`) are kept as Brax's EpisodeWrapper keeps them."""

    def reset(self, rng: jax.Array) -> State:
        state = jax.vmap(self.env.reset)(rng)
        zeros = jnp.zeros(rng.shape[0])
        state.info.update(reset_key=rng, episode_done=zeros, fresh_metrics=dict(state.metrics),
                          episode_metrics={name: zeros for name in
                                           ("sum_reward", "length", *state.metrics)})
        return state

    def step(self, state: State, action: jax.Array) -> State:
        keys = jax.vmap(jax.random.split)(state.info["reset_key"])
        restarted = state.info["episode_done"] > 0
        state = state.replace(metrics={**state.metrics, **{
            name: jnp.where(restarted, fresh, state.metrics[name])
            for name, fresh in state.info["fresh_metrics"].items()}})
        state = jax.vmap(self.env.step)(state, action)
        keep = 1.0 - state.info["episode_done"]
        increments = {"sum_reward": state.reward, "length": jnp.ones_like(state.reward),
                      **state.metrics}
        episode_metrics = {name: total * keep + increments[name]
                           for name, total in state.info["episode_metrics"].items()}
        fresh = jax.vmap(self.env.reset)(keys[:, 0])
        chosen = where_done(self.env, state.done > 0, fresh,
                            state.replace(info={k: state.info[k] for k in fresh.info}))
        info = {**state.info,  # keeps what outer wrappers (Brax's evaluator) keep there
                **chosen.info, "reset_key": keys[:, 1], "episode_done": state.done,
                "episode_metrics": episode_metrics, "fresh_metrics": fresh.metrics}
        return state.replace(pipeline_state=chosen.pipeline_state, obs=chosen.obs, info=info)


def with_numpy_arguments(update_episode_metrics):
    """Brax's `EpisodeMetricsLogger.update_episode_metrics` given numpy arrays, as it was
    written for: it picks finished episodes by boolean indexing, and under this JAX its
    `jax.debug.callback` hands it jax Arrays, so every new count of finished episodes
    compiled a gather eagerly (hundreds of small compiles, which slowed Brax's timed
    epochs about 5x on Reach1D). Same means, no compiles."""

    @functools.wraps(update_episode_metrics)
    def update(self, episode_metrics, dones, train_metrics):
        return update_episode_metrics(self, *jax.device_get((episode_metrics, dones,
                                                             train_metrics)))
    return update


def steady_rate(epoch_rates: list[float]) -> float:
    """Env steps per second of Brax's training epochs once compiled: the median of the
    epochs' `training/sps` after the first. Brax's pmapped epoch compiles on its first
    and its second call, so the first two epochs' rates include compiling; from 4 epochs
    on (5 evaluations) the median leaves both out. The one epoch's rate where there is only
    one; NaN where none."""
    steady = epoch_rates[1:] or epoch_rates
    return float(np.median(steady)) if steady else float("nan")


def train_brax_ppo(config: TrainConfig, num_evals: int = 5, eval_envs: int = 128) -> dict:
    """Brax PPO on `config.task` with `config`'s sizes (one seed, `config.seed`): env steps
    per second of its training epochs after the first (`steady_rate`); its train-rollout
    success once per update of `config.env_steps_per_update` env steps, as (env steps,
    success, seconds since the start), like our curves; its deterministic evaluation (on
    the train split) likewise."""
    from brax.training import logger
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    shim = not hasattr(jax, "device_put_replicated")
    if shim:
        jax.device_put_replicated = replicate
    if config.method != "ee-space":
        raise ValueError(f"Brax's PPO acts in EE-Space only, not {config.method}")
    if config.num_envs % config.num_minibatches:
        raise ValueError(f"Brax's minibatches are whole env sequences: num_minibatches="
                         f"{config.num_minibatches} must divide num_envs={config.num_envs}")
    env = make_train_env(config)
    record = {"train": [], "eval": [], "sps": []}
    start = time.perf_counter()
    network = functools.partial(ppo_networks.make_ppo_networks,
                                policy_hidden_layer_sizes=(config.hidden,) * 2,
                                value_hidden_layer_sizes=(config.hidden,) * 2,
                                activation=jax.nn.tanh)

    def progress(steps, metrics):
        seconds = time.perf_counter() - start
        if "episode/success" in metrics:
            record["train"].append((int(steps), float(metrics["episode/success"]), seconds))
        if "eval/episode_success" in metrics:
            record["eval"].append((int(steps), float(metrics["eval/episode_success"]), seconds))
        if "training/sps" in metrics:
            record["sps"].append(float(metrics["training/sps"]))

    logged = logger.EpisodeMetricsLogger.update_episode_metrics
    logger.EpisodeMetricsLogger.update_episode_metrics = with_numpy_arguments(logged)
    try:
        ppo.train(environment=env,
                  num_timesteps=config.num_updates * config.env_steps_per_update,
                  episode_length=env.episode_length, num_envs=config.num_envs,
                  wrap_env_fn=lambda env, **_: FreshResetWrapper(env),
                  learning_rate=config.learning_rate, entropy_cost=config.ent_coef,
                  discounting=config.gamma, unroll_length=config.num_steps,
                  batch_size=config.num_envs // config.num_minibatches,
                  num_minibatches=config.num_minibatches,
                  num_updates_per_batch=config.update_epochs,
                  normalize_observations=True, clipping_epsilon=config.clip,
                  gae_lambda=config.gae_lambda, max_grad_norm=config.max_grad_norm,
                  vf_loss_coefficient=config.vf_coef, network_factory=network, seed=config.seed,
                  num_evals=num_evals, num_eval_envs=eval_envs, deterministic_eval=True,
                  log_training_metrics=True, training_metrics_steps=config.env_steps_per_update,
                  max_devices_per_host=1, progress_fn=progress)
    finally:
        logger.EpisodeMetricsLogger.update_episode_metrics = logged
    return {"name": f"{config.task}-brax-ppo-ee-space", "batch": config.num_envs,
            "env_steps_per_s": steady_rate(record["sps"]),
            "train_curve": record["train"], "eval_curve": record["eval"],
            "final_success": record["eval"][-1][1], "device_put_replicated_shim": shim}
