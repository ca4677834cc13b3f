"""The Brax PPO peer of `make bench` (experiments/speed/brax_peer.py): its reset wrapper hands
Brax fresh episodes with the finished step's metrics, and Brax's PPO solves Reach1D with
the sizes our own PPO solves it with (tests/test_ppo.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from experiments.speed.brax_peer import FreshResetWrapper, steady_rate, train_brax_ppo
from train.config import make_config
from train.envs import make_env


def test_fresh_reset_keeps_the_finished_steps_metrics_and_restarts_the_env():
    env = FreshResetWrapper(make_env("reach1d"))
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 64))
    step = jax.jit(env.step)
    toward_goal = lambda s: jnp.sign(s.obs[:, 1:] - s.obs[:, :1])  # EE-Space action
    solved = 0
    for _ in range(20):
        state = step(state, toward_goal(state))
        done = np.asarray(state.done) > 0
        # the finished step's success stays visible, while the env already holds a fresh
        # episode: its step counter is back to 0 and its observation is the new start
        solved += (done & (np.asarray(state.metrics["success"]) > 0)).sum()
        assert np.all(np.asarray(state.info["steps"])[done] == 0)
        assert np.all(np.asarray(state.info["episode_done"]) == done)
        np.testing.assert_array_equal(np.asarray(state.obs)[:, 0],
                                      np.asarray(state.pipeline_state["position"]))
    assert solved >= 64  # every env solves at least one episode in 20 steps


def test_brax_ppo_solves_reach1d_with_our_sizes():
    config = make_config("reach1d", "ee-space", "cpu", seeds=1, num_envs=32,
                         total_env_steps=32_000, num_minibatches=4)
    result = train_brax_ppo(config, num_evals=3, eval_envs=32)
    assert result["eval_curve"][0][1] < 0.5 and result["final_success"] >= 0.95
    assert result["train_curve"] and result["env_steps_per_s"] > 0


def test_steady_rate_leaves_out_the_epochs_that_compiled():
    assert steady_rate([1.6e3, 2.2e3, 3.2e4, 3.4e4]) == 3.2e4  # Brax's 4 epochs of 5 evals
    assert steady_rate([500.0]) == 500.0 and np.isnan(steady_rate([]))
