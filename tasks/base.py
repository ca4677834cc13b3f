"""The task contract: what the learner, the bench, the sweeps and the pictures may ask of a
task (paper section 3 and section 4), and the control loop every robot task shares.

`Task` is Brax's `Env` plus what the paper's experiments need: configurations grouped
into the train / test-small / test-large splits, resets into a chosen configuration, a
controller bank and a way to run a controller selection. `ControlledTask` adds the one
control loop of section 3.1-3.2 (controller bank from the state -> `objctrl.compose` ->
task-space impedance -> physics substeps, T times per policy step); a robot task supplies
its scene, bank, end-effector state, torques and its reward, observation and success.

`adapt(env)` lets any Brax `Env` train: the extras it lacks get defaults (train split
only, one configuration, no controllers, no success metric, a time limit of
`DEFAULT_EPISODE_LENGTH` steps applied by a wrapper).
"""

from __future__ import annotations

import abc
import functools
from typing import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State, Wrapper

from objctrl import controllers as ctrl
from objctrl.compose import compose

SPLITS = ("train", "test-small", "test-large")
DEFAULT_EPISODE_LENGTH = 1000  # policy steps, for an env that gives none (Brax's default)


def evaluation_ids(env) -> np.ndarray:
    """Configuration ids of every split, in SPLITS order (a split may have none)."""
    return np.concatenate([np.asarray(env.split_ids(split), np.int64) for split in SPLITS])


def check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")


class Task(Env, abc.ABC):
    """Brax's `Env` with the paper's configurations and controllers.

    Besides `reset`, `step` (the EE-Space action), `observation_size` and `action_size`,
    a task gives:
      - `config_names`: one name per configuration; `split_ids(split)` the ids (indices
        into `config_names`) of a split of SPLITS; `reset_to(rng, config_id)`;
      - `episode_length` in policy steps; a state's `done` is 1 at success, failure or
        the time limit, and `info["truncation"]` is 1 where only the time limit ended it;
      - `controller_names`, `step_selection(state, order)` running the controllers
        `order` (N_c bank indices, highest priority first) for one policy step, and
        `controller_features(state)`, the (N, 13) rows of appendix C.3;
      - `metrics["success"]` and `metrics["overflow"]` (1.0 where the physics ran out of
        contact room, `tasks.physics`) in every state.
    """

    config_names: tuple[str, ...]
    controller_names: tuple[str, ...]
    episode_length: int
    has_success: bool = True  # whether metrics["success"] means anything
    native_comparison: bool = False  # experiments.scripted --native can run it on MuJoCo's C

    @property
    def num_controllers(self) -> int:
        return len(self.controller_names)

    @abc.abstractmethod
    def split_ids(self, split: str) -> np.ndarray:
        """Configuration ids of `split`."""

    @abc.abstractmethod
    def reset_to(self, rng: jax.Array, config_id: jax.Array) -> State:
        """A fresh episode in configuration `config_id`."""

    @abc.abstractmethod
    def step_selection(self, state: State, order: jax.Array) -> State:
        """One policy step of the controllers `order`."""

    @abc.abstractmethod
    def controller_features(self, state: State) -> jax.Array:
        """Appendix C.3 features of every controller of the bank, (N, 13)."""

    # Hooks the experiments call (scripted runs, rollout pictures): a task without one
    # refuses in one line.
    def scripted_policy(self, state: State) -> jax.Array:
        """A hand-written selection for `state`, proof the task is solvable with its
        controllers."""
        raise NotImplementedError(f"{type(self).__name__} has no scripted policy")

    def mj_model_for(self, config_id: int) -> mujoco.MjModel:
        """MuJoCo's own model of configuration `config_id` (rendering, native physics)."""
        raise NotImplementedError(f"{type(self).__name__} has no MuJoCo model to render")

    def render_camera(self, config_id: int) -> tuple:
        """(lookat, distance, elevation, azimuth) of MuJoCo's camera for `config_id`."""
        raise NotImplementedError(f"{type(self).__name__} has no camera to render with")


class ControlledTask(Task):
    """A task whose robot follows composed controllers through impedance control.

    The task supplies `config_ids` (its split's configurations, which `reset` draws
    from), `controller_bank(data, config_id, ee)`, `end_effector(data)`,
    `robot_torques(data, delta6)`, `apply_torques(data, tau)`, `model_for(config_id)`,
    `finish(state, data, slots)` (reward, metrics, done, observation after a policy step)
    and a config with `control_steps` (T), `substeps`, `cap_stage` and `episode_length`.
    """

    @abc.abstractmethod
    def controller_bank(self, data, config_id, ee: ctrl.EndEffectorState) -> ctrl.ControllerBank:
        """The task's controllers (appendix A.1) in `data`, `controller_names` order."""

    @abc.abstractmethod
    def end_effector(self, data) -> ctrl.EndEffectorState:
        """x_c, R_c, f_c (and the axes it can turn about) of the robot in `data`."""

    @abc.abstractmethod
    def robot_torques(self, data, delta6: jax.Array) -> jax.Array:
        """Task-space impedance torques toward the 6D delta target (section 3.1)."""

    @abc.abstractmethod
    def apply_torques(self, data, tau: jax.Array):
        """`data` with the robot's joint torques set to `tau`."""

    @abc.abstractmethod
    def model_for(self, config_id: jax.Array):
        """The MJX model of configuration `config_id`."""

    @abc.abstractmethod
    def finish(self, state: State, data, slots) -> State:
        """The state after a policy step that ended in `data`: reward, metrics, done, obs."""

    @functools.cached_property
    def observation_size(self) -> int:
        return int(jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs.shape[-1])

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def episode_length(self) -> int:
        return self.config.episode_length

    def reset(self, rng: jax.Array) -> State:
        """A random configuration of the config's split (`config_ids`) and a random start
        in it (`reset_to`)."""
        config_key, rng = jax.random.split(rng)
        ids = jnp.asarray(self.config_ids)
        return self.reset_to(rng, ids[jax.random.randint(config_key, (), 0, len(ids))])

    @property
    def physics_steps_per_step(self) -> int:
        """Physics steps per policy step: T control steps of `substeps` each."""
        return self.config.control_steps * self.config.substeps

    def step_selection(self, state: State, order: jax.Array) -> State:
        """Run the controller selection `order` (N_c indices, highest priority first)."""
        config_id = state.info["config"]
        return self.advance(state, lambda data, slots: self.selection_delta(
            data, config_id, order, slots))

    def selection_delta(self, data, config_id: jax.Array, order: jax.Array, slots):
        """(composed delta pose, next slots) of selection `order` in `data` (eqs. 1-7)."""
        ee = self.end_effector(data)
        bank = self.controller_bank(data, config_id, ee)
        delta6, slots, _ = compose(bank, order, ee, slots, cap_stage=self.config.cap_stage)
        return delta6, slots

    def control_model(self, model, data, config_id: jax.Array):
        """The model of the next control step from `data`: `model` itself, unless a task's
        mechanics switch with its state (the Hex-Screw lock)."""
        return model

    def advance(self, state: State, delta_fn: Callable) -> State:
        """T control steps of `delta_fn(data, slots) -> (delta6, slots)`, each holding its
        impedance torques for `substeps` physics steps of that step's `control_model`,
        then `finish`."""
        from mujoco import mjx

        config_id = state.info["config"]
        model = self.model_for(config_id)

        def control_step(loop, _):
            data, slots = loop
            delta6, slots = delta_fn(data, slots)
            data = self.apply_torques(data, self.robot_torques(data, delta6))
            step_model = self.control_model(model, data, config_id)
            data = jax.lax.fori_loop(0, self.config.substeps,
                                     lambda _, d: mjx.step(step_model, d), data)
            return (data, slots), None

        start = (state.pipeline_state, state.info["integrals"])
        (data, slots), _ = jax.lax.scan(control_step, start, None,
                                        length=self.config.control_steps)
        return self.finish(state, data, slots)


class Adapted(Wrapper):
    """A foreign Brax `Env` with the contract's defaults: one configuration in the train
    split, `reset_to` = `reset`, no controllers, zero success and overflow metrics, and a
    time limit of `episode_length` steps (truncation)."""

    config_names = ("default",)
    controller_names = ()
    has_success = False

    def __init__(self, env: Env, episode_length: int = DEFAULT_EPISODE_LENGTH):
        super().__init__(env)
        self.episode_length = int(getattr(env, "episode_length", episode_length))

    @property
    def num_controllers(self) -> int:
        return 0

    def split_ids(self, split: str) -> np.ndarray:
        check_split(split)
        return np.arange(1 if split == "train" else 0)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        metrics = {"success": jnp.float32(0.0), "overflow": jnp.float32(0.0), **state.metrics}
        info = {**state.info, "steps": jnp.int32(0), "truncation": jnp.float32(0.0)}
        return state.replace(metrics=metrics, info=info)

    def reset_to(self, rng: jax.Array, config_id: jax.Array) -> State:
        return self.reset(rng)

    def step(self, state: State, action: jax.Array) -> State:
        inner = state.replace(metrics={k: v for k, v in state.metrics.items()
                                       if k in self._inner_metrics})
        next_state = self.env.step(inner, action)
        steps = state.info["steps"] + 1
        truncated = (steps >= self.episode_length) & (next_state.done == 0)
        done = jnp.maximum(next_state.done, truncated.astype(jnp.float32))
        metrics = {"success": jnp.float32(0.0), "overflow": jnp.float32(0.0),
                   **next_state.metrics}
        info = {**next_state.info, "steps": steps, "truncation": truncated.astype(jnp.float32)}
        return next_state.replace(done=done, metrics=metrics, info=info)

    @functools.cached_property
    def _inner_metrics(self) -> frozenset:
        """The metrics the wrapped env's own states carry (traced once)."""
        return frozenset(jax.eval_shape(self.env.reset, jax.random.PRNGKey(0)).metrics)

    def step_selection(self, state: State, order: jax.Array) -> State:
        raise ValueError("this env has no controllers: train it with method ee-space")

    def controller_features(self, state: State) -> jax.Array:
        raise ValueError("this env has no controllers: train it with method ee-space")


def has_hook(env, name: str) -> bool:
    """Whether `env` gives the experiments' hook `name` (a `Task` method it overrides)."""
    own = getattr(type(env), name, None)
    return own is not None and own is not getattr(Task, name, None)


CONTRACT = ("split_ids", "reset_to", "config_names", "episode_length", "step_selection",
            "controller_features", "controller_names")


def adapt(env):
    """`env` itself if it meets the contract (a `Task`), else `Adapted(env)`."""
    if isinstance(env, Task) or all(hasattr(env, name) for name in CONTRACT):
        return env
    return Adapted(env)
