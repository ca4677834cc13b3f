"""Block Fit and Block Push environments (paper section 4, appendices A.1, B.1-B.2).

One env per task and a handful of jitted programs shared by every test (module scope):
MJX compile time dominates on CPU.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tasks
from experiments.probes import scripted
from tasks import physics
from tasks.block.base import BlockSettings
from tasks.block import layouts as block_layouts
from tasks.block.fit import GOAL_WALL, ROOF
from tasks.block.layouts import PUSHED_HALF_SIZE, ROBOT_HALF_SIZE, WALL_HALF_THICKNESS
from tasks.block.push import VERTICAL_WALL
from train.config import ConfigError, typed_overrides
from train.envs import where_done


def cycling_configs(env, n):
    """n configuration ids cycling through the env's split."""
    return jnp.asarray(env.config_ids)[jnp.arange(n) % len(env.config_ids)]


@pytest.fixture(scope="module")
def fit():
    return tasks.make("blockfit")


@pytest.fixture(scope="module")
def fit_programs(fit):
    """Jitted (reset_to, step_selection, step, rollout of fixed orders) for a batch."""
    reset = jax.jit(jax.vmap(fit.reset_to))
    select = jax.jit(jax.vmap(fit.step_selection))
    ee_step = jax.jit(jax.vmap(fit.step))
    return reset, select, ee_step


def _place(state, poses):
    """Put each env's robot at poses (B, 3) at rest."""
    data = state.pipeline_state
    return state.replace(pipeline_state=data.replace(qpos=data.qpos.at[:, :3].set(poses),
                                                     qvel=jnp.zeros_like(data.qvel)))


def _rollout(step, state, actions):
    trajectory = []
    for action in actions:
        state = step(state, action)
        trajectory.append(state)
    return trajectory


def test_reset_and_step_are_deterministic_for_a_key(fit, fit_programs):
    reset, select, _ = fit_programs
    keys = jax.random.split(jax.random.PRNGKey(3), 8)
    configs = cycling_configs(fit, 8)
    orders = jax.random.randint(jax.random.PRNGKey(4), (8, 3), 0, fit.num_controllers)
    first = select(reset(keys, configs), orders)
    second = select(reset(keys, configs), orders)
    np.testing.assert_array_equal(first.obs, second.obs)
    other = select(reset(jax.random.split(jax.random.PRNGKey(5), 8), configs), orders)
    assert not np.allclose(first.obs, other.obs)


def test_walls_stop_the_block_under_the_largest_deltas(fit, fit_programs):
    reset, _, ee_step = fit_programs
    state = reset(jax.random.split(jax.random.PRNGKey(0), 2), jnp.zeros(2, jnp.int32))
    # layout A: env 0 above the shelf (its top face at y = 0.05) driven down at D_x;
    # env 1 in the slot under the shelf's end driven up into the slot's roof at D_x.
    corners = np.asarray(fit.layouts.corners[0])
    roof_y, slot_x = corners[ROOF, 1], (corners[ROOF, 0] + corners[ROOF + 1, 0]) / 2
    state = _place(state, jnp.array([[0.4, 0.5, 0.0], [slot_x, roof_y - 0.25, 0.0]]))
    actions = jnp.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    trajectory = _rollout(ee_step, state, [actions] * 15)
    qpos = np.stack([s.pipeline_state.qpos for s in trajectory])
    assert qpos[:, 0, 1].min() > WALL_HALF_THICKNESS + ROBOT_HALF_SIZE - 0.03
    assert qpos[:, 1, 1].max() < roof_y - WALL_HALF_THICKNESS - ROBOT_HALF_SIZE + 0.03


def test_force_controller_holds_its_target_and_contact_force_points_out_of_the_wall(
        fit, fit_programs):
    reset, select, _ = fit_programs
    state = reset(jax.random.split(jax.random.PRNGKey(0), 1), jnp.zeros(1, jnp.int32))
    # layout A's goal wall faces +x; the block starts 5 cm out, turned 3 deg, and is turned
    # flat against it on the way. (Put there exactly flat, MJX's box-box collision can
    # miss that contact altogether: experiments/results/notes/blocks.md.)
    goal = np.asarray(fit.layouts.goal[0])
    state = _place(state, jnp.array([[goal[0] + 0.05, goal[1] + 0.01, goal[2] + 0.05]]))
    order = jnp.array([[fit.controller_index("force-normal", GOAL_WALL),
                        fit.controller_index("rot-x-normal", GOAL_WALL), 0]])
    trajectory = _rollout(select, state, [order] * 20)
    force_on_block = np.stack([s.pipeline_state.qfrc_constraint[0, :2] for s in trajectory])
    normal = np.array([1.0, 0.0])
    held = force_on_block[-10:] @ normal
    assert np.all(held > 0), "contact force must point out of the wall"
    assert abs(np.median(held) - fit.settings.force_target) < 1.0, held
    assert np.all((held > 0.3 * fit.settings.force_target) & (held < 2 * fit.settings.force_target)), held
    assert np.all(np.abs(force_on_block[-10:, 1]) < 0.3 * held)  # along the normal


def test_rewards_match_the_appendix_formula(fit, fit_programs):
    reset, select, _ = fit_programs
    n = 16
    state = reset(jax.random.split(jax.random.PRNGKey(7), n), cycling_configs(fit, n))
    orders = np.random.default_rng(0).integers(0, fit.num_controllers, (6, n, 3))
    goal = np.asarray(fit.layouts.goal)[np.asarray(state.info["config"])]
    previous = np.asarray(state.pipeline_state.qpos)
    for order in orders:
        state = select(state, jnp.asarray(order))
        qpos = np.asarray(state.pipeline_state.qpos)

        def phi(q):  # the distance and the absolute angle difference to the goal
            d = np.linalg.norm(q[:, :2] - goal[:, :2], axis=1)
            a = np.abs(np.angle(np.exp(1j * (q[:, 2] - goal[:, 2]))))
            return d, a

        (d0, a0), (d1, a1) = phi(previous), phi(qpos)
        success = (d1 < 0.16) & (a1 < np.radians(5.0))
        expected = 10 * (d0 - d1) + 5 * (a0 - a1) - 0.1 + 1000 * success
        np.testing.assert_allclose(state.reward, expected, rtol=1e-4, atol=1e-4)
        previous = qpos


def test_long_random_rollouts_stay_finite(fit, fit_programs):
    reset, select, ee_step = fit_programs
    n = 64
    state = reset(jax.random.split(jax.random.PRNGKey(11), n), cycling_configs(fit, n))
    rng = np.random.default_rng(1)
    for t in range(60):
        if t % 2:
            state = select(state, jnp.asarray(rng.integers(0, fit.num_controllers, (n, 3))))
        else:
            state = ee_step(state, jnp.asarray(rng.uniform(-1, 1, (n, 3)), jnp.float32))
        for leaf in (state.obs, state.reward, state.pipeline_state.qpos):
            assert np.all(np.isfinite(leaf)), f"non-finite at step {t}"


@pytest.mark.parametrize("split", ["train", "test-small", "test-large"])
def test_scripted_policy_solves_every_configuration(split):
    rates = scripted.success_per_config(tasks.make("blockfit", split=split), starts=24)
    assert min(rates.values()) >= 0.95, rates


@pytest.mark.parametrize("motion", ["0.3,0,0", "0,0.3,0", "0,0,30"])
def test_a_rigidly_moved_layout_is_the_same_task(motion):
    """Every test layout moved in the world (walls, starts and goal: 0.3 m along x or y,
    or turned 30 deg about the origin) is solved by the scripted policy as often as where
    it was; the moved goal is the old one moved."""
    moved = tasks.make("blockfit", split="test-large", layout_motion=motion)
    here = tasks.make("blockfit", split="test-large")
    dx, dy, turn = (float(v) for v in motion.split(","))
    expected = np.asarray(block_layouts.rotate(here.layouts.goal[:, :2], np.radians(turn)))
    np.testing.assert_allclose(moved.layouts.goal[:, :2], expected + [dx, dy], atol=1e-5)
    rates = scripted.success_per_config(moved, starts=16)
    assert min(rates.values()) >= 0.95, rates


def test_scripted_push_policy_solves_train_configurations():
    """The Block Push rule solves every train configuration (8 starts each here; the
    64-start figures come from `make scripted TASK=blockpush`)."""
    rates = scripted.success_per_config(tasks.make("blockpush"), starts=8)
    assert min(rates.values()) >= 0.75 and np.mean(list(rates.values())) >= 0.9, rates


def test_one_program_serves_every_configuration(fit):
    """Different configs in one batch get different walls: the same start pose, pushed down,
    lands on different shelves (heights of layouts A and C differ)."""
    reset = jax.jit(jax.vmap(fit.reset_to))
    state = reset(jax.random.split(jax.random.PRNGKey(0), 2), jnp.array([0, 2]))
    assert not np.allclose(state.obs[0, 5:], state.obs[1, 5:])


def test_an_entry_training_never_varied_stays_small_when_a_layout_moves(fit, fit_programs):
    """Every train layout shares its anchor corner, so training never varies those
    observation entries: normalised with statistics of train observations, moving every
    layout 1 mm changes no input by more than 0.2 (the clip is 10)."""
    from train.ppo import OBS_STD_FLOOR, init_stats, normalize, update_stats

    reset, _, _ = fit_programs
    keys = jax.random.split(jax.random.PRNGKey(5), 64)
    states = reset(keys, cycling_configs(fit, 64))
    stats = update_stats(init_stats(fit.observation_size), states.obs)
    assert float(np.asarray(stats.var).min()) < OBS_STD_FLOOR**2  # an entry training never varied
    moved = tasks.make("blockfit", layout_motion="0.001,0,0")
    moved_obs = jax.jit(jax.vmap(moved.reset_to))(keys, cycling_configs(moved, 64)).obs
    change = np.abs(normalize(stats, moved_obs) - normalize(stats, states.obs))
    assert change.max() < 0.2, change.max()


def test_without_wall_observations_the_observation_drops_exactly_the_walls(fit, fit_programs):
    """`observe_walls=False` (`--set task.observe_walls=false`): the same states observed
    without the walls' corners and centres, the rest unchanged, in every configuration."""
    from train.config import ConfigError, typed_task_settings

    assert typed_task_settings("blockfit", {"observe_walls": "false"}) == {"observe_walls": False}
    with pytest.raises(ConfigError, match="observe_walls='maybe' is not a valid bool"):
        typed_task_settings("blockfit", {"observe_walls": "maybe"})
    blind = tasks.make("blockfit", observe_walls=False)
    reset, _, _ = fit_programs
    states = reset(jax.random.split(jax.random.PRNGKey(3), 8), cycling_configs(fit, 8))
    wall_entries = fit.observation_size - blind.observation_size
    assert wall_entries == np.asarray(fit.layouts.corners)[0].size + 2 * fit.num_walls
    for i in range(8):
        state = jax.tree.map(lambda x: x[i], states)
        data, config_id = state.pipeline_state, state.info["config"]
        obs = blind.observe(data, config_id, state.metrics, blind.end_effector(data))
        np.testing.assert_array_equal(obs, np.delete(state.obs, np.s_[5:5 + wall_entries]))


def test_a_window_holds_the_delta_composed_at_its_start():
    """compose_every = T: one policy step executes the delta composed from its first
    state for all T control steps (the original's window), landing where a step that
    composes at every control step lands when handed that delta throughout; with ours
    (compose_every = 1) the two differ."""
    held, ours = tasks.make("blockfit", compose_every=10), tasks.make("blockfit")
    state = ours.reset_to(jax.random.PRNGKey(6), 0)
    order = jnp.array([ours.controller_names.index("pos-error[4]"), 0, 0])
    first = ours.selection_delta(state.pipeline_state, 0, order, state.info["integrals"])
    frozen = jax.jit(lambda s: ours.advance(s, lambda data, slots: first))(state)
    windowed = jax.jit(held.step_selection)(state, order)
    composed = jax.jit(ours.step_selection)(state, order)
    motion = np.abs(frozen.pipeline_state.qpos - state.pipeline_state.qpos).max()
    assert motion > 1e-2
    np.testing.assert_allclose(windowed.pipeline_state.qpos, frozen.pipeline_state.qpos,
                               atol=1e-3 * motion)
    assert np.abs(composed.pipeline_state.qpos - frozen.pipeline_state.qpos).max() > 1e-2 * motion
    with pytest.raises(ValueError, match="compose_every must be a positive integer"):
        tasks.make("blockfit", compose_every=0)


def test_reset_draws_configurations_of_its_split_only():
    """Brax's `reset` (a random configuration of the env's split, then `reset_to`)."""
    env = tasks.make("blockfit", split="test-large")
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 16))
    drawn = set(np.asarray(states.info["config"]).tolist())
    assert drawn <= set(env.split_ids("test-large").tolist()) and len(drawn) > 1


def test_blockpush_runs_finite_with_appendix_rewards():
    env = tasks.make("blockpush")
    n = 8
    reset = jax.jit(jax.vmap(env.reset_to))
    select = jax.jit(jax.vmap(env.step_selection))
    state = reset(jax.random.split(jax.random.PRNGKey(2), n), cycling_configs(env, n))
    goal = np.asarray(env.layouts.goal)[np.asarray(state.info["config"])]
    prev = np.asarray(state.pipeline_state.qpos)
    rng = np.random.default_rng(2)
    for _ in range(5):
        state = select(state, jnp.asarray(rng.integers(0, env.num_controllers, (n, 3))))
        q = np.asarray(state.pipeline_state.qpos)
        d = lambda q: np.linalg.norm(q[:, 3:5] - goal[:, :2], axis=1)
        b = lambda q: np.linalg.norm(q[:, 0:2] - q[:, 3:5], axis=1)
        expected = 10 * (d(prev) - d(q)) + 10 * (b(prev) - b(q)) - 0.1 + 200 * (d(q) < 0.05)
        np.testing.assert_allclose(state.reward, expected, rtol=1e-4, atol=1e-4)
        assert np.all(np.isfinite(state.obs))
        prev = q
    assert env.num_controllers == 1 + 7 * env.num_walls + 1


def test_push_walls_stop_the_pushed_block_and_the_robot_under_the_largest_delta():
    """Block Push at its solver settings: the robot driven at D_x toward the vertical wall
    (position along its normal) presses the pushed block into the wall; neither body goes
    into the wall or into the other, and the robot stays pressed against the block (with
    1 solver iteration it is thrown off). Layout 1: vertical wall at x = 0, facing +x."""
    env = tasks.make("blockpush")
    state = jax.jit(jax.vmap(env.reset_to))(jax.random.split(jax.random.PRNGKey(0), 1),
                                            jnp.zeros(1, jnp.int32))
    data = state.pipeline_state
    poses = jnp.array([[0.55, 0.0, 0.0, 0.25, 0.0, 0.0]])  # robot, then pushed block
    state = state.replace(pipeline_state=data.replace(qpos=poses, qvel=jnp.zeros_like(data.qvel)))
    order = jnp.array([[env.controller_index("pos-normal", VERTICAL_WALL), 0, 0]])
    select = jax.jit(jax.vmap(env.step_selection))
    qpos = []
    for _ in range(8):
        state = select(state, order)
        qpos.append(np.asarray(state.pipeline_state.qpos[0]))
    robot_x, pushed_x = np.array(qpos)[:, 0], np.array(qpos)[:, 3]
    against_wall = WALL_HALF_THICKNESS + PUSHED_HALF_SIZE
    assert abs(pushed_x[-1] - against_wall) < 0.01  # pushed all the way, 15 cm, to the wall
    assert pushed_x.min() > against_wall - 0.02
    touching = PUSHED_HALF_SIZE + ROBOT_HALF_SIZE
    assert np.all(robot_x - pushed_x > touching - 0.02)
    assert abs(robot_x[-1] - pushed_x[-1] - touching) < 0.02  # still pressing, not thrown off


def test_bad_config_is_rejected_before_compiling():
    with pytest.raises(ValueError, match="substeps"):
        tasks.make("blockfit", substeps=0)
    with pytest.raises(ValueError, match="split"):
        tasks.make("blockfit", split="validation")
    with pytest.raises(ValueError, match="unknown task 'blockjump'; registered: blockfit"):
        tasks.make("blockjump")
    texts = {"solver_iterations": "8", "friction": "0.3"}  # experiments.probes.scripted's --set
    assert typed_overrides(BlockSettings, texts) == {"solver_iterations": 8, "friction": 0.3}
    with pytest.raises(ConfigError, match="unknown key 'iterations'"):
        typed_overrides(BlockSettings, {"iterations": "8"})
    with pytest.raises(ConfigError, match="solver_iterations='many' is not a valid int"):
        typed_overrides(BlockSettings, {"solver_iterations": "many"})


def test_impl_warp_needs_warp_lang():
    if physics.warp_installed():
        pytest.skip("warp-lang is installed here")
    with pytest.raises(ValueError, match="needs warp-lang"):
        tasks.make("blockfit", impl="warp")
    with pytest.raises(ValueError, match="impl must be one of"):
        tasks.make("blockfit", impl="cuda")


def test_warp_steps_the_same_walls_as_jax_and_reports_overflow(fit):
    """The optional Warp physics (pip install '.[warp]') on a rotated layout: the same
    start reaches the same poses under both implementations (Warp keeps static geoms'
    poses from the data, so each configuration's walls must be placed there), and a world
    with room for one contact overflows, which the metrics report."""
    pytest.importorskip("warp")
    rotated = int(np.flatnonzero(np.asarray(fit.layouts.rotation) != 0)[0])
    key = jax.random.PRNGKey(3)

    def into_goal_wall(env):
        state = env.reset_to(key, rotated)
        for _ in range(4):
            state = env.step_selection(state, env.scripted_policy(state))
        return state

    want = jax.jit(lambda: into_goal_wall(fit))()
    assert np.abs(np.asarray(want.pipeline_state.qfrc_constraint)).max() > 1.0  # in contact
    warp = tasks.make("blockfit", impl="warp")
    got = jax.jit(lambda: into_goal_wall(warp))()
    np.testing.assert_allclose(got.pipeline_state.qpos, want.pipeline_state.qpos, atol=2e-3)
    assert float(got.metrics["overflow"]) == 0.0
    cramped = tasks.make("blockfit", impl="warp", contacts_per_world=1)
    assert float(jax.jit(lambda: into_goal_wall(cramped))().metrics["overflow"]) == 1.0
    # Warp's contact buffer has no batch axis: restarting some envs keeps its shape.
    batch = tasks.make("blockfit", impl="warp", max_envs=2)
    reset = jax.jit(jax.vmap(batch.reset))
    old, fresh = reset(jax.random.split(key)), reset(jax.random.split(jax.random.PRNGKey(4)))
    mixed = where_done(batch, jnp.array([True, False]), fresh, old)
    np.testing.assert_array_equal(mixed.pipeline_state.qpos[0], fresh.pipeline_state.qpos[0])
    np.testing.assert_array_equal(mixed.pipeline_state.qpos[1], old.pipeline_state.qpos[1])
    assert jax.tree.map(jnp.shape, mixed) == jax.tree.map(jnp.shape, old)
