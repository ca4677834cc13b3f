"""MuJoCo's own physics in place of MJX's (`tasks.native`, `task.simulator=native`): it
steps the same scene as MJX does, the C model carries what a control step switches, the
scripted policy still solves, and bad settings fail before anything compiles."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tasks
from experiments.probes import scripted
from experiments.studies import transfer
from tasks import native

FIT_ORDER = jnp.array([6, 0, 0])  # pos-error[0] alone: from start key 3, a free motion


@pytest.mark.smoke
@pytest.mark.parametrize("settings, message", [
    ({"simulator": "bullet"}, "simulator must be one of"),
    ({"simulator": "native", "shift": "friction=2"}, "runs the task unshifted"),
    ({"simulator": "native", "per_env_shift": True}, "runs the task unshifted"),
])
def test_bad_simulator_settings_fail_before_compiling(settings, message):
    with pytest.raises(ValueError, match=message):
        tasks.make("blockfit", **settings)


@pytest.mark.smoke
def test_native_model_takes_mujocos_default_solver_and_leaves_the_task_model_alone():
    env = tasks.make("door")
    scene = env.mj_model_for(0)
    model = native.native_model(scene)
    assert model.opt.iterations == 100 and model.opt.ls_iterations == 50
    assert scene.opt.iterations == env.settings.solver_iterations  # not changed in place
    np.testing.assert_array_equal(model.body_mass, scene.body_mass)


def test_native_and_mjx_agree_where_the_solver_has_nothing_to_do():
    """Block Fit's first policy step from a start clear of the walls, as a controller
    selection and as an EE-Space action, touching nothing: both simulators integrate the
    same free motion (float32 against float64, 20 physics steps of a block moving 0.3 m),
    so the block ends within 2e-4 m and rad of each other."""
    key = jax.random.PRNGKey(3)
    ends = {}
    for simulator in native.SIMULATORS:
        env = tasks.make("blockfit", simulator=simulator)
        state = env.reset_to(key, 0)
        selected = jax.jit(env.step_selection)(state, FIT_ORDER)
        moved = jax.jit(env.step)(state, jnp.array([0.2, -0.1, 0.1]))
        for end in (selected, moved):
            assert float(jnp.abs(end.pipeline_state.qfrc_constraint).max()) == 0.0
            assert float(jnp.abs(end.pipeline_state.qpos - state.pipeline_state.qpos).max()) > 0.1
        ends[simulator] = [np.asarray(s.pipeline_state.qpos[:3]) for s in (selected, moved)]
    for mjx_end, native_end in zip(ends["mjx"], ends["native"]):
        np.testing.assert_allclose(native_end, mjx_end, atol=2e-4)


def test_scripted_policy_solves_every_block_fit_configuration_under_native_mujoco():
    rates = scripted.success_per_config(tasks.make("blockfit", simulator="native"), starts=1)
    assert min(rates.values()) == 1.0, rates


@pytest.mark.parametrize("task", ["blockfit", "door", "hexscrew"])
def test_control_model_fields_name_every_field_control_model_switches(task):
    """What `control_model` replaces in the MJX model (a field it returns that is not the
    model's own array) is what the native physics copies into the C model each step."""
    env = tasks.make(task)
    model = env.model_for(0)
    data = env.reset_to(jax.random.PRNGKey(0), 0).pipeline_state
    switched = env.control_model(model, data, 0)
    changed = {f.name for f in dataclasses.fields(model)
               if getattr(switched, f.name) is not getattr(model, f.name)}
    assert changed == set(env.control_model_fields)


def test_the_c_model_carries_the_control_steps_switched_fields():
    """Hex-Screw's lock: the friction loss `control_model` sets is the C model's when it
    steps, whatever the scene was compiled with."""
    env = tasks.make("hexscrew", simulator="native")
    state = env.reset_to(jax.random.PRNGKey(0), 0)
    model = env.model_for(0)
    for friction in (0.0, 7.5):
        switched = model.replace(dof_frictionloss=jnp.full_like(model.dof_frictionloss, friction))
        data = env.native_physics.step(switched, state.pipeline_state, jnp.int32(0))
        c_model, _ = env.native_physics.c_model_and_data(0)
        np.testing.assert_array_equal(c_model.dof_frictionloss, friction)
        assert float(data.time) > float(state.pipeline_state.time)


def test_transfer_runs_its_native_row_in_a_program_of_its_own():
    """`make transfer`'s "native MuJoCo" row: the task with `simulator=native`, its settings
    recorded beside its success over the test configurations."""
    saved = {"shifts": {}}
    transfer.evaluate("blockfit", {}, ["native MuJoCo"], transfer.usable_shifts("blockfit", {}),
                      "scripted", 8, saved, lambda s: None, log=lambda line: None)
    row = saved["shifts"]["native MuJoCo"]
    assert row["settings"] == {"simulator": "native"} and row["shift"] == ""
    assert row["episodes"] == 8 and set(row["per_split"]) == {"test-small", "test-large"}
    assert row["success"] >= 0.75, row
