"""The Franka Panda and the Hex-Screw task (paper section 4, appendices A.1, A.3, B.3).

One env and a few jitted programs shared by every test (module scope): on CPU an env step
is 20 physics steps of a 7-link arm and MJX compile time dominates.
"""

import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import tasks
from experiments.probes import scripted
from experiments.probes.key_slip import IN_SOCKET
from experiments.probes.selection_sequences import screw_turns, sequences
from objctrl import geometry
from tasks.franka import hexscrew, panda
from tests import rollouts

# The Panda's published kinematics, modified DH (Craig convention): a, d, alpha.
DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
      (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
      (0.088, 0.0, np.pi / 2), (0.0, 0.107, 0.0))
LIMITS = np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                   [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]])
SCRIPTED_STEPS = 150  # of the task's 250: the scripted policy needs 40-130
BATCH = 8  # envs of every batched program here (one compiled reset)


def dh_frames(q):
    """World frames (4 x 4) of links 1-7 and the flange by the DH table, in numpy."""
    frames, pose = [], np.eye(4)
    for (a, d, alpha), theta in zip(DH, list(q) + [0.0]):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        pose = pose @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d],
                                [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])
        frames.append(pose)
    return frames


@pytest.fixture(scope="module")
def env():
    return tasks.make("hexscrew", episode_length=SCRIPTED_STEPS)


@pytest.fixture(scope="module")
def reset(env):
    return jax.jit(jax.vmap(env.reset_to))


def test_forward_kinematics_match_the_dh_table():
    model = hexscrew.mj_model(hexscrew.HexScrewSettings(), 1.0)
    data = mujoco.MjData(model)
    bodies = [model.body(f"link{i}").id for i in range(1, 8)] + [model.body("flange").id]
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(LIMITS[:, 0], LIMITS[:, 1])
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        for body, frame in zip(bodies, dh_frames(q)):
            np.testing.assert_allclose(data.xpos[body], frame[:3, 3], atol=1e-6)
            np.testing.assert_allclose(data.xmat[body].reshape(3, 3), frame[:3, :3], atol=1e-6)


def test_tool_wrench_recovers_a_wrench_on_the_tip(env, reset):
    """J^T w mapped back through `tool_wrench` is w (the arm's Jacobian has full rank)."""
    state = reset(jax.random.split(jax.random.PRNGKey(0), BATCH), jnp.arange(BATCH) % 9)
    jacobian = jax.vmap(env.tip_jacobian)(state.pipeline_state)
    wrench = jax.random.normal(jax.random.PRNGKey(1), (BATCH, 6)) * jnp.array([20.0] * 3 + [1.0] * 3)
    torques = jnp.einsum("bij,bi->bj", jacobian, wrench)
    free = jnp.ones((BATCH, panda.NUM_JOINTS), bool)
    np.testing.assert_allclose(jax.vmap(panda.tool_wrench)(jacobian, torques, free), wrench,
                               atol=1e-3)
    free = free.at[:, 3].set(False)  # joint 4 at its limit: w meets the other six joints'
    dropped = jax.vmap(panda.tool_wrench)(jacobian, torques, free)  # equations (near HOME
    np.testing.assert_allclose(  # joints 1 and 3 align, so they no longer fix w alone)
        jnp.einsum("bij,bi->bj", jacobian, dropped)[:, free[0]], torques[:, free[0]], atol=0.02)


def test_tool_wrench_stays_the_least_norm_fit_where_the_free_joints_lose_rank(env):
    """Door's pull can press joint 6 to its limit with joint 2 at 0, where joints 1 and 3
    share an axis: the free joints' Jacobian is singular. The wrench is still the least-
    norm fit of their torques (finite, no larger than the true wrench, reproducing their
    torques), and the limit's torque on joint 6 is left out."""
    model = env.mj_model_for(0)
    data = mujoco.MjData(model)
    joints = [model.joint(f"joint{i + 1}") for i in range(panda.NUM_JOINTS)]
    q = np.array([-0.12, 0.0, -0.107, -2.238, -0.402, LIMITS[5, 1], -1.974])
    data.qpos[[int(j.qposadr[0]) for j in joints]] = q
    mujoco.mj_kinematics(model, data)
    ids = [j.id for j in joints]
    jacobian = panda.hinge_jacobian(*(jnp.asarray(x, jnp.float32) for x in (
        data.xanchor[ids], data.xaxis[ids], data.site_xpos[model.site("tip").id])))
    wrench = jnp.array([20.0, -10.0, 30.0, 1.0, -0.5, 0.8])
    torques = (jacobian.T @ wrench).at[5].add(40.0)  # joint 6's limit pushes back
    free = panda.off_limits(jnp.asarray(q, jnp.float32), jnp.asarray(LIMITS, jnp.float32))
    assert np.array_equal(free, np.arange(panda.NUM_JOINTS) != 5)
    fitted = panda.tool_wrench(jacobian, torques, free)
    assert jnp.isfinite(fitted).all()
    assert jnp.linalg.norm(fitted) <= jnp.linalg.norm(wrench) * 1.001
    np.testing.assert_allclose((jacobian.T @ fitted)[free], torques[free], atol=0.02)


def _vertical_quat(yaw):
    """The tip frame pointing down (x along the world's x turned by yaw about z)."""
    return geometry.quat_mul(jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]),
                             jnp.array([0.0, 1.0, 0.0, 0.0]))


REACH_POLICY_STEPS = 20  # 200 control steps, 2 s


def test_impedance_brings_the_tip_to_target_poses(env, reset):
    """From random starts, with no contact, the tip reaches random poses (within 4 cm
    sideways, 3-9 cm above the socket, tilted up to 10 deg and turned up to 20 deg) to
    5 mm and 3 deg within REACH_POLICY_STEPS policy steps."""
    n = BATCH
    keys = jax.random.split(jax.random.PRNGKey(1), 4)
    state = reset(jax.random.split(keys[0], n), jnp.arange(n) % 3)
    top = env._socket_top[1]
    position = top + jax.random.uniform(keys[1], (n, 3), minval=jnp.array([-0.04, -0.04, 0.03]),
                                        maxval=jnp.array([0.04, 0.04, 0.09]))
    tilt = jax.random.uniform(keys[2], (n, 3), minval=-1.0, maxval=1.0) * np.radians(10) / np.sqrt(2)
    yaw = jax.random.uniform(keys[3], (n,), minval=-1.0, maxval=1.0) * np.radians(20)
    quat = jax.vmap(lambda t, y: geometry.quat_mul(
        geometry.axis_angle_to_quat(t.at[2].set(0.0)), _vertical_quat(y)))(tilt, yaw)

    @jax.jit
    @jax.vmap
    def reach(state, position, quat):
        def policy_step(state, _):
            state = env.advance(state, lambda data, slots: (
                env.pose_delta(data, position, quat), slots))
            return state, None
        return jax.lax.scan(policy_step, state, None, length=REACH_POLICY_STEPS)[0]

    final = reach(state, position, quat)
    error = jax.vmap(env.pose_delta)(final.pipeline_state, position, quat)
    assert float(jnp.max(jnp.linalg.norm(error[:, :3], axis=1))) < 0.005
    assert float(jnp.max(np.degrees(jnp.linalg.norm(error[:, 3:], axis=1)))) < 3.0
    assert float(final.metrics["overflow"].sum()) == 0.0


def test_the_screw_turns_only_when_the_lock_conditions_hold(env, reset):
    """A hand-written tip target per env (size 1, two starts each): centred and pressing
    30 N, the key's 30 deg turn turns the screw (less the key's free play in the socket);
    pressing 8 N (below lock_force), 3 mm off the axis (on the socket's rim), or held 4 mm
    above the floor (too shallow), the same turn leaves it held, and it holds the key: in
    the socket the key turns no further than its clearance's free play and the contacts'
    give (3 deg), not round through the walls."""
    config = 1
    offsets = jnp.tile(jnp.array([0.0, 0.0, 0.003, 0.0]), 2)  # m along x from the axis
    press = jnp.tile(jnp.array([30.0, 8.0, 30.0, -4.0]), 2)  # N into the floor; < 0: mm above
    floor, top = env._socket_floor, env._socket_top[config]
    k = env.settings.stiffness

    def delta(data, offset, press):
        tip = data.site_xpos[env._tip_site]
        goal = floor[:2] + jnp.array([offset, 0.0])
        sideways = goal - tip[:2]
        high = tip[2] > top[2] + 0.002
        in_line = geometry.safe_norm(sideways) < 3e-4
        depth = jnp.where(press > 0, -press / k, -press * 1e-3)
        z = jnp.where(high & ~in_line, top[2] + 0.01, floor[2] + depth)
        on_rim = -env.end_effector(data).force[2] > 5.0
        turning = jnp.where(offset > 0, on_rim, tip[2] < floor[2] + jnp.maximum(depth, 0.0) + 0.0015)
        quat = _vertical_quat(jnp.where(turning, np.radians(-30.0), 0.0))
        return env.pose_delta(data, jnp.concatenate([goal, z[None]]), quat)

    @jax.jit
    @jax.vmap
    def run(state, offset, press):
        def policy_step(state, _):
            state = env.advance(state, lambda data, slots: (delta(data, offset, press), slots))
            return state, env.lock_conditions(state.pipeline_state)
        return jax.lax.scan(policy_step, state, None, length=40)

    start = reset(jax.random.split(jax.random.PRNGKey(2), BATCH), jnp.full(BATCH, config))
    final, conditions = run(start, offsets, press)
    turned = np.degrees(np.asarray(final.metrics["screw_angle"])).reshape(2, 4)
    play = hexscrew.key_free_play_deg(env.settings.socket_clearance)
    assert (turned[:, 0] < -(30.0 - play - 1.0)).all(), turned  # the key's turn less its play
    np.testing.assert_array_less(np.abs(turned[:, 1:]), 1.0)  # held, creeping under the torque
    key_in_screw = np.degrees(np.asarray(jax.vmap(env.key_yaw)(final.pipeline_state))).reshape(
        2, 4) - turned
    np.testing.assert_array_less(np.abs(key_in_screw[:, [1, 3]]), play + 3.0)
    late = np.asarray(conditions[:, -10:]).reshape(2, 4, 10, 3)  # the last 10 steps
    assert late[:, 0].all()
    assert not late[:, 1, :, 0].any() and late[:, 1, :, 1:].all()  # too light, centred, deep
    assert not late[:, 2, :, 2].any()  # off the axis
    assert not late[:, 3, :, 1].any()  # too shallow


def test_scripted_policy_solves_every_size(env):
    """The hand-written selection (tasks.franka.hexscrew.HexScrew.scripted_policy) solves at
    least 90% of 8 random starts of every size, train and test, within SCRIPTED_STEPS."""
    rates = scripted.success_per_config(env, starts=8, split=None)  # every split at once
    assert min(rates.values()) >= 0.9, rates


def test_scripted_policy_solves_each_size_under_warp_with_room_for_its_batch(tmp_path):
    """Under impl=warp (where warp-lang is installed) the scripted probe's one start on
    each test-small size succeeds and no world runs out of contact room: Warp's room is
    shared by the batch's worlds, so the probe sizes it for every configuration's starts
    at once (`scripted.episodes_per_call`), not one configuration's."""
    pytest.importorskip("warp")
    out = tmp_path / "rates.json"
    scripted.main(["--task", "hexscrew", "--split", "test-small", "--starts", "1",
                   "--impls", "warp", "--out", str(out)])
    rates = json.loads(out.read_text())["success"]["warp"]
    assert len(rates) == 3 and min(rates.values()) == 1.0, rates


def test_random_selections_stay_finite(env, reset):
    """Uniformly random controller selections for a whole 250-step episode: no NaN, no
    contact overflow, the screw's angle and the tip's pose bounded."""
    long_env = tasks.make("hexscrew")
    state = jax.jit(jax.vmap(long_env.reset_to))(jax.random.split(jax.random.PRNGKey(3), BATCH),
                                                 jnp.arange(BATCH) % 9)
    final = rollouts.random_selections(long_env, state, jax.random.PRNGKey(4))
    rollouts.assert_finite_without_overflow(final)
    tip = final.pipeline_state.site_xpos[:, long_env._tip_site]
    assert float(jnp.max(jnp.abs(tip - long_env._socket_top[1]))) < 0.5
    features = jax.jit(jax.vmap(long_env.controller_features))(final)  # 3-Exp-Features' input
    force_rows = long_env.controller_index("force-down")
    assert float(jnp.max(jnp.abs(features[:, force_rows, 4:7]))) == pytest.approx(1.0)
    assert float(jnp.max(jnp.abs(features))) < 10.0  # every column near the unit axes' scale


def test_the_declared_easier_start_holds_the_key_above_each_socket():
    """start_above_socket = 5 mm: every size's start posture puts the tip 5 mm above its
    socket's top, on the axis, the key pointing down (MuJoCo's own kinematics)."""
    easy = tasks.make("hexscrew", start_above_socket=0.005, start_joint_noise=0.0)
    for config_id in range(len(easy.config_names)):
        model = easy.mj_model_for(config_id)
        data = mujoco.MjData(model)
        data.qpos[:panda.NUM_JOINTS] = np.asarray(easy._start_postures[config_id])
        mujoco.mj_kinematics(model, data)
        tip = model.site("tip").id
        np.testing.assert_allclose(data.site_xpos[tip] - np.asarray(easy._socket_top[config_id]),
                                   [0.0, 0.0, 0.005], atol=5e-5)
        np.testing.assert_allclose(data.site_xmat[tip].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-3)
    hexscrew.HexScrewSettings(start_above_socket=-0.006)  # in the socket, above the lock
    with pytest.raises(ValueError, match="above the lock's depth in the shallowest socket"):
        hexscrew.HexScrewSettings(start_above_socket=-0.0065)


def test_a_noisy_start_in_the_socket_leaves_the_key_clear_of_its_walls():
    """start_above_socket = -6 mm with the joint noise of the CPU learning check: every
    size's resets put the tip on its declared point (within 10 um) whatever the noise did
    to the arm, so no part of the key starts inside the socket's walls (MuJoCo's own
    contacts at the reset posture: none)."""
    inside = tasks.make("hexscrew", start_above_socket=-0.006, start_joint_noise=0.005)
    configs = jnp.repeat(jnp.arange(len(inside.config_names)), 2)
    starts = jax.jit(jax.vmap(inside.reset_to))(
        jax.random.split(jax.random.PRNGKey(5), len(configs)), configs)
    tips = np.asarray(starts.pipeline_state.site_xpos[:, inside._tip_site])
    points = np.asarray(inside._socket_top)[np.asarray(configs)] + [0.0, 0.0, -0.006]
    np.testing.assert_allclose(tips, points, atol=1e-5)
    arms = np.asarray(starts.pipeline_state.qpos[:, inside._arm_qpos])
    assert np.abs(arms[::2] - arms[1::2]).max() > 1e-3  # the noise still moves the arm
    for config_id, qpos in zip(np.asarray(configs), np.asarray(starts.pipeline_state.qpos)):
        model = inside.mj_model_for(int(config_id))
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        assert data.ncon == 0, inside.config_names[config_id]


def test_the_curriculum_starts_training_episodes_on_the_axis_and_evaluation_at_home():
    """curriculum_share = 0.5 from the paper's start: about half the training resets
    (`reset`) put the tip on the socket's axis at a height within [curriculum_low,
    curriculum_high] above its top, the key pointing down and clear of the walls (MuJoCo's
    contacts: none); the others, and every evaluation reset (`reset_to`), are the paper's
    start, the same as without the curriculum for the same key."""
    settings = dict(curriculum_share=0.5, curriculum_low=-0.006, curriculum_high=0.02)
    env, plain = tasks.make("hexscrew", **settings), tasks.make("hexscrew")
    keys = jax.random.split(jax.random.PRNGKey(6), 32)
    configs = jnp.arange(32) % len(env.config_names)
    training = jax.jit(jax.vmap(env.training_initial_data))(keys, configs)[0]
    paper = jax.jit(jax.vmap(plain.initial_data))(keys, configs)[0]
    tips = np.asarray(training.site_xpos[:, env._tip_site])
    offsets = tips - np.asarray(env._socket_top)[np.asarray(configs)]
    easier = np.linalg.norm(tips - np.asarray(paper.site_xpos[:, env._tip_site]), axis=1) > 1e-6
    assert 8 <= easier.sum() <= 24
    np.testing.assert_allclose(offsets[easier, :2], 0.0, atol=1e-5)
    assert np.all((offsets[easier, 2] > -0.006 - 1e-5) & (offsets[easier, 2] < 0.02 + 1e-5))
    assert offsets[easier, 2].min() < 0.0 < offsets[easier, 2].max()  # in and above the socket
    axes = np.asarray(training.site_xmat[:, env._tip_site]).reshape(-1, 3, 3)[:, :, 2]
    np.testing.assert_allclose(axes[easier], np.tile([0.0, 0.0, -1.0], (easier.sum(), 1)),
                               atol=0.02)
    np.testing.assert_array_equal(np.asarray(training.qpos)[~easier],
                                  np.asarray(paper.qpos)[~easier])
    for config_id, qpos in zip(np.asarray(configs)[easier], np.asarray(training.qpos)[easier]):
        model = env.mj_model_for(int(config_id))
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        assert data.ncon == 0, env.config_names[config_id]
    evaluation = jax.jit(jax.vmap(env.reset_to))(keys, configs).pipeline_state
    np.testing.assert_array_equal(np.asarray(evaluation.qpos), np.asarray(paper.qpos))
    trained = jax.jit(jax.vmap(env.reset))(keys)  # what PPO's rollouts restart from
    axis = np.asarray(env._socket_top)[np.asarray(trained.info["config"]), :2]
    on_axis = np.linalg.norm(np.asarray(trained.pipeline_state.site_xpos[:, env._tip_site, :2])
                             - axis, axis=1) < 1e-5
    assert 0 < on_axis.sum() < len(keys)
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        hexscrew.HexScrewSettings(curriculum_share=1.5)
    with pytest.raises(ValueError, match="curriculum_low must keep the tip above"):
        hexscrew.HexScrewSettings(curriculum_low=-0.0065)


def test_the_key_turns_in_its_socket_only_within_the_clearance_free_play():
    """`hexscrew.key_free_play_deg`: no turn in a socket that fits the key exactly, a free
    half-turn of the hexagon's 60 deg where the socket's apothem reaches the key's
    corner radius (clearance 2 / sqrt(3) - 1), monotone between; the key's contact settings
    are checked before anything compiles."""
    assert hexscrew.key_free_play_deg(0.0) == pytest.approx(0.0, abs=1e-6)
    assert hexscrew.key_free_play_deg(2 / np.sqrt(3) - 1) == pytest.approx(30.0, abs=1e-4)
    plays = [hexscrew.key_free_play_deg(c) for c in np.linspace(0.0, 0.15, 16)]
    assert np.all(np.diff(plays) > 0)
    with pytest.raises(ValueError, match="at least 2 timesteps"):
        hexscrew.HexScrewSettings(key_contact_timeconst=0.005)
    with pytest.raises(ValueError, match="0 < dmin <= dmax < 1"):
        hexscrew.HexScrewSettings(key_contact_dmin=0.99, key_contact_dmax=0.95)


def test_one_controller_a_step_cannot_turn_the_screw_the_held_triple_can():
    """From the seated key (experiments.probes.selection_sequences): the held press-and-turn
    turns the screw of size 1 by more than 20 deg in 30 policy steps, while force-down and
    rotate-cw alternating (1-Ctrlr's only way to press and turn) turn it by less than
    5 deg: a rotate-only selection composes no push, so the lock holds (our execution)."""
    seated = tasks.make("hexscrew", **IN_SOCKET)
    size_1 = [seated.config_names.index("x1")]
    by_name = sequences(seated)
    held, _ = screw_turns(seated, by_name["held (force-down, keep-vertical, rotate-cw)"], 2,
                          30, jax.random.PRNGKey(0), size_1)
    alternating, _ = screw_turns(seated, by_name["force-down, rotate-cw"], 2, 30,
                                 jax.random.PRNGKey(0), size_1)
    assert held.max() < -20.0, held
    assert alternating.min() > -5.0, alternating
