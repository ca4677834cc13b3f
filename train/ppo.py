"""PPO (Schulman et al. 2017) as the paper trains every method (section 3.3, appendix C.1).

`make_train(config)` returns a pure `train(key)`; `jax.jit(jax.vmap(train))(keys)` trains
every seed in one XLA program: rollout, GAE, the epochs of minibatch updates and the final
evaluation on every split all run inside one `lax.scan` over updates, with no host round
trip except a coarse progress callback. `make_segments` cuts the same run into segments
of `checkpoint_every` updates, one program call each, so that the host can checkpoint the
learner and its envs between them and a run can resume (`train.run`) into the same
result. With `env_shards` > 1 one seed's envs are split over the devices of mesh axis
ENV_AXIS (under `shard_map`): each device rolls out its share, and gradients, advantage
and observation statistics, episode counts and evaluation are averaged or summed over the
axis, so every device holds the same parameters.

Expanded-MDP methods (section 3.3) ask the policy N_c = 3 times per environment step, the
sub-steps synchronised across the batch, and step the physics once for every env after the
third: their rollouts hold 3 transitions per env step, rewarded 0 (or the repeat penalty)
on the first two, discounted per transition like any other MDP step.

The advantages and the value learn from the rewards times `reward_scaling`; progress,
curves and evaluation report returns in the task's units.

An episode cut off by its time limit is terminal in GAE under `time_limit="terminal"`
(stable-baselines' PPO2, the paper's implementation); under "bootstrap" its last
transition's reward gains gamma V(s_T), the value of the state it was cut off in.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax

from objctrl.compose import NUM_SLOTS
from tasks.base import evaluation_ids, finite_step
from train.agent import Agent
from train.config import TrainConfig
from train.envs import first_env, hiding_controllers, reset_done

ENV_AXIS = "envs"  # the mesh axis over which one seed's envs are split


def across_envs(reduce: Callable, x, env_axis: str | None):
    """`reduce(x, env_axis)` (e.g. `jax.lax.pmean`) over the env shards; x itself when the
    envs are not split."""
    return x if env_axis is None else jax.tree.map(lambda leaf: reduce(leaf, env_axis), x)


# ---- observation normalisation (running statistics) -----------------------------------
class RunningStats(NamedTuple):
    mean: jax.Array
    var: jax.Array
    count: jax.Array


def init_stats(size: int) -> RunningStats:
    return RunningStats(jnp.zeros(size), jnp.ones(size), jnp.float32(1e-4))


def update_stats(stats: RunningStats, batch: jax.Array, env_axis: str | None = None
                 ) -> RunningStats:
    """Merge a batch (M, D) into the running mean and variance (Chan et al.'s update); with
    `env_axis`, the batch is the union of every env shard's equal-sized part."""
    mean = across_envs(jax.lax.pmean, batch.mean(0), env_axis)
    var = across_envs(jax.lax.pmean, batch.var(0) + (batch.mean(0) - mean) ** 2, env_axis)
    count = across_envs(jax.lax.psum, jnp.float32(batch.shape[0]), env_axis)
    delta = mean - stats.mean
    total = stats.count + count
    m2 = stats.var * stats.count + var * count + delta**2 * stats.count * count / total
    return RunningStats(stats.mean + delta * count / total, m2 / total, total)


# Ours: the least standard deviation an observation entry is scaled by. An entry that
# training never varied (a wall corner every layout shares) has a variance near 0; without
# a floor, any change at test time (the same layout moved a millimetre) would read as the
# clip, +-10. With it, a 1 mm change reads as 0.1.
OBS_STD_FLOOR = 1e-2


def normalize(stats: RunningStats, obs: jax.Array) -> jax.Array:
    """`obs` standardised by the running statistics (the standard deviation floored at
    `OBS_STD_FLOOR`), clipped to +-10."""
    std = jnp.sqrt(jnp.maximum(stats.var, OBS_STD_FLOOR**2))
    return jnp.clip((obs - stats.mean) / std, -10.0, 10.0)


# ---- the PPO objective -----------------------------------------------------------------
class Transition(NamedTuple):
    inputs: Any  # the network's input (normalised), a pytree
    mask: Any  # valid-action mask, or None where no action is masked
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array
    done: jax.Array


def generalized_advantages(rewards, values, dones, last_value, gamma: float, lam: float):
    """GAE(gamma, lambda) over time-major (T, B) arrays; `dones[t]` ends the episode after
    step t. Returns (advantages, returns = advantages + values)."""

    def backward(carry, step):
        advantage, next_value = carry
        reward, value, done = step
        keep = 1.0 - done
        delta = reward + gamma * next_value * keep - value
        advantage = delta + gamma * lam * keep * advantage
        return (advantage, value), advantage

    _, advantages = jax.lax.scan(backward, (jnp.zeros_like(last_value), last_value),
                                 (rewards, values, dones), reverse=True)
    return advantages, advantages + values


def moments(x: jax.Array, env_axis: str | None = None) -> tuple[jax.Array, jax.Array]:
    """(mean, variance) of every element of `x`, over every env shard's equal-sized part."""
    mean = across_envs(jax.lax.pmean, x.mean(), env_axis)
    return mean, across_envs(jax.lax.pmean, jnp.mean((x - mean) ** 2), env_axis)


def explained_variance(values, returns, env_axis=None) -> jax.Array:
    """1 - Var(returns - values) / Var(returns) over a rollout (every env shard's): the share
    of the GAE returns' variance that the value function predicted before the update (1 a
    perfect critic, 0 no better than the returns' mean, below 0 worse)."""
    return 1.0 - (moments(returns - values, env_axis)[1]
                  / jnp.maximum(moments(returns, env_axis)[1], 1e-12))


def ppo_objective(log_prob, entropy, value, old_log_prob, old_value, advantages, returns,
                  clip, vf_coef: float, ent_coef: float, env_axis: str | None = None,
                  clip_value: bool = True):
    """Clipped surrogate + value loss - entropy bonus, as stable-baselines' PPO2 (the
    paper's implementation): advantages normalised per minibatch (over every env shard's
    part of it); with `clip_value`, the value clipped around its rollout estimate with the
    same range (PPO2's default), else its plain squared error."""
    mean, variance = moments(advantages, env_axis)
    advantages = (advantages - mean) / (jnp.sqrt(variance) + 1e-8)
    ratio = jnp.exp(log_prob - old_log_prob)
    policy_loss = -jnp.mean(jnp.minimum(ratio * advantages,
                                        jnp.clip(ratio, 1 - clip, 1 + clip) * advantages))
    value_error = (value - returns) ** 2
    if clip_value:
        value_clipped = old_value + jnp.clip(value - old_value, -clip, clip)
        value_error = jnp.maximum(value_error, (value_clipped - returns) ** 2)
    value_loss = 0.5 * jnp.mean(value_error)
    entropy = jnp.mean(entropy)
    loss = policy_loss + vf_coef * value_loss - ent_coef * entropy
    return loss, {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": entropy,
                  "approx_kl": 0.5 * jnp.mean((log_prob - old_log_prob) ** 2),
                  "clip_fraction": jnp.mean(jnp.abs(ratio - 1) > clip)}


def sum_clipped_apart(parts, max_norm: float):
    """The sum over the leading axis of `parts` (a gradient tree with one row per loss part)
    of each part clipped to global norm `max_norm` on its own: a large value loss then no
    longer shrinks the policy's step (with one clip over both, the policy's share can fall
    below Adam's epsilon)."""
    clip = optax.clip_by_global_norm(max_norm)
    clipped = [clip.update(jax.tree.map(lambda g: g[i], parts), clip.init(None))[0]
               for i in range(jax.tree.leaves(parts)[0].shape[0])]
    return jax.tree.map(lambda *g: sum(g), *clipped)


def clip_range(config: TrainConfig, update_index, epoch_index) -> jax.Array:
    """Appendix C.1: the clip range decays by `clip_decay` after every epoch, to `clip_min`;
    an epoch is a pass over the batch or a whole update, as `config.clip_decay_every` says."""
    decays = (update_index * config.update_epochs + epoch_index
              if config.clip_decay_every == "epoch" else update_index)
    return jnp.maximum(config.clip_min, config.clip * config.clip_decay ** decays)


# ---- acting ----------------------------------------------------------------------------
def end_nonfinite_steps(states):
    """Batched `states` in which an env whose step returned a non-finite observation or
    reward has ended its episode there, as with reward 0 and no success (its observation
    and metrics zeroed; the rollout resets it like any finished env), and a flag per env
    saying which did. So one env's blown-up physics never reaches the observation
    statistics, the advantages or the gradients."""
    bad = ~finite_step(states)
    clean = lambda x: jnp.where(bad.reshape(bad.shape + (1,) * (x.ndim - 1)),
                                jnp.zeros_like(x), x)
    return states.replace(obs=clean(states.obs), reward=clean(states.reward),
                          done=jnp.where(bad, jnp.ones_like(states.done), states.done),
                          metrics=jax.tree.map(clean, states.metrics)), bad


def policy_step(agent: Agent, params, stats: RunningStats, states, key, deterministic: bool):
    """Every env's policy acts once (N_c times for an Expanded-MDP method, then the physics
    steps once): (next states, transitions with leading axis of policy steps, a flag per
    env whose step was not finite: `end_nonfinite_steps`)."""
    num_envs = states.done.shape[0]
    obs = jax.vmap(normalize, (None, 0))(stats, states.obs)

    def act(selected, filled, key):
        inputs, mask = jax.vmap(agent.policy_input, (0, 0, 0, None))(obs, states, selected, filled)
        dist, value = jax.vmap(agent.distribution, (None, 0, 0))(params, inputs, mask)
        action = dist.mode() if deterministic else dist.sample(key)
        return inputs, mask, action, dist.log_prob(action), value

    selected = jnp.zeros((num_envs, NUM_SLOTS), jnp.int32)
    keys = jax.random.split(key, NUM_SLOTS)
    if not agent.expanded:
        parts = act(selected, 0, keys[0])
        next_states, nonfinite = end_nonfinite_steps(jax.vmap(agent.env_step)(states, parts[2]))
        return next_states, jax.tree.map(lambda x: x[None], Transition(
            *parts, next_states.reward, next_states.done)), nonfinite
    steps, penalties = [], []
    for filled in range(NUM_SLOTS):
        parts = act(selected, filled, keys[filled])
        penalties.append(jax.vmap(agent.repeat_penalty, (0, None, 0))(selected, filled, parts[2]))
        selected = selected.at[:, filled].set(parts[2])
        steps.append(parts)
    next_states, nonfinite = end_nonfinite_steps(
        jax.vmap(agent.env.step_selection)(states, selected))
    zeros = jnp.zeros(num_envs)
    rewards = penalties[:-1] + [penalties[-1] + next_states.reward]
    dones = [zeros] * (NUM_SLOTS - 1) + [next_states.done]
    transitions = [Transition(*p, r, d) for p, r, d in zip(steps, rewards, dones)]
    return next_states, jax.tree.map(lambda *x: jnp.stack(x), *transitions), nonfinite


def initial_value(agent: Agent, params, stats: RunningStats, states) -> jax.Array:
    """V of each env's current state at its first selection sub-step (GAE's bootstrap)."""
    obs = jax.vmap(normalize, (None, 0))(stats, states.obs)
    selected = jnp.zeros((states.done.shape[0], NUM_SLOTS), jnp.int32)
    inputs, mask = jax.vmap(agent.policy_input, (0, 0, 0, None))(obs, states, selected, 0)
    return jax.vmap(agent.distribution, (None, 0, 0))(params, inputs, mask)[1]


def evaluate(agent: Agent, params, stats: RunningStats, key, episodes: int,
             deterministic: bool = True) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Success rate per configuration (ids in `evaluation_ids` order) of the policy's mode
    (or, with `deterministic=False`, its samples) over `episodes` episodes each (an
    episode counts once it succeeds), how many of the episodes ran out of the physics'
    contact room (`tasks.physics`), and the mean episode return per configuration. The
    starts depend on `key` alone."""
    env = agent.env
    ids = evaluation_ids(env)
    config_ids = jnp.repeat(jnp.asarray(ids), episodes)
    reset_key, key = jax.random.split(key)
    states = jax.vmap(env.reset_to)(jax.random.split(reset_key, len(config_ids)), config_ids)

    def step(carry, key):
        states, alive, solved, total = carry
        states, _, _ = policy_step(agent, params, stats, states, key, deterministic)
        solved = solved | (alive & (states.metrics["success"] > 0))
        total = total + jnp.where(alive, states.reward, 0.0)
        return (states, alive & (states.done == 0), solved, total), None

    zeros = jnp.zeros(len(config_ids))
    start = (states, jnp.ones(len(config_ids), bool), zeros.astype(bool), zeros)
    (states, _, solved, total), _ = jax.lax.scan(step, start,
                                                 jax.random.split(key, env.episode_length))
    per_config = lambda x: x.reshape(len(ids), episodes).mean(1)
    return per_config(solved), states.metrics["overflow"].sum(), per_config(total)


# ---- training ----------------------------------------------------------------------------
class Learner(NamedTuple):
    """What carries from one training segment to the next: the learner's whole state."""

    params: Any
    opt_state: Any
    obs_stats: RunningStats
    key: jax.Array  # the rollouts' and minibatches' key, split at every env step and epoch
    reset_key: jax.Array  # the first envs are reset from it, envs restarted at a later
    #                       update from it folded with that update (`Segments.restart`)
    episodes: jax.Array  # (latest ended episodes' mean return, episodes seen) so far


class Rollouts(NamedTuple):
    """The envs between two segments, mid-episode: what the next segment steps on from."""

    states: Any  # the envs' `brax.envs.State`s
    episode_return: jax.Array  # each env's return so far in its running episode


class TrainOutput(NamedTuple):
    params: Any
    obs_stats: RunningStats
    curves: dict  # per update: env_steps, success, return (of the latest update in which
    # episodes ended), episodes (ended in the update), episodes_seen (so far),
    # losses, finite, and nonfinite_steps (env steps ended by `end_nonfinite_steps`)
    eval_success: jax.Array  # (C,) the policy's mode, per configuration (`evaluation_ids`)
    eval_sampled_success: jax.Array  # (C,) the policy's samples, on the same starts
    eval_overflowed: jax.Array  # evaluation episodes that ran out of contact room
    eval_return: jax.Array  # (C,) the policy's mode, mean episode return per configuration
    eval_sampled_return: jax.Array  # (C,) the policy's samples, on the same starts


class Segments(NamedTuple):
    """A training run as pure pieces: `start(key) -> (Learner, Rollouts)`, the fresh
    learner and its envs just reset; `run(learner, rollouts, first_update) -> (learner,
    rollouts, curves)`, `segment_updates` updates from update index `first_update` on,
    the envs going on from `rollouts`; `restart(learner, first_update) -> Rollouts`, envs
    reset afresh for a segment whose envs were lost; `finish(learner) -> TrainOutput`
    (without curves), the final evaluation; `env`, the env they step (under
    `HidingControllers` where the config hides controllers)."""

    start: Callable
    run: Callable
    restart: Callable
    finish: Callable
    env: Any


def make_train(config: TrainConfig, env, progress: Callable | None = None, env_shards: int = 1):
    """A pure `train(key) -> TrainOutput` for one seed of `config` on `env`: all of its
    updates in one segment.

    `progress(update, env_steps, success, episode_return, episodes_seen)` is called from
    inside the program about `config.progress_lines` times per seed (by every env shard).
    With `env_shards` > 1, `train` must run under `shard_map` over a mesh axis ENV_AXIS of that
    size: each shard steps `num_envs / env_shards` envs (see the module docstring).
    """
    segments = make_segments(config, env, config.num_updates, progress, env_shards)

    def train(key):
        learner, _, curves = segments.run(*segments.start(key), 0)
        return segments.finish(learner)._replace(curves=curves)

    return train


def make_segments(config: TrainConfig, env, segment_updates: int,
                  progress: Callable | None = None, env_shards: int = 1) -> Segments:
    """`make_train`'s run cut into segments of `segment_updates` updates, between which
    the host may checkpoint the `Learner` and the `Rollouts`. A segment's envs go on where
    the last one's stopped, mid-episode, so a run in segments, resumed at any boundary or
    not, is the run in one piece, bit for bit; only where the envs are lost (`restart`)
    does a segment begin on fresh resets, drawn from the learner's reset key folded with
    its first update. Under `config.hide_controllers` the training episodes hide
    controllers (`train.envs.HidingControllers`); the evaluation's do not."""
    if config.num_envs % env_shards or config.batch_size % (env_shards * config.num_minibatches):
        raise ValueError(f"num_envs={config.num_envs} with {config.num_minibatches} minibatches "
                         f"does not split into {env_shards} equal env shards")
    env_axis = ENV_AXIS if env_shards > 1 else None
    env = hiding_controllers(env, config)
    agent = Agent(config, env)
    adam = optax.adam(config.learning_rate, eps=1e-5)
    optimizer = (optax.chain(optax.clip_by_global_norm(config.max_grad_norm), adam)
                 if config.grad_clip == "joint" else adam)
    num_envs, num_steps = config.num_envs // env_shards, config.num_steps
    batch_size = config.batch_size // env_shards
    policy_steps = num_steps * config.policy_steps_per_env_step
    progress_every = max(1, config.num_updates // config.progress_lines)

    def loss_fn(params, batch: Transition, advantages, returns, clip):
        dist, value = jax.vmap(agent.distribution, (None, 0, 0))(params, batch.inputs, batch.mask)
        return ppo_objective(dist.log_prob(batch.action), dist.entropy(), value, batch.log_prob,
                             batch.value, advantages, returns, clip, config.vf_coef,
                             config.ent_coef, env_axis, config.value_clip == "policy")

    def loss_parts(params, batch: Transition, advantages, returns, clip):
        """(the policy's part of the loss, the value's part), and the loss's metrics."""
        _, metrics = loss_fn(params, batch, advantages, returns, clip)
        return jnp.stack([metrics["policy_loss"] - config.ent_coef * metrics["entropy"],
                          config.vf_coef * metrics["value_loss"]]), metrics

    def gradient(params, batch, clip):
        """The minibatch's gradient (averaged over env shards) and metrics; under
        `grad_clip="apart"` the sum of its policy and value parts, each clipped to
        max_grad_norm (`sum_clipped_apart`), the optimizer then clipping nothing."""
        if config.grad_clip == "joint":
            grads, metrics = jax.grad(loss_fn, has_aux=True)(params, *batch, clip)
            return across_envs(jax.lax.pmean, (grads, metrics), env_axis)
        parts, metrics = jax.jacrev(loss_parts, has_aux=True)(params, *batch, clip)
        parts, metrics = across_envs(jax.lax.pmean, (parts, metrics), env_axis)
        return sum_clipped_apart(parts, config.max_grad_norm), metrics

    def start(key) -> tuple[Learner, Rollouts]:
        init_key, reset_key, key = jax.random.split(key, 3)
        if env_axis is not None:  # the same parameters everywhere, each shard its own envs
            shard = jax.lax.axis_index(env_axis)
            reset_key, key = jax.random.fold_in(reset_key, shard), jax.random.fold_in(key, shard)
        rollouts = fresh_envs(reset_key, 0)
        params = agent.init(init_key, first_env(env, rollouts.states))
        no_episode_yet = jnp.zeros(2)  # (return, episodes seen)
        return Learner(params, optimizer.init(params), init_stats(env.observation_size), key,
                       reset_key, no_episode_yet), rollouts

    def fresh_envs(reset_key, first_update) -> Rollouts:
        """Every env reset from `reset_key` (folded with `first_update` after the first)."""
        reset_key = jnp.where(first_update == 0, reset_key,
                              jax.random.fold_in(reset_key, first_update))
        return Rollouts(jax.vmap(env.reset)(jax.random.split(reset_key, num_envs)),
                        jnp.zeros(num_envs))

    def restart(learner: Learner, first_update) -> Rollouts:
        return fresh_envs(learner.reset_key, first_update)

    def env_step(carry, _):
        params, opt_state, stats, states, episode_return, key = carry
        key, step_key, reset_key = jax.random.split(key, 3)
        next_states, transitions, nonfinite = policy_step(agent, params, stats, states,
                                                          step_key, False)
        episode_return = episode_return + transitions.reward.sum(0)  # the task's units
        transitions = transitions._replace(reward=transitions.reward * config.reward_scaling)
        if config.time_limit == "bootstrap":  # a time limit truncates: bootstrap through it
            truncated = next_states.info["truncation"]
            bootstrap = config.gamma * initial_value(agent, params, stats, next_states)
            transitions = transitions._replace(
                reward=transitions.reward.at[-1].add(truncated * bootstrap))
        done = next_states.done
        metrics = next_states.metrics
        episode_ends = jnp.stack([done.sum(), (done * metrics["success"]).sum(),
                                  (done * episode_return).sum(),
                                  (done * metrics["overflow"]).sum(), nonfinite.sum()])
        carry = (params, opt_state, stats, reset_done(env, next_states, reset_key),
                 episode_return * (1 - done), key)
        return carry, (transitions, states.obs, episode_ends)

    def update(carry, update_index):
        runner, (last_return, seen) = carry
        runner, (transitions, raw_obs, episode_ends) = jax.lax.scan(env_step, runner, None,
                                                                    num_steps)
        params, opt_state, stats, states, episode_return, key = runner
        transitions = jax.tree.map(lambda x: x.reshape((policy_steps,) + x.shape[2:]),
                                   transitions)
        last_value = initial_value(agent, params, stats, states)
        advantages, returns = generalized_advantages(
            transitions.reward, transitions.value, transitions.done, last_value,
            config.gamma, config.gae_lambda)
        stats = update_stats(stats, raw_obs.reshape(-1, raw_obs.shape[-1]), env_axis)

        def epoch(carry, epoch_index):
            params, opt_state, key = carry
            key, permute_key = jax.random.split(key)
            order = jax.random.permutation(permute_key, batch_size)
            shuffle = lambda x: x.reshape((batch_size,) + x.shape[2:])[order].reshape(
                (config.num_minibatches, -1) + x.shape[2:])
            minibatches = jax.tree.map(shuffle, (transitions, advantages, returns))
            clip = clip_range(config, update_index, epoch_index)

            def minibatch(carry, batch):
                params, opt_state = carry
                grads, metrics = gradient(params, batch, clip)
                updates, opt_state = optimizer.update(grads, opt_state)
                return (optax.apply_updates(params, updates), opt_state), metrics

            (params, opt_state), metrics = jax.lax.scan(minibatch, (params, opt_state),
                                                        minibatches)
            return (params, opt_state, key), metrics

        (params, opt_state, key), metrics = jax.lax.scan(
            epoch, (params, opt_state, key), jnp.arange(config.update_epochs))
        episodes, successes, return_sum, overflows, nonfinite = across_envs(
            jax.lax.psum, episode_ends.sum(0), env_axis)
        # The return of the latest update in which episodes ended (0 before any has).
        last_return = jnp.where(episodes > 0, return_sum / jnp.maximum(episodes, 1.0),
                                last_return)
        seen = seen + episodes
        curve = {"env_steps": (update_index + 1) * config.env_steps_per_update,
                 "success": successes / jnp.maximum(episodes, 1.0),
                 "return": last_return,
                 "episodes": episodes,
                 "episodes_seen": seen,
                 "overflowed_episodes": overflows,
                 "nonfinite_steps": nonfinite,
                 "explained_variance": explained_variance(transitions.value, returns, env_axis),
                 **jax.tree.map(jnp.mean, metrics),
                 "finite": jnp.all(jnp.array([jnp.all(jnp.isfinite(leaf)) for leaf in
                                              jax.tree.leaves((metrics, params))]))}
        if progress is not None:
            jax.lax.cond((update_index + 1) % progress_every == 0,
                         lambda: jax.debug.callback(progress, update_index + 1,
                                                    curve["env_steps"], curve["success"],
                                                    last_return, seen),
                         lambda: None)
        runner = (params, opt_state, stats, states, episode_return, key)
        return (runner, (last_return, seen)), curve

    def run(learner: Learner, rollouts: Rollouts, first_update):
        runner = (learner.params, learner.opt_state, learner.obs_stats, rollouts.states,
                  rollouts.episode_return, learner.key)
        (runner, (last_return, seen)), curves = jax.lax.scan(
            update, (runner, (learner.episodes[0], learner.episodes[1])),
            first_update + jnp.arange(segment_updates))
        params, opt_state, stats, states, episode_return, key = runner
        return (Learner(params, opt_state, stats, key, learner.reset_key,
                        jnp.stack([last_return, seen])), Rollouts(states, episode_return),
                curves)

    def finish(learner: Learner) -> TrainOutput:
        params, stats, key = learner.params, learner.obs_stats, learner.key
        # The mode and the samples on the same starts (the starts depend on the key alone).
        mode, mode_overflowed, mode_return = evaluate(agent, params, stats, key,
                                                      config.eval_episodes)
        sampled, sampled_overflowed, sampled_return = evaluate(
            agent, params, stats, key, config.eval_episodes, deterministic=False)
        mean = lambda x: across_envs(jax.lax.pmean, x, env_axis)
        return TrainOutput(params, stats, None, mean(mode), mean(sampled),
                           across_envs(jax.lax.psum, mode_overflowed + sampled_overflowed,
                                       env_axis), mean(mode_return), mean(sampled_return))

    return Segments(start, run, restart, finish, env)
