"""The smoke tier (`make smoke`, run first): every registered task takes a policy step
under composed controllers and one PPO update trains, each compiled once, in a few
minutes on a CPU."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tasks
from train import ppo
from train.config import make_config

pytestmark = pytest.mark.smoke


BATCH = 8  # envs, as the task tests' batched programs (their resets compile once for both)


@pytest.mark.parametrize("task", tasks.names())
def test_every_task_takes_a_finite_step(task):
    env = tasks.make(task)
    states = jax.jit(jax.vmap(env.reset_to))(jax.random.split(jax.random.PRNGKey(0), BATCH),
                                             jnp.arange(BATCH) % len(env.config_names))
    orders = jnp.tile(jnp.array([1, 0, 0], jnp.int32), (BATCH, 1))  # a controller, then nulls
    states = jax.jit(jax.vmap(env.step_selection))(states, orders)
    assert states.obs.shape == (BATCH, env.observation_size)
    assert bool(jnp.all(jnp.isfinite(states.obs))) and bool(jnp.all(jnp.isfinite(states.reward)))


def test_one_ppo_update_trains():
    config = make_config("reach1d", "exp-single", "cpu", seeds=2, num_envs=4, num_steps=8,
                         num_minibatches=2, total_env_steps=32, eval_episodes=1)
    env, keys = tasks.make("reach1d"), jax.random.split(jax.random.PRNGKey(0), 2)
    segments = ppo.make_segments(config, env, config.num_updates)
    before, _ = segments.start(keys[0])  # seed 0's initial learner
    out = jax.jit(jax.vmap(ppo.make_train(config, env)))(keys)
    assert np.asarray(out.curves["finite"]).all()
    changed = [not np.array_equal(a[0], b) for a, b in zip(jax.tree.leaves(out.params),
                                                          jax.tree.leaves(before.params))]
    assert any(changed)


def test_random_selections_report_the_exploration_baseline(capsys):
    from experiments.probes.random_selections import main

    assert main(["--task", "reach1d", "--envs", "4"]) == 0
    out = capsys.readouterr().out
    assert "reach1d: 4 episodes of" in out and "success in" in out


def test_a_fixed_top_slot_holds_its_controller_at_every_step(capsys):
    """Reach1D: uniform selections reach every goal within the episode; with the origin's
    attractor held at the top priority, the point is drawn to 0 and only the goals it
    passes on the way are reached. A bad pair is a one-line error."""
    from experiments.probes.random_selections import main

    def success(*fix):
        assert main(["--task", "reach1d", "--envs", "16", *fix]) == 0
        return float(capsys.readouterr().out.split("success in ")[1].split()[0])

    assert success() == 1.0
    assert success("--fix", "0=pos-to-origin") < 0.8
    with pytest.raises(SystemExit):
        main(["--task", "reach1d", "--fix", "3=pos-to-goal"])
    assert "--fix '3=pos-to-goal': expected SLOT=CONTROLLER" in capsys.readouterr().err


def test_a_random_episode_returns_the_rewards_up_to_its_end():
    """Reach1D with the goal's attractor held at the top: every episode reaches its goal,
    and its return is the progress made, the alive penalty of the steps taken and one
    success bonus; the steps after the episode ends add nothing."""
    from experiments.probes.random_selections import random_episode

    env = tasks.make("reach1d")
    fixed = {0: env.controller_names.index("pos-to-goal")}
    start, steps, returns = random_episode(env, 8, jax.random.PRNGKey(0), fixed)
    ended = np.argmax(steps["success"] > 0, axis=0)
    assert steps["success"].max(0).all() and (ended < env.episode_length - 1).all()
    final = steps["goal_distance"][ended, np.arange(8)]
    expected = 10.0 * (start["goal_distance"] - final) - 0.1 * (ended + 1) + 10.0
    np.testing.assert_allclose(returns, expected, rtol=1e-5)


def test_experiment_hooks_a_task_lacks_are_refused_in_one_line(capsys, tmp_path):
    from experiments.pictures import rollout

    assert rollout.main(["--task", "reach1d", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has no scripted policy" in err


ENTRY_POINTS = ("train.cli", "experiments.tables.sweep", "experiments.tables.report",
                "experiments.plan.runner", "experiments.plan.artifacts",
                "experiments.studies.transfer", "experiments.studies.unseen_controllers",
                "experiments.probes.scripted", "experiments.probes.random_selections",
                "experiments.probes.key_slip", "experiments.probes.selection_sequences",
                "experiments.probes.fingerprint", "experiments.speed.bench",
                "experiments.speed.solver_cost", "experiments.pictures.rollout",
                "experiments.device.transport")


@pytest.mark.parametrize("module", ENTRY_POINTS)
def test_every_entry_point_builds_its_parser_from_the_shared_one(module, capsys):
    """Each `python -m` entry point's parser comes from `train.cli.entry_parser`: its usage
    names the command a user types."""
    import importlib

    command = {"train.cli": "train", "experiments.plan.runner": "experiments.plan"}.get(
        module, module)
    with pytest.raises(SystemExit) as ended:
        importlib.import_module(module).main(["--help"])
    assert ended.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m {command} ")
