"""A task is one module: a toy task written here on the contract (tasks.base.Task) trains
with PPO and is benchmarked by the bench's env row, and a plain Brax `Env` trains through
the CLI by its import path, with no edit outside this file."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

import tasks
from experiments.speed.bench import bench_env
from objctrl import controllers as ctrl
from objctrl.compose import compose, init_integrals
from tasks.base import Task, end_policy_step, evaluation_ids
from train import ppo
from train.cli import main as cli
from train.config import METHODS, ConfigError, make_config


class Slide(Task):
    """A point on a line reaching x = 0.5: two configurations, null and two position
    controllers composed by objctrl."""

    config_names = ("near", "far")
    controller_names = ("null", "to-goal", "to-origin")
    episode_length = 8
    observation_size = 1
    action_size = 1
    backend = "jax"

    def split_ids(self, split):
        return np.array({"train": [0], "test-small": [1]}.get(split, []), np.int64)

    def reset(self, rng):
        return self.reset_to(rng, jnp.int32(0))

    def reset_to(self, rng, config_id):
        x = jax.random.uniform(rng, minval=-1.0, maxval=0.0) - 0.5 * config_id
        return self._state(x, jnp.int32(0), jnp.float32(0.0)).replace(
            info={"steps": jnp.int32(0), "truncation": jnp.float32(0.0), "config": config_id})

    def step(self, state, action):
        return self._move(state, 0.3 * jnp.clip(action[0], -1.0, 1.0))

    def step_selection(self, state, order):
        bank, ee = self._bank(), self._ee(state)
        return self._move(state, compose(bank, order, ee, init_integrals())[0][0])

    def controller_features(self, state):
        return ctrl.features(self._bank(), self._ee(state), force_scale=1.0)

    def _bank(self):
        x = jnp.array([1.0, 0.0, 0.0])
        return ctrl.concatenate([ctrl.null(), ctrl.position_along_axis(0.5 * x, x, 1.0, 0.3),
                                 ctrl.position_along_axis(0 * x, x, 1.0, 0.3)])

    def _ee(self, state):
        return ctrl.EndEffectorState(position=jnp.array([state.obs[0], 0.0, 0.0]),
                                     rotation=jnp.eye(3), force=jnp.zeros(3))

    def _state(self, x, steps, reward):
        success = (jnp.abs(x - 0.5) < 0.05).astype(jnp.float32)
        return State(pipeline_state=None, obs=x[None], reward=reward,
                     done=jnp.maximum(success, (steps >= self.episode_length).astype(float)),
                     metrics={"success": success, "overflow": jnp.float32(0.0)}, info={})

    def _move(self, state, dx):
        x, steps = state.obs[0] + dx, state.info["steps"] + 1
        before = jnp.abs(state.obs[0] - 0.5)
        next_state = self._state(x, steps, 10.0 * (before - jnp.abs(x - 0.5)))
        truncated = next_state.done * (1 - next_state.metrics["success"])
        return next_state.replace(info={**state.info, "steps": steps, "truncation": truncated})


class Drift(Env):
    """A plain Brax `Env`: a point pushed by its action toward 0, rewarded -|x|; it never
    ends its own episodes."""

    observation_size = 1
    action_size = 1
    backend = "jax"
    episode_length = 50  # the time limit the trainer applies (tasks.base.Adapted)

    def reset(self, rng):
        x = jax.random.uniform(rng, (1,), minval=-1.0, maxval=1.0)
        return State(pipeline_state=None, obs=x, reward=jnp.float32(0.0),
                     done=jnp.float32(0.0), metrics={}, info={})

    def step(self, state, action):
        x = jnp.clip(state.obs + 0.2 * jnp.clip(action, -1.0, 1.0), -2.0, 2.0)
        return state.replace(obs=x, reward=-jnp.abs(x[0]))


def make_slide():
    return Slide()


def make_drift():
    return Drift()


def test_a_task_defined_here_trains_and_is_benchmarked():
    tasks.register(tasks.TaskSpec("slide", make=lambda split="train", impl="jax", max_envs=1:
                                  Slide(), paper_ppo=dict(num_steps=8, num_minibatches=2)))
    assert "slide" in tasks.names()
    config = make_config("slide", "exp-single", "cpu", seeds=2, num_envs=8, num_steps=8,
                         num_minibatches=2, total_env_steps=8 * 8 * 40, eval_episodes=8)
    env = tasks.make("slide")
    out = jax.jit(jax.vmap(ppo.make_train(config, env)))(jax.random.split(jax.random.PRNGKey(0), 2))
    assert out.eval_success.shape == (2, len(evaluation_ids(env))) == (2, 2)
    success = np.asarray(out.curves["success"])
    assert np.all(success[:, -5:].mean(1) > success[:, :5].mean(1)), success
    assert np.all(np.asarray(out.eval_success)[:, 0] >= 0.9), out.eval_success  # train
    row = bench_env("slide", batch=16, impl="jax", repeats=2)
    assert row["env_steps_per_s"] > 0 and "physics_steps_per_s" not in row


def test_a_plain_brax_env_trains_through_the_cli_by_its_import_path(tmp_path):
    name = "tests.test_contract:make_drift"
    env = tasks.make(name)
    assert env.episode_length == 50 and env.num_controllers == 0
    assert list(env.split_ids("train")) == [0] and len(env.split_ids("test-large")) == 0
    args = ["--task", name, "--method", "ee-space", "--seeds", "2", "--preset", "cpu",
            "--set", "total_env_steps=32000", "--set", "time_limit=bootstrap",
            "--set", "num_steps=100", "--out", str(tmp_path)]
    assert cli(args) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["has_success"] is False and record["config"]["time_limit"] == "bootstrap"
    assert set(record["final"]["per_split"]) == {"train"}
    returns = np.array(record["curves"]["return"])  # per episode of 50 steps, the limit
    assert np.all(returns[:, -1] > returns[:, 0] / 2), returns


def make_not_an_env():
    return 42


def make_broken():
    raise KeyError("no such asset")


class UnsizedDrift(Drift):
    """An env whose observation_size fails inside, as Brax's positional backend's does
    under MuJoCo 4 (an AttributeError of its own, not a missing property)."""

    @property
    def observation_size(self):
        raise AttributeError("'MjModel' object has no attribute 'body_inertia_positional'")


def make_unsized():
    return UnsizedDrift()


@pytest.mark.parametrize("factory, method, message", [
    ("make_drift", "exp-single", "has no controllers: train it with method ee-space"),
    ("make_not_an_env", "ee-space", "returned a int, not an env (it lacks reset, step"),
    ("make_broken", "ee-space", "raised KeyError: 'no such asset'"),
    ("make_unsized", "ee-space", "its env's observation_size raised AttributeError: 'MjModel'"),
])
def test_a_bad_foreign_env_is_a_one_line_error_before_compiling(capsys, factory, method,
                                                                 message):
    name = f"tests.test_contract:{factory}"
    with pytest.raises(ConfigError, match="has no controllers|not an env|raised"):
        make_config(name, method, "cpu")
    assert cli(["--task", name, "--method", method, "--preset", "cpu"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


@pytest.mark.parametrize("preset", ["cpu", "gpu"])
def test_every_registered_task_and_preset_is_a_valid_config_for_every_method(preset):
    """The paper's PPO column of every task with each preset (what `make train` and the
    sweep run) makes a config for all seven methods: minibatches divide the batch,
    checkpoints divide the updates."""
    for task in tasks.names():
        for method in METHODS:
            make_config(task, method, preset)


class Faulty(Slide):
    """Slide, where about a fifth of the episodes meet a fault at their third step: "nan"
    returns a NaN observation and reward there, "end" ends the episode there with reward 0
    and no success (what the learner makes of a non-finite step)."""

    def __init__(self, fault):
        self.fault = fault

    def reset_to(self, rng, config_id):
        state = super().reset_to(rng, config_id)
        victim = jax.random.uniform(jax.random.fold_in(rng, 7)) < 0.2
        return state.replace(info={**state.info, "victim": victim})

    def _move(self, state, dx):
        moved = super()._move(state, dx)
        hit = state.info["victim"] & (moved.info["steps"] == 3)
        if self.fault == "nan":
            return moved.replace(obs=jnp.where(hit, jnp.nan, moved.obs),
                                 reward=jnp.where(hit, jnp.nan, moved.reward))
        return moved.replace(reward=jnp.where(hit, 0.0, moved.reward),
                             done=jnp.where(hit, 1.0, moved.done),
                             metrics={**moved.metrics, "success": jnp.where(
                                 hit, 0.0, moved.metrics["success"])})


@pytest.mark.parametrize("method", ["exp-single"])  # the one-action path calls the same guard
def test_a_nonfinite_env_step_ends_its_episode_and_poisons_nothing(method):
    """The run whose envs return NaN equals, bit for bit, the run whose envs end those
    episodes with reward 0: parameters, observation statistics and evaluation; and it
    counts the steps it ended."""
    tasks.register(tasks.TaskSpec("slide", make=lambda split="train", impl="jax", max_envs=1:
                                  Slide(), paper_ppo=dict(num_steps=8, num_minibatches=2)))
    config = make_config("slide", method, "cpu", seeds=1, num_envs=8, num_steps=8,
                         num_minibatches=2, total_env_steps=8 * 8 * 6, eval_episodes=8,
                         time_limit="bootstrap")
    key = jax.random.split(jax.random.PRNGKey(0), 1)
    nan, end = (jax.jit(jax.vmap(ppo.make_train(config, Faulty(fault))))(key)
                for fault in ("nan", "end"))
    assert int(np.sum(nan.curves["nonfinite_steps"])) > 0
    assert int(np.sum(end.curves["nonfinite_steps"])) == 0
    for got, want in zip(jax.tree.leaves((nan.params, nan.obs_stats, nan.eval_success)),
                         jax.tree.leaves((end.params, end.obs_stats, end.eval_success))):
        assert np.all(np.isfinite(got)) and np.array_equal(got, want)


def test_a_run_stops_once_a_seed_passes_the_nonfinite_limit():
    from train.run import check_nonfinite_steps

    config = make_config("reach1d", "ee-space", "cpu", nonfinite_limit=100)
    check_nonfinite_steps({"nonfinite_steps": np.array([[60.0, 40.0], [0.0, 0.0]])}, config)
    with pytest.raises(FloatingPointError, match="101 env steps of seed 1"):
        check_nonfinite_steps({"nonfinite_steps": np.array([[0.0, 0.0], [100.0, 1.0]])}, config)


def test_an_env_with_episodes_longer_than_a_rollout_reports_its_latest_return(tmp_path, capsys):
    """Drift's 50-step episodes over 10-step rollouts: no episode ends before update 5,
    whose return holds until the next ending (update 10); no line speaks of success."""
    args = ["--task", "tests.test_contract:make_drift", "--method", "ee-space", "--seeds", "1",
            "--preset", "cpu", "--set", "num_envs=4", "--set", "num_steps=10",
            "--set", "num_minibatches=2", "--set", "total_env_steps=400",
            "--set", "progress_lines=10", "--out", str(tmp_path)]
    assert cli(args) == 0
    out = capsys.readouterr().out
    updates = [line for line in out.splitlines() if " update " in line]
    assert len(updates) == 10 and all("no episode ended yet" in u for u in updates[:4])
    assert all("return" in u and "4 episodes a seed" in u for u in updates[4:9])
    assert "success" not in out and "train: return" in out
    curves = json.loads((tmp_path / "results.json").read_text())["curves"]
    returns, episodes = np.array(curves["return"][0]), np.array(curves["episodes"][0])
    assert list(episodes) == [0, 0, 0, 0, 4, 0, 0, 0, 0, 4]
    assert np.all(returns[:4] == 0) and returns[4] < 0 and np.all(returns[5:9] == returns[4])


def test_a_gymnax_env_trains_by_name_with_a_categorical_policy(tmp_path):
    """gymnax's CartPole-v1 (two discrete actions, 500-step episodes) by its name: EE-Space
    is a categorical over its actions, and the policy's mode keeps the pole up."""
    pytest.importorskip("gymnax")
    env = tasks.make("gymnax:CartPole-v1")
    assert env.discrete_actions == 2 and env.episode_length == 500
    args = ["--task", "gymnax:CartPole-v1", "--method", "ee-space", "--seeds", "1",
            "--preset", "cpu", "--set", "num_envs=16", "--set", "num_steps=128",
            "--set", "num_minibatches=4", "--set", "total_env_steps=100000",
            "--set", "time_limit=bootstrap", "--set", "eval_episodes=4", "--out", str(tmp_path)]
    assert cli(args) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["action_space"]["discrete_actions"] == 2 and record["has_success"] is False
    assert record["final_return"]["per_split"]["train"]["mean"] >= 450, record["final_return"]


@pytest.mark.smoke
@pytest.mark.parametrize("steps, ended, done, truncation", [
    (3, 0.0, 0.0, 0.0),  # mid-episode
    (3, 1.0, 1.0, 0.0),  # success or failure before the limit
    (4, 0.0, 1.0, 1.0),  # the time limit alone: truncated
    (4, 1.0, 1.0, 0.0),  # success on the last step is no truncation
])
def test_the_episode_ends_at_success_failure_or_the_time_limit(steps, ended, done, truncation):
    """`tasks.base.end_policy_step`, the one episode bookkeeping of every task: the step
    count advances, done at an ended episode or the limit, truncation only at the limit."""
    info = {"steps": jnp.int32(steps), "config": jnp.int32(2)}
    got_done, got_info = end_policy_step(info, 5, jnp.float32(ended))
    assert (float(got_done), float(got_info["truncation"])) == (done, truncation)
    assert int(got_info["steps"]) == steps + 1 and int(got_info["config"]) == 2


def test_task_settings_are_checked_before_anything_compiles():
    """A task's settings reject bad values at construction, in one validator
    (`tasks.base.ControlSettings`) that every family's settings extend."""
    from tasks.block.base import BlockSettings
    from tasks.franka.door import DoorSettings

    for settings in (BlockSettings, DoorSettings):
        with pytest.raises(ValueError, match="substeps must be a positive integer"):
            settings(substeps=0)
        with pytest.raises(ValueError, match="cap_stage"):
            settings(cap_stage="nowhere")
        with pytest.raises(ValueError, match="unknown split"):
            settings(split="validation")
    with pytest.raises(ValueError, match="robot_mass must be positive"):
        BlockSettings(robot_mass=0.0)
