"""The learner (paper section 3.3, appendix C): PPO's math against a direct numpy
transcription, the action-space adapters, config errors, learning a tiny task, and one
full update of every method on Block Fit."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from objctrl import actions
from tasks import physics, reach1d
from tasks.base import evaluation_ids
from tests.cutoffs import run_killed_after_first_checkpoint
from train import ppo
from train import run as train_run
from train.cli import main as cli
from train.config import METHODS, ConfigError, make_config, recorded_config
from train.envs import make_env, make_train_env
from train.record import load_policy


def numpy_gae(rewards, values, dones, last_value, gamma, lam):
    advantages = np.zeros_like(rewards)
    next_advantage, next_value = np.zeros_like(last_value), last_value
    for t in reversed(range(len(rewards))):
        keep = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_value * keep - values[t]
        next_advantage = delta + gamma * lam * keep * next_advantage
        advantages[t], next_value = next_advantage, values[t]
    return advantages, advantages + values


def test_gae_matches_numpy_transcription():
    rng = np.random.default_rng(0)
    rewards, values = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    dones = (rng.random((7, 3)) < 0.3).astype(np.float64)
    last = rng.normal(size=3)
    got = ppo.generalized_advantages(*map(jnp.asarray, (rewards, values, dones, last)), 0.995, 0.95)
    for g, e in zip(got, numpy_gae(rewards, values, dones, last, 0.995, 0.95)):
        np.testing.assert_allclose(g, e, rtol=1e-5, atol=1e-6)


def test_ppo_objective_matches_numpy_transcription():
    """Clipped surrogate, clipped value loss and entropy bonus on a fixed batch where some
    ratios fall outside the clip range on both sides."""
    rng = np.random.default_rng(1)
    n, clip = 64, 0.2
    old_log_prob = rng.normal(size=n)
    log_prob = old_log_prob + rng.normal(scale=0.4, size=n)
    old_value, value = rng.normal(size=n), rng.normal(size=n)
    advantages, returns, entropy = rng.normal(size=n), rng.normal(size=n), rng.random(n)
    ratio = np.exp(log_prob - old_log_prob)
    assert (ratio > 1 + clip).any() and (ratio < 1 - clip).any()
    adv = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    surrogate = np.minimum(ratio * adv, np.clip(ratio, 1 - clip, 1 + clip) * adv)
    v_clip = old_value + np.clip(value - old_value, -clip, clip)
    value_loss = 0.5 * np.mean(np.maximum((value - returns) ** 2, (v_clip - returns) ** 2))
    expected = -surrogate.mean() + 0.5 * value_loss - 0.01 * entropy.mean()
    loss, aux = ppo.ppo_objective(*map(jnp.asarray, (log_prob, entropy, value, old_log_prob,
                                                     old_value, advantages, returns)),
                                  clip, 0.5, 0.01)
    np.testing.assert_allclose(loss, expected, rtol=1e-5)
    np.testing.assert_allclose(aux["value_loss"], value_loss, rtol=1e-5)
    np.testing.assert_allclose(aux["clip_fraction"], np.mean(np.abs(ratio - 1) > clip))
    _, unclipped = ppo.ppo_objective(*map(jnp.asarray, (log_prob, entropy, value, old_log_prob,
                                                        old_value, advantages, returns)),
                                     clip, 0.5, 0.01, clip_value=False)
    np.testing.assert_allclose(unclipped["value_loss"], 0.5 * np.mean((value - returns) ** 2),
                               rtol=1e-5)
    assert unclipped["value_loss"] < value_loss


def test_clip_range_decays_per_epoch_or_per_update_to_its_floor():
    per_epoch = make_config("reach1d", "ee-space", "cpu", clip_decay_every="epoch")
    per_update = make_config("reach1d", "ee-space", "cpu", clip_decay_every="update")
    steps = ((0, 0), (0, 1), (2, 2), (200, 0))  # (update, epoch); 4 epochs per update
    np.testing.assert_allclose([ppo.clip_range(per_epoch, u, e) for u, e in steps],
                               [0.2, 0.2 * 0.99, 0.2 * 0.99**10, 0.04], rtol=1e-6)
    np.testing.assert_allclose([ppo.clip_range(per_update, u, e) for u, e in steps],
                               [0.2, 0.2, 0.2 * 0.99**2, 0.04], rtol=1e-6)


def test_running_stats_match_the_whole_data():
    data = np.random.default_rng(2).normal(3.0, 2.0, size=(300, 4))
    stats = ppo.init_stats(4)
    for chunk in np.split(data, 3):
        stats = ppo.update_stats(stats, jnp.asarray(chunk))
    np.testing.assert_allclose(stats.mean, data.mean(0), rtol=1e-4)
    np.testing.assert_allclose(stats.var, data.var(0), rtol=1e-3)


def test_action_adapters():
    combos = actions.valid_combinations(5)
    # ordered triples without a repeated non-null: 4*3*2 all non-null, plus those with nulls
    assert len(combos) == len({tuple(c) for c in combos}) == 4 * 3 * 2 + 3 * 4 * 3 + 3 * 4 + 1
    for row in combos:
        non_null = row[row != 0]
        assert len(set(non_null)) == len(non_null)
    np.testing.assert_array_equal(actions.top_priorities(jnp.array([0.1, 0.9, 0.5, 1.7, 0.2])),
                                  [3, 1, 2])
    selected = jnp.array([2, 0, 0])
    np.testing.assert_array_equal(actions.single_hot(selected, 2, 4), [1, 0, 1, 0])
    np.testing.assert_array_equal(actions.multi_hot(selected, 1, 4), [0, 0, 1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(actions.repeat_mask(selected, 2, 4), [False, False, True, False])


def test_bad_config_is_a_one_line_error_before_compiling(capsys):
    with pytest.raises(ConfigError, match="unknown method"):
        make_config("blockfit", "4-combo", "cpu")
    with pytest.raises(ConfigError, match="unknown key 'learning_rat'"):
        make_config("blockfit", "exp-single", "cpu", {"learning_rat": "1e-3"})
    with pytest.raises(ConfigError, match="does not divide"):
        make_config("blockfit", "exp-single", "cpu", {"num_minibatches": "7"})
    with pytest.raises(ConfigError, match="not a valid int"):
        make_config("blockfit", "exp-single", "cpu", {"num_envs": "many"})
    with pytest.raises(ConfigError, match="clip_decay_every must be one of"):
        make_config("blockfit", "exp-single", "cpu", {"clip_decay_every": "minibatch"})
    with pytest.raises(ConfigError, match="features_pool must be one of"):
        make_config("blockfit", "exp-features", "cpu", {"features_pool": "max"})
    assert cli(["--task", "hexagon", "--method", "exp-single", "--preset", "cpu"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown task") and "\n" not in err


@pytest.mark.smoke
def test_the_checkpoint_interval_is_a_run_option_checked_before_anything_compiles(capsys):
    """How often a run checkpoints is the runner's choice, not a config key: an interval
    that does not divide the run's updates is a one-line error before anything compiles,
    and an older record's config that held it reads as the same TrainConfig."""
    config = make_config("reach1d", "ee-space", "cpu", seeds=1)
    assert config.num_updates % 3
    assert cli(["--task", "reach1d", "--method", "ee-space", "--preset", "cpu", "--seeds", "1",
                "--checkpoint-every", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --checkpoint-every 3 must be 0 or divide") and "\n" not in err
    older = {**dataclasses.asdict(config), "checkpoint_every": 2}
    assert recorded_config(older) == config


@pytest.mark.smoke
def test_a_warp_runs_record_reads_where_warp_lang_is_absent(monkeypatch):
    """A run to make under a physics implementation this machine lacks is a one-line
    ConfigError; the config of a record made under it reads all the same (its policy is
    evaluated under the physics here)."""
    monkeypatch.setattr(physics, "warp_installed", lambda: False)
    with pytest.raises(ConfigError, match="impl=warp needs warp-lang"):
        make_config("reach1d", "ee-space", "cpu", overrides={"impl": "warp"})
    made_elsewhere = {**dataclasses.asdict(make_config("reach1d", "ee-space", "cpu")),
                      "impl": "warp"}
    assert recorded_config(made_elsewhere).impl == "warp"
    with pytest.raises(ConfigError, match="impl must be one of"):
        recorded_config({**made_elsewhere, "impl": "cuda"})


@pytest.mark.smoke
def test_a_mean_pooled_features_value_does_not_follow_the_bank_size():
    """3-Exp-Features with `pool="mean"`: one set of parameters takes banks of 3 to 12
    rows, and the bank with every row repeated gets the same value and each row the same
    logit; with the paper's sum the value moves with the repeats."""
    from train.networks import ControllerFeaturesActorCritic, FeatureInput

    rng = np.random.default_rng(0)
    bank = jnp.asarray(rng.normal(size=(4, 13)), jnp.float32)
    obs = jnp.asarray(rng.normal(size=7), jnp.float32)
    previous = jnp.asarray(rng.normal(size=(2, 13)), jnp.float32)

    def inputs(rows):
        return FeatureInput(obs, rows, previous, jnp.array([1.0, 0.0]))

    for pool, same_value in (("mean", True), ("sum", False)):
        network = ControllerFeaturesActorCritic(pool)
        params = network.init(jax.random.PRNGKey(0), inputs(bank))
        dist, value = network.apply(params, inputs(bank))
        twice, twice_value = network.apply(params, inputs(jnp.concatenate([bank, bank])))
        np.testing.assert_allclose(twice.logits, jnp.tile(dist.logits, 2), rtol=1e-6)
        assert np.isclose(twice_value, value, rtol=1e-5) == same_value, (pool, value, twice_value)
        for n in (3, 12):
            rows = jnp.asarray(rng.normal(size=(n, 13)), jnp.float32)
            assert network.apply(params, inputs(rows))[0].logits.shape == (n,)


def test_task_settings_change_the_env_a_run_trains_on():
    """`--set task.KEY=VALUE` sets the task config's KEY (appendix E.1's T = 80, T_MDP = 15
    ablation as values), read as its field's type and checked by the task's own config."""
    config = make_config("blockfit", "exp-single", "cpu",
                         {"task.control_steps": "80", "task.episode_length": "15"})
    assert config.task_settings == {"control_steps": 80, "episode_length": 15}
    env = make_train_env(config)
    assert (env.settings.control_steps, env.settings.episode_length) == (80, 15)
    for texts, message in (({"task.steps": "3"}, "unknown key 'steps'"),
                           ({"task.split": "test"}, "unknown key 'split'"),
                           ({"task.episode_length": "long"}, "not a valid int"),
                           ({"task.episode_length": "0"}, "episode_length must be a positive")):
        with pytest.raises(ConfigError, match=message):
            make_config("blockfit", "exp-single", "cpu", texts)
    with pytest.raises(ConfigError, match="not a run's to choose"):
        make_config("blockfit", "exp-single", "cpu", task_settings={"split": "test"})
    with pytest.raises(ConfigError, match="has no config to change"):
        make_config("reach1d", "ee-space", "cpu", {"task.episode_length": "5"})


def test_ppo_solves_reach1d_within_32k_env_steps():
    """EE-Space PPO on the tiny 1D reach: the initial, near-random policy succeeds in under
    half its episodes; after 32k env steps per seed the deterministic policy succeeds in
    >= 95% on every split (test goals lie beyond the train range)."""
    config = make_config("reach1d", "ee-space", "cpu", seeds=2, num_envs=32,
                         total_env_steps=32_000)
    train = jax.jit(jax.vmap(ppo.make_train(config, make_env("reach1d"))))
    out = train(jax.random.split(jax.random.PRNGKey(0), 2))
    assert np.all(np.asarray(out.curves["success"])[:, 0] < 0.5)
    assert np.all(np.asarray(out.eval_success) >= 0.95), out.eval_success


def test_reward_scaling_scales_what_the_value_learns_not_what_is_recorded():
    """`reward_scaling`: the first update's rollout (before any learning, the same keys) is
    recorded in the task's units whatever the scaling, while the value's loss on it shrinks
    with the rewards it learns from; a scaling of 1 is the default run, bit for bit."""
    def first_update(**values):
        config = make_config("reach1d", "ee-space", "cpu", seeds=1, num_envs=16,
                             num_steps=32, num_minibatches=4, total_env_steps=512, **values)
        return jax.jit(jax.vmap(ppo.make_train(config, make_env("reach1d"))))(
            jax.random.split(jax.random.PRNGKey(0), 1))

    plain, scaled, one = (first_update(), first_update(reward_scaling=0.01),
                          first_update(reward_scaling=1.0))
    for key in ("return", "success", "episodes"):
        np.testing.assert_array_equal(scaled.curves[key], plain.curves[key])
    assert scaled.curves["value_loss"][0, 0] < 0.1 * plain.curves["value_loss"][0, 0]
    for a, b in zip(jax.tree.leaves(plain), jax.tree.leaves(one)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ConfigError, match="reward_scaling must be positive"):
        make_config("reach1d", "ee-space", "cpu", reward_scaling=0.0)


def test_gradients_clipped_apart_keep_the_policys_step_whatever_the_value_loss():
    """`sum_clipped_apart`: a small policy gradient passes unchanged beside a value gradient
    a thousand times larger, which is cut to max_grad_norm; clipped together, the policy's
    part would shrink by the same factor as the value's."""
    policy = {"policy": jnp.full(4, 0.05), "value": jnp.zeros(3)}
    value = {"policy": jnp.zeros(4), "value": jnp.full(3, 100.0)}
    parts = jax.tree.map(lambda p, v: jnp.stack([p, v]), policy, value)
    summed = ppo.sum_clipped_apart(parts, 0.5)
    np.testing.assert_allclose(summed["policy"], policy["policy"], rtol=1e-6)
    np.testing.assert_allclose(optax.global_norm(summed["value"]), 0.5, rtol=1e-5)
    joint = optax.clip_by_global_norm(0.5).update(jax.tree.map(jnp.add, policy, value), None)[0]
    shrunk = float(optax.global_norm(joint["policy"])) / float(optax.global_norm(policy["policy"]))
    assert shrunk == pytest.approx(0.5 / float(optax.global_norm(value)), rel=1e-3)  # 0.003


def test_ppo_with_gradients_clipped_apart_solves_reach1d():
    """`grad_clip="apart"` learns the tiny reach as the joint clip does (the default,
    unchanged); an unknown mode is a one-line error."""
    config = make_config("reach1d", "ee-space", "cpu", seeds=2, num_envs=32,
                         total_env_steps=32_000, grad_clip="apart")
    out = jax.jit(jax.vmap(ppo.make_train(config, make_env("reach1d"))))(
        jax.random.split(jax.random.PRNGKey(0), 2))
    assert np.all(np.asarray(out.eval_success) >= 0.95), out.eval_success
    with pytest.raises(ConfigError, match="grad_clip must be one of"):
        make_config("reach1d", "ee-space", "cpu", grad_clip="both")


def test_cli_writes_a_run_that_loads_back(tmp_path):
    args = ["--task", "reach1d", "--method", "exp-single", "--seeds", "2", "--preset", "cpu",
            "--set", "total_env_steps=1600", "--out", str(tmp_path)]
    assert cli(args) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert set(record["final"]["per_split"]) == {"train", "test-small", "test-large"}
    assert len(record["curves"]["success"]) == 2 and record["env_steps_per_s"] > 0
    assert any((tmp_path / "tensorboard" / "seed_1").iterdir())
    agent, params, stats = load_policy(tmp_path, seed=1)
    for deterministic in (True, False):  # the policy's mode, then its samples
        success, overflowed, _ = ppo.evaluate(agent, params, stats, jax.random.PRNGKey(0),
                                              episodes=4, deterministic=deterministic)
        assert success.shape == (3,) and np.all((success >= 0) & (success <= 1))
        assert overflowed == 0


@pytest.fixture(scope="module")
def envs():
    return {"reach1d": make_env("reach1d"), "blockfit": make_env("blockfit")}


# Each method once. On Block Fit (MJX: 80-150 s of CPU compile a program) 3-Exp-Features,
# which reaches the env through `step_selection` and `controller_features`; the other six,
# whose difference is the policy's and the adapters' alone, on Reach1D (about 18 s each).
# Block Fit's own `step` and `step_selection` programs are tests/test_block.py's.
ON_BLOCKFIT = ("exp-features",)
FULL_UPDATE_RUNS = [("blockfit" if method in ON_BLOCKFIT else "reach1d", method)
                    for method in METHODS]


@pytest.mark.parametrize("task, method", FULL_UPDATE_RUNS)
def test_every_method_runs_a_full_update(envs, task, method):
    """Two updates (rollout, GAE, 4 epochs of minibatches) and the final evaluation of every
    split, two seeds vmapped; finite, deterministic per seed, different across seeds."""
    env = envs[task]
    config = make_config(task, method, "cpu", seeds=2, num_envs=4, num_steps=4,
                         num_minibatches=2, total_env_steps=32, eval_episodes=1)
    train = jax.jit(jax.vmap(ppo.make_train(config, env)))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    out = train(keys)
    assert np.asarray(out.curves["finite"]).all()
    assert out.eval_success.shape == (2, len(evaluation_ids(env)))
    assert np.all((out.eval_success >= 0) & (out.eval_success <= 1))
    again = train(keys)
    for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(again)):
        np.testing.assert_array_equal(a, b)
    first_seed, second_seed = (jax.tree.map(lambda x: x[i], out.params) for i in (0, 1))
    assert not all(np.array_equal(a, b) for a, b in
                   zip(jax.tree.leaves(first_seed), jax.tree.leaves(second_seed)))


def test_a_run_killed_after_a_checkpoint_resumes_to_the_uninterrupted_run(tmp_path,
                                                                          monkeypatch, capsys):
    """A run in segments (checkpoint_every) killed right after its first checkpoint, its
    envs mid-episode, and resumed with `resume=True` trains only the segment left and ends
    with the uninterrupted run's curves, final success and parameters, bit for bit, which
    are the run in one piece's: segments do not change the algorithm. The checkpoint is
    gone once the run is written."""
    config = make_config("reach1d", "exp-single", "cpu", seeds=2, num_envs=8, num_steps=7,
                         num_minibatches=2, total_env_steps=224, eval_episodes=2)
    every = 2
    assert every * config.num_steps % reach1d.EPISODE_LENGTH  # segments end mid-episode
    whole = train_run.run(config, tmp_path / "whole", checkpoint_every=every)
    one_piece = train_run.run(config)
    assert whole["curves"] == one_piece["curves"] and whole["final"] == one_piece["final"]
    assert whole["env_restarts"] == []
    seen = np.array(whole["curves"]["episodes_seen"][0])  # counted across the segments
    assert np.all(np.diff(seen) > 0) and seen[-1] == np.sum(whole["curves"]["episodes"][0])
    run_killed_after_first_checkpoint(config, tmp_path / "resumed", every)
    save = train_run.save_segment
    state = json.loads((tmp_path / "resumed" / "resume" / "state.json").read_text())
    assert state["next_update"] == 2 and config.num_updates == 4
    saved = []
    monkeypatch.setattr(train_run, "save_segment", lambda *args: saved.append(args[5]) or save(*args))
    resumed = train_run.run(config, tmp_path / "resumed", resume=True, checkpoint_every=every)
    assert "at update 2 of 4" in capsys.readouterr().out and saved == [4]
    assert resumed["curves"] == whole["curves"]
    assert resumed["final"] == whole["final"] and resumed["final_sampled"] == whole["final_sampled"]
    for seed in range(2):
        for a, b in zip(jax.tree.leaves(load_policy(tmp_path / "whole", seed)[1:]),
                        jax.tree.leaves(load_policy(tmp_path / "resumed", seed)[1:])):
            np.testing.assert_array_equal(a, b)
    assert not (tmp_path / "resumed" / "resume").exists()
    assert cli(["--task", "reach1d", "--method", "exp-single", "--preset", "cpu",
                "--resume"]) == 2  # a resume needs --checkpoint-every


def test_a_run_cut_off_at_its_last_checkpoint_loads_as_the_finished_run(tmp_path,
                                                                         monkeypatch):
    """`experiments.pictures.rollout.resumed_policy` (what `--run` on a resume checkpoint rolls
    out) loads the learner a checkpoint holds: cut off at its last checkpoint, a run's
    seeds are the finished run's config, parameters and observation statistics, bit for
    bit; `experiments.studies.transfer --run` on the checkpoint records the finished run's
    row."""
    from experiments.pictures import rollout
    from experiments.studies import transfer

    config = make_config("reach1d", "exp-single", "cpu", seeds=2, num_envs=8, num_steps=10,
                         num_minibatches=2, total_env_steps=160, eval_episodes=1)
    train_run.run(config, tmp_path / "whole", checkpoint_every=1)
    save = train_run.save_segment

    def save_then_die_at_the_end(*args):
        save(*args)
        if args[5] == config.num_updates:
            raise KeyboardInterrupt

    monkeypatch.setattr(train_run, "save_segment", save_then_die_at_the_end)
    with pytest.raises(KeyboardInterrupt):
        train_run.run(config, tmp_path / "cut", checkpoint_every=1)
    checkpoint = tmp_path / "cut" / "resume"
    for seed in range(2):
        agent, *learnt = rollout.resumed_policy(checkpoint, seed, config.task_settings)
        assert agent.config == config
        for a, b in zip(jax.tree.leaves(learnt),
                        jax.tree.leaves(load_policy(tmp_path / "whole", seed)[1:])):
            np.testing.assert_array_equal(a, b)
    rows = {}
    for name, run in (("whole", tmp_path / "whole"), ("cut", checkpoint)):
        assert transfer.main(["--task", "reach1d", "--run", str(run), "--shifts", "nominal",
                              "--episodes", "4", "--record", str(tmp_path / f"{name}.json")]) == 0
        rows[name] = json.loads((tmp_path / f"{name}.json").read_text())
    assert rows["cut"]["run"]["cut_off_at_update"] == config.num_updates
    assert rows["cut"]["shifts"]["nominal"] == rows["whole"]["shifts"]["nominal"]
    assert (transfer.record_name("reach1d", checkpoint, "exp-single")
            == f"cut_update{config.num_updates}")


@pytest.mark.smoke
def test_explained_variance_scores_the_critic_against_the_returns():
    """1 for a critic that predicts every return, 0 for one that predicts their mean, below
    0 for one worse than the mean; finite for constant returns."""
    returns = jnp.array([1.0, -2.0, 3.0, 0.5])
    assert float(ppo.explained_variance(returns, returns)) == pytest.approx(1.0)
    assert float(ppo.explained_variance(jnp.full(4, returns.mean()), returns)) == pytest.approx(0.0)
    assert float(ppo.explained_variance(-returns, returns)) < 0.0
    assert np.isfinite(float(ppo.explained_variance(jnp.zeros(4), jnp.ones(4))))
