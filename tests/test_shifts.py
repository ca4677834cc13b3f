"""Shifts of the physics, sensing and timing (`tasks.shifts`) and the transfer evaluation
(`experiments.studies.transfer`): bad text fails before anything compiles, a nominal shift
is the
unshifted task bit for bit, each shift family changes what it names and nothing else, and
randomised values differ across envs and hold within an episode."""

import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco.mjx.warp import types as warp_types

import tasks
from experiments.probes import scripted
from experiments.studies import transfer
from tasks import shifts
from train.config import ConfigError, make_config

PUSH_ORDER = jnp.array([0, 0, 0])  # the null controller: the robot block holds its pose


# ---- text and settings (no program compiles) -----------------------------------------------
@pytest.mark.smoke
@pytest.mark.parametrize("text, ranges, message", [
    ("frction=2", False, "NAME one of"),
    ("friction", False, "NAME=VALUE"),
    ("friction=two", False, "a number"),
    ("friction=0", False, "positive"),
    ("joint_damping=-1", False, "at least 0"),
    ("latency=0.5", False, "whole number"),
    ("friction=2:1", True, "LOW <= HIGH"),
    ("friction=1,friction=2", False, "named twice"),
])
def test_bad_shift_text_is_a_one_line_error(text, ranges, message):
    with pytest.raises(ValueError, match=message):
        shifts.parse(text, ranges)


@pytest.mark.smoke
def test_settings_refuse_bad_shifts_before_anything_compiles():
    with pytest.raises(ConfigError, match="NAME one of"):
        make_config("blockfit", "exp-single", "cpu", {"task.shift": "frction=2"})
    with pytest.raises(ConfigError, match="both name friction"):
        make_config("blockfit", "exp-single", "cpu",
                    {"task.shift": "friction=2", "task.randomize": "friction=1:2"})
    with pytest.raises(ConfigError, match="fewer than control_steps"):
        make_config("blockfit", "exp-single", "cpu",
                    {"task.shift": "latency=10", "task.control_steps": "10"})


@pytest.mark.smoke
def test_a_task_refuses_a_shift_its_model_has_nothing_for():
    env = tasks.make("blockfit", shift="joint_damping=2")  # the block has no joint damping
    with pytest.raises(ValueError, match="nothing for shift joint_damping"):
        jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    assert shifts.applicable(tasks.make("blockfit").scene_model,
                             tasks.make("blockfit").shift_targets) == set(shifts.SHIFTS) - {
        "joint_damping", "armature", "torque_limit", "object_damping"}
    door = tasks.make("door")
    assert shifts.applicable(door.scene_model, door.shift_targets) == set(shifts.SHIFTS)


@pytest.mark.smoke
@pytest.mark.parametrize("task", ["blockfit", "blockpush", "door", "hexscrew"])
def test_observation_layout_describes_the_observation(task):
    env = tasks.make(task)
    layout = env.observation_layout()
    shifts.check_layout(layout, env.observation_size, task)
    assert sum(count for kind, count in layout if kind == "force") in (2, 3)


@pytest.mark.smoke
def test_physics_shifts_scale_the_robot_or_the_scene_and_nothing_else():
    door = tasks.make("door")
    model, targets = door.model_for(0), door.shift_targets
    m = door.scene_model
    robot_body = np.isin(np.arange(m.nbody), [m.body("link3").id, m.body("hand").id])
    assert targets.robot_bodies[robot_body].all() and not targets.robot_bodies[m.body("panel").id]
    assert targets.robot_dofs[:9].all() and not targets.robot_dofs[9:].any()  # arm, fingers
    nominal = shifts.shifted_model(model, shifts.nominal_values(), targets)
    for name in ("geom_friction", "body_mass", "body_inertia", "dof_damping", "dof_armature",
                 "dof_frictionloss", "actuator_ctrlrange"):
        assert np.array_equal(getattr(nominal, name), getattr(model, name)), name

    def shifted(name, value):
        return shifts.shifted_model(model, {**shifts.nominal_values(), name: jnp.float32(value)},
                                    targets)

    friction = shifted("friction", 2).geom_friction
    np.testing.assert_allclose(friction[:, 0], 2 * model.geom_friction[:, 0])
    np.testing.assert_array_equal(friction[:, 1:], model.geom_friction[:, 1:])  # torsion, roll
    mass, robot = shifted("mass", 1.2).body_mass, targets.robot_bodies
    np.testing.assert_allclose(mass[robot], 1.2 * model.body_mass[robot], rtol=1e-6)
    np.testing.assert_array_equal(mass[~robot], model.body_mass[~robot])
    damping = shifted("joint_damping", 2).dof_damping
    np.testing.assert_allclose(damping[:9], 2 * model.dof_damping[:9])
    np.testing.assert_array_equal(damping[9:], model.dof_damping[9:])
    scene = shifted("object_damping", 2)
    np.testing.assert_allclose(scene.dof_damping[9:], 2 * model.dof_damping[9:])
    np.testing.assert_allclose(scene.dof_frictionloss[9:], 2 * model.dof_frictionloss[9:])
    np.testing.assert_array_equal(scene.dof_damping[:9], model.dof_damping[:9])
    np.testing.assert_allclose(shifted("torque_limit", 0.8).actuator_ctrlrange,
                               0.8 * model.actuator_ctrlrange, rtol=1e-6)


@pytest.mark.smoke
def test_warp_batches_every_field_the_physics_shifts_change_per_env():
    batched = warp_types._BATCH_DIM["Model"]
    changed = ("geom_friction", "body_mass", "body_inertia", "dof_damping", "dof_armature",
               "dof_frictionloss", "actuator_ctrlrange")
    assert all(batched.get(name) for name in changed)


@pytest.mark.smoke
def test_real_impedance_is_table_4s_real_world_column():
    assert transfer.real_impedance("door", {}) == pytest.approx(
        {"stiffness": 600.0, "damping": 250.0 * np.sqrt(0.6), "control_steps": 30})
    assert transfer.real_impedance("blockfit", {}) == {"stiffness": 600.0, "control_steps": 30}


@pytest.mark.smoke
def test_wilson_interval():
    assert transfer.wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert transfer.wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    low, high = transfer.wilson_interval(128, 256)
    assert low < 0.5 < high and high - low == pytest.approx(0.12, abs=0.005)


# ---- Block Push, stepped -------------------------------------------------------------------
@functools.cache
def push(**settings):
    return tasks.make("blockpush", **settings)


@functools.cache
def rollout(env, steps: int = 20):
    """jit of (key, values or None) -> the states of `steps` scripted policy steps."""

    def run(key, values):
        state = env.reset_to(key, 0) if values is None else env.reset_shifted(key, 0, values)
        step = lambda s, _: (env.step_selection(s, env.scripted_policy(s)),) * 2
        return jax.lax.scan(step, state, None, length=steps)[1]

    return jax.jit(run)


def values(**changed):
    return {**shifts.nominal_values(), **{k: jnp.float32(v) for k, v in changed.items()}}


def test_nominal_shift_values_step_as_the_unshifted_task():
    """Equal starts, and the first policy step equal to float rounding: XLA rounds a model
    whose fields are values differently from one whose fields are constants (which is why
    the transfer evaluation's nominal row runs the unshifted task itself)."""
    key = jax.random.PRNGKey(3)
    plain = rollout(push())(key, None)
    carried = rollout(push(per_env_shift=True))(key, values())
    start = push(per_env_shift=True).reset_shifted(key, 0, values())
    assert np.array_equal(push().reset_to(key, 0).obs, start.obs)
    np.testing.assert_allclose(plain.pipeline_state.qpos[0], carried.pipeline_state.qpos[0],
                               atol=1e-5)
    np.testing.assert_allclose(plain.obs[0], carried.obs[0], atol=1e-4)


def test_the_scene_damping_shift_slows_a_sliding_block():
    """A pushed block set sliding at 1 m/s, the robot holding still: with its slide's
    friction loss and damping doubled it travels less far, halved farther."""
    env = push(per_env_shift=True)

    @jax.jit
    def travel(values):
        state = env.reset_shifted(jax.random.PRNGKey(0), 0, values)
        data = state.pipeline_state
        state = state.replace(pipeline_state=data.replace(qvel=data.qvel.at[3].set(1.0)))
        after = env.step_selection(state, PUSH_ORDER)
        return after.pipeline_state.qpos[3] - data.qpos[3]

    nominal, stiff, loose = (float(travel(values(object_damping=s))) for s in (1.0, 2.0, 0.5))
    assert stiff < 0.9 * nominal and loose > 1.1 * nominal, (stiff, nominal, loose)


def test_the_mass_and_friction_shifts_change_the_scripted_episode():
    key, run = jax.random.PRNGKey(3), rollout(push(per_env_shift=True))
    nominal = run(key, values()).pipeline_state.qpos
    for changed in ({"mass": 1.2}, {"friction": 2.0}):
        moved = np.abs(run(key, values(**changed)).pipeline_state.qpos - nominal).max()
        assert moved > 1e-3, (changed, moved)


def test_latency_starts_the_selection_one_control_step_later():
    """From rest, with one control step of latency the first step holds the reset's zero
    command (the block stays put), so T control steps end where T - 1 without it do."""
    late, on_time = push(per_env_shift=True), push(control_steps=9)
    key = jax.random.PRNGKey(5)
    start = late.reset_shifted(key, 0, values(latency=1))
    order = jnp.array([late.controller_names.index("pos-toward-pushed"), 0, 0])
    step = jax.jit(late.step_selection)
    a = step(start, order).pipeline_state.qpos
    b = jax.jit(on_time.step_selection)(on_time.reset_to(key, 0), order).pipeline_state.qpos
    prompt = step(late.reset_shifted(key, 0, values()), order).pipeline_state.qpos
    assert np.abs(a - start.pipeline_state.qpos).max() > 1e-2  # the selection did act
    step_motion = np.abs(prompt - b).max()
    assert step_motion > 2e-3  # a control step's motion
    # a lands where b does, to the float rounding of two programs: within a tenth of what
    # one control step moves
    assert np.abs(a - b).max() < 0.1 * step_motion


def test_sensing_shifts_add_their_noise_and_bias_to_the_observation_only():
    env = push(per_env_shift=True)
    layout = np.concatenate([[kind] * count for kind, count in env.observation_layout()])
    keys = jax.random.split(jax.random.PRNGKey(0), 512)
    reset = jax.jit(jax.vmap(env.reset_shifted, (0, None, None)))
    clean = reset(keys, 0, values())
    noisy = reset(keys, 0, values(position_noise=0.01, force_noise=2.0))
    biased = reset(keys, 0, values(force_bias=5.0))
    assert np.array_equal(clean.pipeline_state.qpos, noisy.pipeline_state.qpos)
    error = np.asarray(noisy.obs - clean.obs)
    np.testing.assert_allclose(error[:, layout == "position"].std(0), 0.01, rtol=0.15)
    np.testing.assert_allclose(error[:, layout == "force"].std(0), 2.0 / 10.0, rtol=0.15)
    assert np.all(error[:, layout == "angle"] == 0)
    offset = np.asarray(biased.obs - clean.obs)
    np.testing.assert_allclose(offset[:, layout == "force"], -5.0 / np.sqrt(3) / 10.0, rtol=1e-5)
    assert np.all(offset[:, layout != "force"] == 0)


def test_the_force_bias_reaches_the_force_controllers_only():
    env = push(per_env_shift=True)
    state = env.reset_to(jax.random.PRNGKey(0), 0)
    data, slots = state.pipeline_state, state.info["integrals"]
    delta = jax.jit(lambda order, shift: env.selection_delta(data, 0, order, slots, shift)[0])
    force = jnp.array([env.controller_names.index("force-normal[1]"), 0, 0])
    position = jnp.array([env.controller_names.index("pos-normal[1]"), 0, 0])
    assert not np.allclose(delta(force, values(force_bias=5.0)), delta(force, values()))
    np.testing.assert_array_equal(delta(position, values(force_bias=5.0)),
                                  delta(position, values()))


def test_randomised_values_differ_across_envs_and_hold_within_an_episode():
    env = push(randomize="friction=0.5:2,mass=0.8:1.2,latency=0:1")
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 64))
    shift = states.info["shift"]
    friction, latency = np.asarray(shift["friction"]), np.asarray(shift["latency"])
    assert friction.min() >= 0.5 and friction.max() <= 2.0 and len(np.unique(friction)) == 64
    assert set(np.unique(latency)) == {0.0, 1.0}
    assert np.all(np.asarray(shift["object_damping"]) == 1.0)  # not named: nominal
    stepped = jax.jit(jax.vmap(env.step_selection, (0, None)))(states, PUSH_ORDER)
    for name, value in shift.items():
        assert np.array_equal(stepped.info["shift"][name], value), name


@pytest.mark.smoke
@pytest.mark.parametrize("task", ["blockfit", "blockpush", "door", "hexscrew"])
def test_the_randomised_variant_spans_every_shift_the_transfer_tests(task):
    """The sweep's `randomised` variant randomises every shift the task can feel and
    nothing else, over ranges that hold each fixed shift of the transfer evaluation and of
    its proxy-real composite."""
    from experiments.tables.sweep import variant_settings

    usable = transfer.usable_shifts(task, {})
    ranges = shifts.parse(variant_settings(task, "randomised")["task.randomize"], ranges=True)
    assert set(ranges) == usable
    for text, settings in transfer.SHIFTS.values():
        for name, (value, _) in shifts.parse(text).items():
            if name in usable:
                assert ranges[name][0] <= value <= ranges[name][1], (name, value)


def test_block_fits_randomised_budget_is_its_budget_over_the_training_ranges():
    """`budget-randomised` is Block Fit's `budget` run (the same seeds, env steps and
    learning settings) with the `randomised` variant's ranges written out."""
    from experiments.tables.sweep import variant_settings

    randomised = variant_settings("blockfit", "budget-randomised")
    assert randomised == {**variant_settings("blockfit", "budget"),
                          **variant_settings("blockfit", "randomised")}
    assert shifts.parse(randomised["task.randomize"], ranges=True)  # ranges, not the marker


# ---- the transfer evaluation ------------------------------------------------------------------
def success_of(task, texts, policy, episodes):
    """The (S, seeds, episodes) success of every batch of `transfer.shift_batches`."""
    return np.concatenate([e.solved for _, e in transfer.shift_batches(task, {}, texts, policy,
                                                                       episodes)])


def test_transfer_nominal_is_the_plain_scripted_evaluation_bit_for_bit(monkeypatch):
    """The transfer evaluation's nominal row gives the episodes that the unshifted env's
    scripted policy gives on the same starts; shifted rows beside it are written batch by
    batch (an interrupted evaluation keeps every batch done)."""
    episodes = 16
    solved = success_of("blockfit", [""], "scripted", episodes)
    monkeypatch.setattr(transfer, "MAX_BATCH", 2 * episodes)
    names = ["latency 1 control step", "mass x0.8", "friction x2"]
    saved, written = {"shifts": {}}, []
    transfer.evaluate("blockfit", {}, names, transfer.usable_shifts("blockfit", {}),
                      "scripted", episodes, saved, lambda s: written.append(list(s["shifts"])),
                      log=lambda line: None)
    assert written == [names[:2], names]
    assert all(saved["shifts"][n]["episodes"] == episodes for n in names)
    env = tasks.make("blockfit")
    config_ids, _ = transfer.test_layout(env, episodes)
    keys = jax.random.split(jax.random.PRNGKey(0), episodes)
    plain = jax.jit(lambda: scripted.episode_outcomes(
        env, scripted.scripted_act(env), keys, config_ids).solved)()
    assert solved.shape == (1, 1, episodes)
    np.testing.assert_array_equal(solved[0, 0], np.asarray(plain))
    assert set(config_ids[:len(set(config_ids))]) == set(
        np.concatenate([env.split_ids("test-small"), env.split_ids("test-large")]))


def test_an_episode_gone_non_finite_or_out_of_contact_room_is_reported_not_only_failed():
    """An episode whose observation turns NaN is flagged as gone non-finite, one whose
    physics ran out of contact room as overflowed, the others neither (the evaluations
    report such episodes instead of counting them as failures)."""
    env = tasks.make("reach1d")
    config_ids, _ = transfer.test_layout(env, 4)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    zeros = jnp.zeros((4, env.action_size))

    def act(states, key):  # after its first step: env 0's observation NaN, env 1 overflowed
        states = jax.vmap(env.step)(states, zeros)
        metrics = {**states.metrics, "overflow": states.metrics["overflow"].at[1].set(1.0)}
        return states.replace(obs=states.obs.at[0].set(jnp.nan), metrics=metrics)

    episodes = jax.jit(lambda: scripted.episode_outcomes(env, act, keys, config_ids))()
    np.testing.assert_array_equal(episodes.nonfinite, [True, False, False, False])
    np.testing.assert_array_equal(episodes.overflowed, [False, True, False, False])


@pytest.mark.smoke
def test_a_transfer_batch_out_of_contact_room_raises_and_writes_no_row(monkeypatch):
    """A batch in which an episode ran out of contact room stops the evaluation with the
    fix to make, before any of its rows is written (as the scripted check does)."""
    episodes = 4
    overflowed = np.zeros((1, 1, episodes), bool)
    overflowed[0, 0, 2] = True
    batch = scripted.Episodes(np.ones_like(overflowed), np.zeros_like(overflowed), overflowed)
    monkeypatch.setattr(transfer, "shift_batches", lambda *args: iter([(0, batch)]))
    saved, written = {"shifts": {}}, []
    with pytest.raises(RuntimeError, match="1 episodes of reach1d under nominal ran out of "
                                           "contact room; raise contacts_per_world"):
        transfer.evaluate("reach1d", {}, ["nominal"], set(), "scripted", episodes, saved,
                          written.append, log=lambda line: None)
    assert saved == {"shifts": {}} and written == []


def test_a_randomised_policy_is_evaluated_without_its_training_randomisation():
    """A run trained with `task.randomize` is evaluated on the task without it (each row's
    shift alone), its other task settings kept."""
    from experiments.tables.sweep import variant_settings

    config = make_config("blockfit", "exp-single", "cpu",
                         {**variant_settings("blockfit", "randomised"),
                          "task.episode_length": "7"})
    assert config.task_settings["randomize"]
    settings = transfer.evaluated_settings(config.task_settings)
    assert settings == {"episode_length": 7}
    env = tasks.make("blockfit", **settings)
    assert not env.settings.carries_shift and not env.settings.randomize


def test_a_trained_runs_seeds_run_in_one_program_as_each_seed_alone(tmp_path):
    """`--run`'s kept seeds, batched in one program, succeed episode for episode as each
    seed's policy stepped alone does, by its mode and (`--samples`) by its samples; a
    record is named after the run's folder and says which method it holds and how it
    acted."""
    from train import ppo
    from train import run as train_run
    from train.record import load_policy

    config = make_config("reach1d", "exp-single", "cpu", seeds=2, num_envs=8, num_steps=10,
                         num_minibatches=2, total_env_steps=320, eval_episodes=2)
    run_dir = tmp_path / "reach1d_tiny"
    train_run.run(config, run_dir)
    episodes = 8
    env = tasks.make("reach1d")
    config_ids, _ = transfer.test_layout(env, episodes)
    keys = jax.random.split(jax.random.PRNGKey(0), episodes)
    outcomes = []
    for deterministic, flags in ((True, []), (False, ["--samples"])):
        solved = success_of("reach1d", [""], transfer.trained_seeds(run_dir, deterministic),
                            episodes)
        outcomes.append(solved)
        assert solved.shape == (1, 2, episodes) and transfer.kept_seeds(run_dir) == [0, 1]
        for seed in range(2):
            agent, params, stats = load_policy(run_dir, seed)
            alone = jax.jit(lambda: scripted.episode_outcomes(
                env, lambda states, key: ppo.policy_step(agent, params, stats, states, key,
                                                         deterministic)[0],
                keys, config_ids).solved)()
            np.testing.assert_array_equal(solved[0, seed], np.asarray(alone))
        record = tmp_path / f"record{len(flags)}.json"
        assert transfer.main(["--task", "reach1d", "--run", str(run_dir), "--shifts", "nominal",
                              "--episodes", str(episodes), "--record", str(record),
                              *flags]) == 0
        saved = json.loads(record.read_text())
        assert saved["policy"] == "exp-single" and saved["run"]["dir"] == str(run_dir)
        assert saved["actions"] == ("mode" if deterministic else "samples")
        assert saved["shifts"]["nominal"]["per_seed"] == solved[0].mean(1).round(4).tolist()
    assert not np.array_equal(*outcomes)  # these starts tell the samples from the mode
    assert transfer.record_name("reach1d", run_dir, "exp-single") == "tiny"
    assert transfer.record_name("reach1d", run_dir, "exp-single", samples=True) == "samples_tiny"
    assert transfer.record_name("reach1d", None, "scripted") == "scripted"


@pytest.mark.smoke
def test_a_transfer_record_names_every_shift_the_task_cannot_feel(tmp_path):
    """Whatever `--shifts` asks for, the record's n/a list is the task's whole one, and a
    call that evaluates nothing (a shift it cannot feel) still writes the record."""
    record = tmp_path / "scripted.json"
    assert transfer.main(["--task", "blockfit", "--shifts", "armature x2",
                          "--record", str(record)]) == 0
    skipped = json.loads(record.read_text())["skipped"]
    assert set(skipped) == {"joint damping x2", "armature x2", "torque limits x0.8",
                            "object damping x0.5", "object damping x2"}
    assert json.loads(record.read_text())["shifts"] == {}
