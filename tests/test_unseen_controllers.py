"""3-Exp-Features on controller sets it did not train on (appendix C.3's "variable number
of controllers"): hiding controllers per episode (`train.envs.HidingControllers`) and
banks edited to other sizes (`tasks.bank.EditedBank`)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tasks
from tasks.bank import BankVariant, EditedBank, edited_rows, make_variant
from train import ppo
from train.agent import Agent
from train.config import ConfigError, make_config
from train.envs import AVAILABLE, HidingControllers, first_env, make_env
from train.networks import ControllerFeaturesActorCritic, FeatureInput


def _feature_inputs(rng, rows: int, available=None) -> FeatureInput:
    return FeatureInput(jnp.asarray(rng.normal(size=7), jnp.float32),
                        jnp.asarray(rng.normal(size=(rows, 13)), jnp.float32),
                        jnp.asarray(rng.normal(size=(2, 13)), jnp.float32),
                        jnp.array([1.0, 0.0]), available)


@pytest.mark.smoke
@pytest.mark.parametrize("pool", ["sum", "mean"])
def test_a_hidden_row_is_the_bank_without_it(pool):
    """The features network with rows hidden gives the shown rows the logits and the value
    the bank without the hidden rows gives; with every row shown it is the network without
    flags, bit for bit."""
    rng = np.random.default_rng(1)
    network = ControllerFeaturesActorCritic(pool)
    full = _feature_inputs(rng, 9)
    params = network.init(jax.random.PRNGKey(0), full)
    shown = np.array([True, False, True, True, False, False, True, True, True])
    hidden_dist, hidden_value = network.apply(params, full._replace(available=jnp.asarray(shown)))
    removed_dist, removed_value = network.apply(
        params, full._replace(controllers=full.controllers[shown]))
    np.testing.assert_allclose(hidden_dist.logits[shown], removed_dist.logits, rtol=1e-6)
    np.testing.assert_allclose(hidden_value, removed_value, rtol=1e-5, atol=1e-6)
    all_dist, all_value = network.apply(params, full._replace(available=jnp.ones(9, bool)))
    plain_dist, plain_value = network.apply(params, full)
    np.testing.assert_array_equal(all_dist.logits, plain_dist.logits)
    np.testing.assert_array_equal(all_value, plain_value)
    grads = jax.grad(lambda p: network.apply(p, full._replace(
        available=jnp.asarray(shown)))[1])(params)
    assert all(np.isfinite(g).all() for g in jax.tree.leaves(grads))


@pytest.mark.smoke
def test_a_hidden_controller_is_never_selected():
    """Reach1D under `hide_controllers=0.5`: over 64 envs x 40 policy steps of an untrained
    policy's samples (3 selections each), no selection is a controller its episode hides,
    while every controller is hidden in some episodes and selected in others; the
    evaluation's resets hide nothing."""
    config = make_config("reach1d", "exp-features", "cpu", hide_controllers=0.5)
    env = HidingControllers(make_env("reach1d"), config.hide_controllers)
    agent = Agent(config, env)
    keys = jax.random.split(jax.random.PRNGKey(3), 64)
    states = jax.vmap(env.reset)(keys)
    params = agent.init(jax.random.PRNGKey(0), first_env(env, states))
    stats = ppo.init_stats(env.observation_size)

    def step(carry, key):
        states, key = carry
        key, step_key, reset_key = jax.random.split(key, 3)
        available = states.info[AVAILABLE]
        states, transitions, _ = ppo.policy_step(agent, params, stats, states, step_key, False)
        states = ppo.reset_done(env, states, reset_key)
        return (states, key), (transitions.action, available)

    _, (chosen, available) = jax.jit(lambda s: jax.lax.scan(
        step, (s, jax.random.PRNGKey(4)), None, 40))(states)
    chosen, available = np.asarray(chosen), np.asarray(available)  # (40, 3, 64), (40, 64, 3)
    picked = np.take_along_axis(np.repeat(available[:, None], 3, 1),
                                chosen[..., None], -1)[..., 0]
    assert picked.all(), "a hidden controller was selected"
    assert available[..., 0].all()
    for controller in (1, 2):
        assert not available[..., controller].all() and (chosen == controller).any()
    evaluation = jax.vmap(env.reset_to)(keys[:4], jnp.zeros(4, jnp.int32))
    assert np.asarray(evaluation.info[AVAILABLE]).all()


@pytest.mark.smoke
def test_hiding_is_3_exp_features_and_a_chance():
    with pytest.raises(ConfigError, match="hide_controllers must be in"):
        make_config("reach1d", "exp-features", "cpu", hide_controllers=1.0)
    with pytest.raises(ConfigError, match="method exp-single has a fixed one"):
        make_config("reach1d", "exp-single", "cpu", hide_controllers=0.2)


# ---- banks of other sizes ---------------------------------------------------------------
@pytest.mark.smoke
def test_an_edited_bank_runs_its_rows_of_the_task_bank():
    """Reach1D's bank edited to rows (0, 2, 1, 1): its features are those rows of the task's;
    a selection of its indices steps the env as the task's rows do, and selecting a
    duplicate after its original composes that controller once (as selecting it alone)."""
    env = make_env("reach1d")
    edited = EditedBank(env, [0, 2, 1, 1])
    assert edited.controller_names == ("null", "pos-to-origin", "pos-to-goal", "pos-to-goal'")
    assert edited.num_controllers == 4
    state = env.reset_to(jax.random.PRNGKey(0), jnp.int32(0))
    np.testing.assert_array_equal(edited.controller_features(state),
                                  env.controller_features(state)[np.array([0, 2, 1, 1])])
    for order, rows in (([2, 1, 0], [1, 2, 0]), ([3, 0, 0], [1, 0, 0]), ([2, 3, 1], [1, 0, 2])):
        np.testing.assert_array_equal(
            edited.step_selection(state, jnp.array(order)).obs,
            env.step_selection(state, jnp.array(rows)).obs)


@pytest.mark.smoke
def test_the_own_bank_variant_trains_bit_for_bit_as_the_task():
    """3-Exp-Features on Reach1D's "own" bank variant (every row once, in order), with
    hiding off, trains to the task's own run's parameters, curves and evaluation, bit for
    bit: the variant machinery changes nothing where it changes no row."""
    config = make_config("reach1d", "exp-features", "cpu", seeds=2, num_envs=4, num_steps=4,
                         num_minibatches=2, total_env_steps=32, eval_episodes=2)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    plain, own = (jax.jit(jax.vmap(ppo.make_train(config, env)))(keys)
                  for env in (make_env("reach1d"), make_variant("reach1d", "own")))
    for a, b in zip(jax.tree.leaves(plain), jax.tree.leaves(own)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.smoke
def test_a_bad_bank_edit_is_a_one_line_error():
    env = make_env("reach1d")
    with pytest.raises(ValueError, match="starts with the null controller"):
        EditedBank(env, [1, 0])
    with pytest.raises(ValueError, match="outside a bank of 3"):
        EditedBank(env, [0, 3])
    with pytest.raises(ValueError, match="no controller pos-to-moon"):
        edited_rows(env.controller_names, BankVariant(duplicate=("pos-to-moon",)))
    with pytest.raises(ValueError, match="null controller cannot be removed"):
        edited_rows(env.controller_names, BankVariant(remove=("null",)))
    with pytest.raises(ValueError, match="no bank variant 'huge'; it has own, without-1"):
        make_variant("reach1d", "huge")


@pytest.mark.parametrize("task", [pytest.param("reach1d", marks=pytest.mark.smoke),
                                  "blockfit", "blockpush", "door", "hexscrew"])
def test_one_features_policy_takes_every_bank_size_of_its_task(task):
    """Each task's `bank_variants` give banks of every size from k - 2 to k + 4 (a block
    task's walls also one wall's controllers more and fewer), and one set of
    3-Exp-Features parameters (initialised on the task's own bank; a block task's policy
    blind to the walls' list) acts on the smallest and the largest, a whole policy step
    through the edited bank (traced, not compiled: shapes and errors)."""
    settings = {"observe_walls": False} if task.startswith("block") else {}
    config = make_config(task, "exp-features", "cpu", task_settings=settings)
    variants = {name: make_variant(task, name, **settings)
                for name in tasks.spec(task).bank_variants}
    sizes = {name: env.num_controllers for name, env in variants.items()}
    own = sizes["own"]
    assert set(range(own - 2, own + 5)) <= set(sizes.values()), sizes
    own_env = variants["own"]
    params = jax.eval_shape(lambda k: Agent(config, own_env).init(k, own_env.reset(k)),
                            jax.random.PRNGKey(0))
    for name in (min(sizes, key=sizes.get), max(sizes, key=sizes.get)):
        env = variants[name]
        agent = Agent(config, env)
        stats = ppo.init_stats(env.observation_size)
        _, transitions, _ = jax.eval_shape(
            lambda p, k: ppo.policy_step(agent, p, stats, jax.vmap(env.reset)(
                jax.random.split(k, 2)), k, True), params, jax.random.PRNGKey(1))
        assert transitions.inputs.controllers.shape[-2:] == (env.num_controllers, 13)


def test_the_distractors_follow_the_franka_bank_unchanged():
    """Hex-Screw with `distractor_controllers`: its first k rows are the task's own bank's
    features, and the two added are a rotation and a force controller (appendix C.3's
    kind columns)."""
    plain, distracted = tasks.make("hexscrew"), tasks.make("hexscrew", distractor_controllers=True)
    assert distracted.controller_names[-2:] == ("distractor-tilt", "distractor-push")
    features = jax.jit(lambda env_key: [env.controller_features(env.reset(env_key))
                                        for env in (plain, distracted)])
    own, with_distractors = features(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(with_distractors[:plain.num_controllers], own)
    kinds = np.asarray(with_distractors[-2:, :4])  # one-hot: null, position, force, rotation
    np.testing.assert_array_equal(kinds, [[0, 0, 0, 1], [0, 0, 1, 0]])


def test_a_banks_record_keeps_its_runs_configurations(tmp_path):
    """`evaluate_run` writes beside each bank's success the run's configuration digest, by
    which the report tells a record of today's configurations from a stale one."""
    from experiments.studies.unseen_controllers import OWN, evaluate_run
    from train import run as train_run

    config = make_config("reach1d", "exp-features", "cpu", seeds=1, num_envs=8,
                         num_steps=10, num_minibatches=2, total_env_steps=160,
                         eval_episodes=1)
    train_run.run(config, tmp_path / "run")
    evaluate_run(tmp_path / "run", [OWN], 1, tmp_path / "unseen.json", log=lambda _: None)
    saved = json.loads((tmp_path / "unseen.json").read_text())
    assert saved["run"]["configurations"] == tasks.configuration_digest("reach1d")
    assert OWN in saved["variants"]
