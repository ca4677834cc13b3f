"""MuJoCo's own (C) physics in place of MJX's, inside the task's compiled program.

`--set task.simulator=native` makes every control step's `substeps` physics steps run in
MuJoCo's C library through `jax.pure_callback`: the controllers, the impedance torques,
the policy, rewards and observations stay the task's JAX code, so only the simulator
differs. The C model is the configuration's own (`mj_model_for`) with MuJoCo's default
solver settings (`DEFAULT_SOLVER`), not the few iterations the MJX scenes are tuned to,
and the fields a task's `control_model` switches per control step (`control_model_fields`:
the Hex-Screw lock's friction) are copied into it before each step. A result that depends
on MJX's solver or collision details shows up as a difference from the MJX run.

The callback receives the MJX data's integration state (`STATE_FIELDS`) and gives back
every field of `mjx.Data` that MuJoCo's `MjData` holds at the same size (positions,
frames, Jacobian inputs, constraint forces ...), in MJX's dtypes. Under `vmap` it gets the
whole batch and steps each env in turn on the host (CPU only, whatever the device).
"""

from __future__ import annotations

import copy
import dataclasses

import jax
import mujoco
import numpy as np

SIMULATORS = ("mjx", "native")
# What MuJoCo's step reads of the data (the integration state), copied in each step.
STATE_FIELDS = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plugin_state",
                "ctrl", "qfrc_applied", "xfrc_applied", "eq_active", "mocap_pos",
                "mocap_quat", "userdata")
# MuJoCo's defaults for its constraint solver (mjOption), which the native model takes.
_DEFAULT_OPTION = mujoco.MjModel.from_xml_string("<mujoco/>").opt
DEFAULT_SOLVER = {name: getattr(_DEFAULT_OPTION, name)
                  for name in ("solver", "iterations", "ls_iterations", "tolerance",
                               "ls_tolerance", "noslip_iterations")}


def check_simulator(simulator: str) -> None:
    if simulator not in SIMULATORS:
        raise ValueError(f"simulator must be one of {SIMULATORS}, got {simulator!r}")


def native_model(mj_model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of `mj_model` with MuJoCo's default solver settings (`DEFAULT_SOLVER`)."""
    model = copy.deepcopy(mj_model)
    for name, value in DEFAULT_SOLVER.items():
        setattr(model.opt, name, value)
    return model


class NativePhysics:
    """The C models and data of one task, made once per configuration, and the step that
    `ControlledTask.advance` calls instead of MJX's (`step`)."""

    def __init__(self, env):
        self.env = env
        self._models: dict[int, mujoco.MjModel] = {}
        self._data: dict[int, mujoco.MjData] = {}

    def c_model_and_data(self, config_id: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        if config_id not in self._models:
            with jax.ensure_compile_time_eval():  # also made while a program is traced
                self._models[config_id] = native_model(self.env.mj_model_for(config_id))
            self._data[config_id] = mujoco.MjData(self._models[config_id])
        return self._models[config_id], self._data[config_id]

    def returned_fields(self, data) -> dict[str, jax.ShapeDtypeStruct]:
        """The fields of MJX `data` (one env's) that MuJoCo's data holds at the same size:
        what the callback gives back, at MJX's shapes and dtypes."""
        _, native = self.c_model_and_data(0)
        fields = {}
        for field in dataclasses.fields(data):
            value = getattr(data, field.name)
            if field.name.startswith("_") or not hasattr(native, field.name):
                continue
            if np.size(getattr(native, field.name)) == int(np.prod(value.shape)):
                fields[field.name] = jax.ShapeDtypeStruct(value.shape, value.dtype)
        return fields

    def step(self, model, data, config_id: jax.Array):
        """`data` after `substeps` of MuJoCo's physics of configuration `config_id`, its
        model carrying `model`'s `control_model_fields` (MJX model `model` is the control
        step's)."""
        returned = self.returned_fields(data)
        state = {name: getattr(data, name) for name in STATE_FIELDS if name in returned}
        switched = {name: getattr(model, name) for name in self.env.control_model_fields}
        substeps = self.env.settings.substeps

        def host(config_id, switched, state):
            batch = np.shape(config_id)
            out = {name: np.empty(batch + s.shape, s.dtype) for name, s in returned.items()}
            for index in np.ndindex(batch):
                mj_model, mj_data = self.c_model_and_data(int(config_id[index]))
                for name, value in switched.items():
                    getattr(mj_model, name)[:] = np.reshape(value[index],
                                                            getattr(mj_model, name).shape)
                for name, value in state.items():
                    _set(mj_data, name, value[index])
                mujoco.mj_step(mj_model, mj_data, nstep=substeps)
                for name, spec in returned.items():
                    out[name][index] = np.reshape(getattr(mj_data, name), spec.shape)
            return out

        fresh = jax.pure_callback(host, returned, config_id, switched, state,
                                  vmap_method="broadcast_all")
        return data.replace(**fresh)


def _set(mj_data: mujoco.MjData, name: str, value: np.ndarray) -> None:
    """Write `value` into `mj_data`'s field `name` (a scalar field, like time, by value)."""
    target = getattr(mj_data, name)
    if isinstance(target, np.ndarray):
        target[:] = np.reshape(value, target.shape)
    else:
        setattr(mj_data, name, float(value))
