"""What each Franka task changes per env, per configuration or per control step, is a
model field that MJX's Warp implementation batches over worlds, or one it never reads
(checked on the CPU, from MJX's own tables of the fields it hands to Warp and of those it
batches; the GPU run of the scripted policies under impl=warp is the device queue's)."""

import numpy as np
import pytest
from mujoco.mjx.warp import types as warp_types

import tasks
from tasks import physics


def fields_changed_per_env(env) -> set[str]:
    """The model fields that differ between the task's configurations, and those that its
    `control_model` replaces at a control step."""
    model = env.model_for(0)
    stepped = env.control_model(model, env._initial_data, 0)
    per_step = {name for name in vars(model) if getattr(stepped, name) is not getattr(model, name)}
    return {key.removeprefix(physics.IMPL_FIELD) for key in env._config_fields} | per_step


@pytest.mark.parametrize("task, expected", [
    ("hexscrew", {"geom_size", "dof_frictionloss"}),
    ("door", {"body_pos"}),
])
def test_franka_per_env_model_fields_are_batched_by_warp(task, expected):
    changed = fields_changed_per_env(tasks.make(task))
    assert expected <= changed, sorted(changed)
    read, batched = warp_types._NDIM["Model"], warp_types._BATCH_DIM["Model"]
    unbatched = [name for name in sorted(changed) if read.get(name) is not None
                 and not batched.get(name)]
    assert not unbatched, f"Warp reads these per-env fields unbatched: {unbatched}"


@pytest.mark.skipif(not physics.warp_installed(), reason="needs warp-lang")
def test_each_configuration_under_warp_holds_its_own_model_fields():
    """Under impl=warp, configuration i's MJX model holds MuJoCo model i's value of every
    field that differs between Hex-Screw's configurations, those MuJoCo Warp keeps among
    its own arrays (the key's dof lengths) included."""
    env = tasks.make("hexscrew", impl="warp", max_envs=2)
    assert any(key.startswith(physics.IMPL_FIELD) for key in env._config_fields)
    for config_id, mj_model in enumerate(env._mj_models):
        model = env.model_for(config_id)
        for key in env._config_fields:
            name = key.removeprefix(physics.IMPL_FIELD)
            held = model if key == name else model._impl
            np.testing.assert_allclose(np.ravel(getattr(held, name)),
                                       np.ravel(getattr(mj_model, name)), rtol=1e-6,
                                       err_msg=key)
