"""The Door-Opening task (paper section 4, appendices A.1, B.4): the latch, the handle's
spring, the gripper and the hand-written policy that proves the task solvable.

One env and a few jitted programs shared by every test (module scope), as for Hex-Screw.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import tasks
from experiments.probes import scripted
from tasks.franka import door
from tests import rollouts

BATCH = 8  # envs of every batched program here (one compiled reset)
SCRIPTED, NEVER_TURN, RELEASED = 0, 1, 2  # the latch test's three cases


@pytest.fixture(scope="module")
def env():
    return tasks.make("door")


@pytest.fixture(scope="module")
def reset(env):
    return jax.jit(jax.vmap(env.reset_to))


def test_start_poses_are_sampled_relative_to_each_handle_and_not_aligned(env):
    """Every start posture of every configuration (MuJoCo's own kinematics) puts the tip
    within start_position_range of each axis about the point start_distance in front of
    its grasp point, the tool turned from the handle's frame by start_turn_deg within the
    tilt and yaw ranges: the handle's frame is never given, and the draws spread over the
    ranges."""
    c = env.settings
    low = np.radians(c.start_turn_deg - c.start_tilt_range_deg)
    high = np.radians(c.start_turn_deg + c.start_tilt_range_deg + c.start_yaw_range_deg)
    for config_id in range(len(env.config_names)):
        model = env.mj_model_for(config_id)
        grasp, frame = door.grasp_frame(model)
        data = mujoco.MjData(model)
        offsets, turns = [], []
        for posture in np.asarray(env._start_postures[config_id]):
            data.qpos[:7] = posture
            mujoco.mj_kinematics(model, data)
            tip = data.site_xmat[model.site("tip").id].reshape(3, 3)
            offsets.append(data.site_xpos[model.site("tip").id]
                           - (grasp - c.start_distance * frame[:, 2]))
            turns.append(np.arccos(np.clip(tip[:, 2] @ frame[:, 2], -1.0, 1.0)))
        offsets, turns = np.array(offsets), np.array(turns)
        assert np.abs(offsets).max() <= c.start_position_range + 1e-4, config_id
        assert low - 1e-3 <= turns.min() and turns.max() <= high + 1e-3, config_id
        assert (offsets.max(0) - offsets.min(0) > c.start_position_range).all(), config_id
        assert turns.max() - turns.min() > np.radians(c.start_tilt_range_deg), config_id


def test_gripper_rows_set_and_hold_the_command(env, reset):
    """The highest-priority gripper row decides; a selection without one keeps the
    command; the features of the two rows tell them apart by their target gap."""
    i = env.controller_index
    command = lambda order, current: float(env.gripper_command(jnp.array(order), current))
    assert command([i("close"), i("open"), 0], 0.0) == 1.0
    assert command([i("pos-grasp"), i("open"), i("close")], 1.0) == 0.0
    assert command([i("pos-grasp"), i("curl"), 0], 1.0) == 1.0
    assert command([i("pos-grasp"), 0, 0], 0.0) == 0.0
    state = reset(jax.random.split(jax.random.PRNGKey(0), BATCH), jnp.arange(BATCH) % 7)
    features = jax.jit(jax.vmap(env.controller_features))(state)
    assert features.shape == (BATCH, env.num_controllers, 13)
    close, open_ = features[:, i("close")], features[:, i("open")]
    assert float(jnp.min(jnp.abs(close - open_).sum(-1))) > 0.1
    assert bool(jnp.all(jnp.isfinite(features)))
    pull = features[:, i("pull")]  # the 50 N target, in units of f_d
    np.testing.assert_allclose(np.linalg.norm(pull[:, 4:7], axis=-1), 1.0, rtol=1e-5)
    assert float(jnp.max(jnp.abs(features))) < 10.0  # every column near the unit axes' scale


def _test_policy(env, state, mode):
    """The scripted selection, changed by `mode`: NEVER_TURN pulls as soon as it holds the
    lever, the handle unturned; RELEASED selects nothing (null controllers only)."""
    i = env.controller_index
    order = env.scripted_policy(state)
    turning = jnp.all(order == jnp.array([i("curl"), i("align-y"), i("align-z")]))
    order = jnp.where((mode == NEVER_TURN) & turning,
                      jnp.array([i("pull"), i("align-y"), i("align-z")]), order)
    return jnp.where(mode == RELEASED, jnp.zeros(3, jnp.int32), order)


def test_the_latch_holds_until_the_handle_is_turned(env, reset):
    """Per start (config train-1 and C): the scripted policy opens the door; pulling with
    the full force for the whole episode without turning the handle leaves it shut; a
    handle left at its stop with nothing holding it springs back."""
    modes = jnp.array([SCRIPTED, NEVER_TURN, RELEASED, NEVER_TURN] * 2)
    configs = jnp.array([0] * 4 + [6] * 4)

    @jax.jit
    @jax.vmap
    def run(state, mode):
        turned = state.pipeline_state.qpos.at[env._handle_qpos].set(np.pi / 2)
        state = jax.tree.map(lambda a, b: jnp.where(mode == RELEASED, a, b),
                             state.replace(pipeline_state=state.pipeline_state.replace(
                                 qpos=turned)), state)

        def policy_step(state, _):
            state = env.step_selection(state, _test_policy(env, state, mode))
            m = state.metrics
            return state, (m["panel_angle"], m["handle_angle"], m["contact_force"])
        return jax.lax.scan(policy_step, state, None, length=env.episode_length)[1]

    start = reset(jax.random.split(jax.random.PRNGKey(1), BATCH), configs)
    panel, handle, force = map(np.asarray, run(start, modes))
    panel, handle = np.degrees(panel), np.degrees(handle)
    for k, mode in enumerate(np.asarray(modes)):
        if mode == SCRIPTED:
            assert panel[k].max() > 30.0, k
        elif mode == NEVER_TURN:
            assert panel[k].max() < 1.0 and handle[k].max() < 10.0, k
            assert (force[k] > 0.9 * env.settings.pull_force).sum() >= 20, k  # pulled, 20 steps
        else:
            assert handle[k, 5:].max() < 3.0, k  # within half a second
            assert panel[k].max() < 1.0, k


def test_scripted_policy_opens_every_configuration(env):
    """The hand-written selection (tasks.franka.door.Door.scripted_policy) opens the door in at
    least 90% of 8 random starts of every configuration, train and test."""
    rates = scripted.success_per_config(env, starts=8, split=None)  # every split at once
    assert min(rates.values()) >= 0.9, rates


def test_ee_space_action_drives_the_gripper(env, reset):
    """EE-Space's seventh action closes the gripper where positive and opens it where not
    (the arm still, away from the lever)."""
    state = reset(jax.random.split(jax.random.PRNGKey(2), BATCH), jnp.arange(BATCH) % 7)
    step = jax.jit(jax.vmap(env.step))
    action = jnp.zeros((BATCH, 7))
    closed = step(step(state, action.at[:, 6].set(1.0)), action.at[:, 6].set(1.0))
    width = jax.vmap(env.gripper_width)
    assert float(jnp.max(width(closed.pipeline_state))) < 0.005
    opened = step(step(closed, action.at[:, 6].set(-1.0)), action.at[:, 6].set(-1.0))
    assert float(jnp.min(width(opened.pipeline_state))) > 0.07


def test_random_selections_stay_finite(env, reset):
    """Uniformly random controller selections for a whole episode: no NaN, no contact
    overflow, the tip near the door and every joint of the door within its range."""
    state = reset(jax.random.split(jax.random.PRNGKey(3), BATCH), jnp.arange(BATCH) % 7)
    final = rollouts.random_selections(env, state, jax.random.PRNGKey(4))
    rollouts.assert_finite_without_overflow(final)
    tip = final.pipeline_state.site_xpos[:, env._tip_site]
    grasp = final.pipeline_state.site_xpos[:, env._grasp_site]
    assert float(jnp.max(jnp.linalg.norm(tip - grasp, axis=1))) < 0.6
    panel, handle = final.metrics["panel_angle"], final.metrics["handle_angle"]
    assert float(panel.min()) > -0.02 and float(panel.max()) < np.pi / 2 + 0.02
    assert float(handle.min()) > -0.02 and float(handle.max()) < np.pi / 2 + 0.02


def test_a_joint_at_its_limit_reads_as_no_tool_force(env):
    """An arm free of contact with joint 4 pushed past its upper limit: the limit's
    constraint force is on the joint, yet the tool's force reads zero."""
    model = env._mj_model
    data = mujoco.MjData(model)
    data.qpos[:7] = env.home
    data.qpos[3] = model.joint("joint4").range[1] + 0.004
    mujoco.mj_forward(model, data)
    assert data.ncon == 0 and abs(data.qfrc_constraint[model.joint("joint4").dofadr[0]]) > 0.5
    force = jax.jit(env.end_effector)(mjx.put_data(model, data)).force
    assert np.linalg.norm(force) < 1e-3, force


def test_start_postures_keep_a_margin_from_the_joint_limits(env):
    """Every start, its joint noise included, is at least START_LIMIT_MARGIN inside the
    arm's range, where no limit force can read as contact force."""
    joint_range = env._mj_model.jnt_range[:7]
    starts = np.asarray(env._start_postures)
    gap = np.minimum(starts - joint_range[:, 0], joint_range[:, 1] - starts)
    assert gap.min() - env.settings.start_joint_noise >= door.START_LIMIT_MARGIN, gap.min()


def test_an_episode_rolls_out_without_a_path_picture(tmp_path, capsys):
    """`experiments.pictures.rollout` on Door, which draws no path of its own: the
    selections picture alone, and a trace line for every policy step to the episode's
    end."""
    from experiments.pictures import rollout

    assert rollout.main(["--task", "door", "--no-frames", "--trace", "--set",
                         "episode_length=3", "--out", str(tmp_path)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["door_train-1_scripted_selections.png"]
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("step ") and [line.split()[0] for line in lines[1:4]] == [
        "1", "2", "3"]
