"""The task contract: what the learner, the bench, the sweeps and the pictures may ask of a
task (paper section 3 and section 4), and the control loop every robot task shares.

`Task` is Brax's `Env` plus what the paper's experiments need: configurations grouped
into the train / test-small / test-large splits, resets into a chosen configuration, a
controller bank and a way to run a controller selection. `ControlledTask` adds the one
control loop of section 3.1-3.2 (controller bank from the state -> `objctrl.compose` ->
task-space impedance -> physics substeps, T times per policy step) and the episode around
it (`ControlSettings`: what every controlled task's settings hold); a robot task supplies
its scene, bank, end-effector state, torques, initial state, metrics, reward and
observation.

`adapt(env)` lets any Brax `Env` train: the extras it lacks get defaults (train split
only, one configuration, no controllers, no success metric, a time limit of
`DEFAULT_EPISODE_LENGTH` steps applied by a wrapper).
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from typing import Callable, ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State, Wrapper

from objctrl import controllers as ctrl
from objctrl.compose import CAP_STAGES, compose, init_integrals
from tasks import native, physics, shifts

SPLITS = ("train", "test-small", "test-large")
DEFAULT_EPISODE_LENGTH = 1000  # policy steps, for an env that gives none (Brax's default)


def evaluation_ids(env) -> np.ndarray:
    """Configuration ids of every split, in SPLITS order (a split may have none)."""
    return np.concatenate([np.asarray(env.split_ids(split), np.int64) for split in SPLITS])


def check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")


def end_policy_step(info: dict, episode_length: int, ended: jax.Array) -> tuple[jax.Array, dict]:
    """(done, info) after a policy step: `info["steps"]` advanced, done where the episode
    `ended` (1.0 at success or failure) or the step count reached `episode_length`, and
    `info["truncation"]` 1.0 where only the time limit ended it."""
    steps = info["steps"] + 1
    truncated = (steps >= episode_length).astype(jnp.float32)
    return (jnp.maximum(ended, truncated),
            {**info, "steps": steps, "truncation": truncated * (1.0 - ended)})


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """What every controlled task's settings hold: its split, the physics step, the control
    loop (T control steps of `substeps` physics steps per policy step, Table 4), the
    episode's length, the solver, the impedance's stiffness (K_S, Table 4) and the
    controllers' gains and caps (Table 3). The defaults are the paper's Franka values
    (`tasks.franka.panda.PandaSettings` cites them); a family's settings subclass this,
    redeclaring a field to change its default, and name in `positive_fields` their own
    fields that must be positive.
    """

    positive_fields: ClassVar[tuple[str, ...]] = ()

    split: str = "train"
    timestep: float = 0.005  # s
    substeps: int = 2  # physics steps per control step
    control_steps: int = 10  # T (Table 4)
    # Control steps a composed delta is held before it is composed again from the state
    # (the original experiments' interpolation window); 1: composed at every control step.
    compose_every: int = 1
    episode_length: int = 100  # policy steps
    solver_iterations: int = 4
    solver_ls_iterations: int = 8
    stiffness: float = 1000.0  # K_S (Table 4), N/m
    rotation_stiffness: float = 50.0  # N m/rad
    position_cap: float = 0.03  # D_x (m)
    force_cap: float = 1e-4  # D_f
    rotation_cap_deg: float = 10.0  # D_R
    position_gain: float = 1.0  # K_x
    force_gain: float = 1.0  # K_f
    force_integral_gain: float = 1e-4  # K_I
    cap_stage: str = "error"  # where D_x and D_f apply (objctrl.compose)
    contacts_per_world: int = 64  # Warp's contact room per env (tasks.physics)
    # Shifts of the physics, sensing and timing (tasks.shifts): values fixed for every env
    # ("friction=2,latency=1"), ranges each env draws from at its reset
    # ("friction=0.5:2"), and whether each env carries its own values where neither is set
    # (the transfer evaluation's one program for many shifts). "" / False: the unshifted task.
    shift: str = ""
    randomize: str = ""
    per_env_shift: bool = False
    # Which simulator steps the physics: MJX, or MuJoCo's C library with its default
    # solver settings (tasks.native), the policy and controllers staying in JAX.
    simulator: str = "mjx"

    @property
    def carries_shift(self) -> bool:
        """Whether each env's state carries its shift values (`info["shift"]`)."""
        return bool(self.shift or self.randomize or self.per_env_shift)

    def __post_init__(self):
        check_split(self.split)
        latency = shifts.ranges_of(self.shift, self.randomize)["latency"]
        if latency[1] >= self.control_steps:
            raise ValueError(f"latency must be fewer than control_steps ({self.control_steps}) "
                             f"control steps, got {latency[1]:g}")
        native.check_simulator(self.simulator)
        if self.simulator == "native" and self.carries_shift:
            raise ValueError("simulator=native runs the task unshifted: drop shift, "
                             "randomize and per_env_shift")
        if self.cap_stage not in CAP_STAGES:
            raise ValueError(f"cap_stage must be one of {CAP_STAGES}, got {self.cap_stage!r}")
        for name in ("timestep", "stiffness", "rotation_stiffness", "position_cap", "force_cap",
                     "rotation_cap_deg", *self.positive_fields):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("substeps", "control_steps", "compose_every", "episode_length",
                     "solver_iterations", "solver_ls_iterations", "contacts_per_world"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)}")


def load_scene(path, settings: ControlSettings) -> mujoco.MjSpec:
    """The MJCF scene at `path` as a `mujoco.MjSpec`, with `settings`' physics timestep and
    solver iterations."""
    spec = mujoco.MjSpec.from_file(str(path))
    spec.option.timestep = settings.timestep
    spec.option.iterations = settings.solver_iterations
    spec.option.ls_iterations = settings.solver_ls_iterations
    return spec


def episode_ended(metrics: dict) -> jax.Array:
    """1.0 where `metrics` say the episode is over before its time limit: at success or, for
    a task whose episodes can fail, at failure."""
    return jnp.maximum(metrics["success"], metrics.get("failure", jnp.float32(0.0)))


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

    def plot_path(self, axes, qpos: np.ndarray, config_id: int) -> None:
        """The task's own picture of an episode's qpos (T+1, nq) on matplotlib `axes`."""
        raise NotImplementedError(f"{type(self).__name__} has no picture of a path")

    def plot_configuration(self, axes, config_id: int) -> None:
        """The task's own picture of configuration `config_id` on matplotlib `axes`."""
        raise NotImplementedError(f"{type(self).__name__} has no picture of its configurations")


class ControlledTask(Task):
    """A task whose robot follows composed controllers through impedance control, and the
    episode around it: `reset_to` and the end of every policy step (step count, time
    limit, done, `info`, metrics, reward, observation) are this class's.

    The task supplies `settings` (a `ControlSettings`), `impl` (its MJX implementation),
    `config_ids` (its split's configurations, which `reset` draws from), the robot
    (`end_effector(data)`, `robot_torques(data, delta6)`, `apply_torques(data, tau)`), the
    scene (`model_for(config_id)`), `controller_bank(data, config_id, ee)` and the episode's
    parts: `initial_data(rng, config_id)`, `metrics(data, config_id, ee)` (with "success"
    and, where an episode can fail, "failure"), `reward(previous, metrics)` and
    `observe(data, config_id, metrics, ee)`; a training episode starts from
    `training_initial_data`, `initial_data` unless the task gives a curriculum. The
    end-effector state `ee` is computed once per state and handed to each. For the shifts
    of `tasks.shifts`, a task gives `observation_layout` (where its observation's
    positions, angles and forces are) and, where its robot has no actuators,
    `robot_dofs`. For MuJoCo's own physics (`tasks.native`), `mj_model_for(config_id)` and,
    where `control_model` switches model fields, their names in `control_model_fields`.
    """

    control_model_fields: ClassVar[tuple[str, ...]] = ()  # what `control_model` may change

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
    def initial_data(self, rng: jax.Array, config_id: jax.Array) -> tuple:
        """(physics data, the task's own `info` entries) of a fresh episode in
        configuration `config_id`."""

    @abc.abstractmethod
    def metrics(self, data, config_id: jax.Array, ee: ctrl.EndEffectorState) -> dict:
        """The task's metrics in `data`: its reward's progress terms, "success" and, where
        an episode can fail, "failure" (1.0 ends the episode)."""

    @abc.abstractmethod
    def reward(self, previous: dict, metrics: dict) -> jax.Array:
        """The reward of a policy step from the metrics before it to those after it."""

    @abc.abstractmethod
    def observe(self, data, config_id: jax.Array, metrics: dict,
                ee: ctrl.EndEffectorState) -> jax.Array:
        """The policy's observation of `data`."""

    @property
    def force_scale(self) -> float:
        """The force (N) in whose units the controller features give force targets and
        errors: the task's force target f_d, so they sit beside unit axes."""
        return self.settings.force_target

    def controller_features(self, state: State) -> jax.Array:
        """Appendix C.3 features of every controller of the bank, (N, 13), forces in units
        of `force_scale`."""
        data = state.pipeline_state
        ee = self.end_effector(data)
        return ctrl.features(self.controller_bank(data, state.info["config"], ee), ee,
                             self.force_scale)

    def episode_metrics(self, data, config_id: jax.Array, ee: ctrl.EndEffectorState) -> dict:
        """The task's `metrics` and "overflow" (1.0 where the physics ran out of contact
        room, `tasks.physics`)."""
        return {**self.metrics(data, config_id, ee),
                "overflow": physics.overflowed(data, self.impl)}

    def training_initial_data(self, rng: jax.Array, config_id: jax.Array) -> tuple:
        """`initial_data` for a training episode (`reset`): where a task gives a curriculum
        of easier starts, they come here, and evaluation (`reset_to`) never sees them."""
        return self.initial_data(rng, config_id)

    def reset_to(self, rng: jax.Array, config_id: jax.Array) -> State:
        """A fresh episode of configuration `config_id` from `initial_data`; where the
        settings carry shifts, with values drawn from their ranges (`tasks.shifts`)."""
        return self._fresh_episode(rng, config_id, self.initial_data)

    def _fresh_episode(self, rng: jax.Array, config_id: jax.Array, start: Callable) -> State:
        """`reset_to` from `start` (`initial_data` or `training_initial_data`)."""
        if not self.settings.carries_shift:
            return self.reset_shifted(rng, config_id, None, start)
        key = jax.random.fold_in(rng, shifts.KEY_STREAM)
        return self.reset_shifted(rng, config_id, shifts.draw(key, self.shift_ranges), start)

    def reset_shifted(self, rng: jax.Array, config_id: jax.Array, shift: dict | None,
                      start: Callable | None = None) -> State:
        """`reset_to` with the env's shift values `shift` (None: a task whose settings
        carry none), from `start` (default `initial_data`); its starts are `reset_to`'s for
        the same `rng`."""
        data, task_info = (start or self.initial_data)(rng, config_id)
        ee = self.end_effector(data)
        metrics = self.episode_metrics(data, config_id, ee)
        info = {"config": jnp.asarray(config_id, jnp.int32), "steps": jnp.int32(0),
                "integrals": init_integrals(), "truncation": jnp.float32(0.0), **task_info}
        if shift is not None:
            sense_key = jax.random.fold_in(rng, shifts.KEY_STREAM + 1)
            info = {**info, "shift": shift, "sense_key": sense_key,
                    "command": jnp.zeros(6, jnp.float32)}
        info, obs = self.observation(data, config_id, metrics, ee, info)
        return State(pipeline_state=data, obs=obs, reward=jnp.float32(0.0),
                     done=jnp.float32(0.0), metrics=metrics, info=info)

    def observation(self, data, config_id, metrics: dict, ee: ctrl.EndEffectorState,
                    info: dict) -> tuple[dict, jax.Array]:
        """(info, the policy's observation): `observe`, read through the sensing shifts
        of `info["shift"]` where the env carries one, its noise key advanced in info."""
        obs = self.observe(data, config_id, metrics, ee)
        if "shift" not in info:
            return info, obs
        key, noise_key = jax.random.split(info["sense_key"])
        obs = shifts.sensed_observation(obs, noise_key, info["shift"],
                                        self.observation_layout(), self.observed_force_per_newton)
        return {**info, "sense_key": key}, obs

    @functools.cached_property
    def scene_model(self) -> mujoco.MjModel:
        """MuJoCo's model of the first configuration (made eagerly, also while a program
        is traced): what the shifts read of the scene."""
        with jax.ensure_compile_time_eval():
            return self.mj_model_for(0)

    @functools.cached_property
    def shift_targets(self) -> shifts.ShiftTargets:
        """The robot's bodies and dofs in the task's model, which the physics shifts scale."""
        return shifts.targets(self.scene_model, self.robot_dofs)

    @functools.cached_property
    def shift_ranges(self) -> dict[str, tuple[float, float]]:
        """Every shift's (low, high) in the settings; a ValueError naming one the task's
        model has nothing to change for, or a sensing one where it has no observation
        layout."""
        ranges = shifts.ranges_of(self.settings.shift, self.settings.randomize)
        name = type(self).__name__
        shifts.check_applicable(ranges, shifts.applicable(self.scene_model, self.shift_targets),
                                name)
        if any(ranges[s] != (0.0, 0.0) for s in shifts.SENSING):
            unshifted = jax.eval_shape(lambda key: self.reset_shifted(key, 0, None).obs,
                                       jax.random.PRNGKey(0))
            shifts.check_layout(self.observation_layout(), unshifted.shape[-1], name)
        return ranges

    @property
    def robot_dofs(self) -> np.ndarray:
        """The dofs the robot's actuators drive (indices; a task that drives its robot
        otherwise says which)."""
        m = self.scene_model
        return np.asarray(m.jnt_dofadr[m.actuator_trnid[:, 0]])

    def observation_layout(self) -> tuple[tuple[str, int], ...]:
        """The observation as (kind, count) segments in order, kinds of
        `shifts.OBSERVATION_KINDS`: where the sensing shifts add their noise and bias."""
        raise NotImplementedError(f"{type(self).__name__} has no observation layout: "
                                  f"no sensing shift can read its observation")

    @property
    def observed_force_per_newton(self) -> float:
        """Observation units per N of the force the end-effector exerts (f_c)."""
        return 1.0 / self.force_scale

    def finish(self, state: State, data, slots) -> State:
        """The state after a policy step that ended in `data` with force-integral `slots`:
        metrics, reward, done (success, failure or the time limit), info, observation."""
        config_id = state.info["config"]
        ee = self.end_effector(data)
        metrics = self.episode_metrics(data, config_id, ee)
        done, info = end_policy_step({**state.info, "integrals": slots},
                                     self.settings.episode_length, episode_ended(metrics))
        info, obs = self.observation(data, config_id, metrics, ee, info)
        return state.replace(pipeline_state=data, obs=obs,
                             reward=self.reward(state.metrics, metrics), done=done,
                             metrics=metrics, info=info)

    @functools.cached_property
    def observation_size(self) -> int:
        return int(jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs.shape[-1])

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def episode_length(self) -> int:
        return self.settings.episode_length

    def reset(self, rng: jax.Array) -> State:
        """A training episode: a random configuration of the settings' split (`config_ids`)
        and a random start in it (`reset_to`'s, from `training_initial_data`)."""
        config_key, rng = jax.random.split(rng)
        ids = jnp.asarray(self.config_ids)
        return self._fresh_episode(rng, ids[jax.random.randint(config_key, (), 0, len(ids))],
                                   self.training_initial_data)

    @property
    def physics_steps_per_step(self) -> int:
        """Physics steps per policy step: T control steps of `substeps` each."""
        return self.settings.control_steps * self.settings.substeps

    def step_selection(self, state: State, order: jax.Array) -> State:
        """Run the controller selection `order` (N_c indices, highest priority first)."""
        config_id, shift = state.info["config"], state.info.get("shift")
        return self.advance(state, lambda data, slots: self.selection_delta(
            data, config_id, order, slots, shift))

    def selection_delta(self, data, config_id: jax.Array, order: jax.Array, slots,
                        shift: dict | None = None):
        """(composed delta pose, next slots) of selection `order` in `data` (eqs. 1-7),
        the controllers reading f_c through the force-sensor bias of `shift` if given."""
        ee = self.end_effector(data)
        if shift is not None:
            ee = ee.replace(force=shifts.biased_force(ee.force, shift))
        bank = self.controller_bank(data, config_id, ee)
        delta6, slots, _ = compose(bank, order, ee, slots, cap_stage=self.settings.cap_stage)
        return delta6, slots

    def control_model(self, model, data, config_id: jax.Array):
        """The model of the next control step from `data`: `model` itself, unless a task's
        mechanics switch with its state (the Hex-Screw lock); the fields it changes are
        `control_model_fields`."""
        return model

    @functools.cached_property
    def native_physics(self) -> native.NativePhysics:
        """MuJoCo's C physics of this task's configurations (`settings.simulator`)."""
        return native.NativePhysics(self)

    def advance(self, state: State, delta_fn: Callable) -> State:
        """T control steps of `delta_fn(data, slots) -> (delta6, slots)`, each holding its
        impedance torques for `substeps` physics steps of that step's `control_model`,
        then `finish`. With `compose_every` > 1, `delta_fn` runs at the first control step
        of each window of that many and its delta holds for the rest (`lax.cond` on the
        step index, which no env batches). Where the env carries shifts, the model is
        shifted (`shifts.shifted_model`) and, for the first `latency` control steps, the
        previous policy step's last command (delta6) holds."""
        from mujoco import mjx

        config_id, shift = state.info["config"], state.info.get("shift")
        model = self.model_for(config_id)
        every = self.settings.compose_every

        def control_step(loop, k):  # loop: (data, slots, the held delta), and the last
            data, slots, held = loop[:3]  # policy step's command if shifted
            if every == 1:
                delta6, slots = delta_fn(data, slots)
            else:
                delta6, slots = jax.lax.cond(k % every == 0, delta_fn,
                                             lambda _, kept: (held, kept), data, slots)
            held = delta6
            if shift is not None:
                delta6 = jnp.where(k < shift["latency"], loop[3], delta6)
            data = self.apply_torques(data, self.robot_torques(data, delta6))
            step_model = self.control_model(model, data, config_id)
            if shift is not None:
                step_model = shifts.shifted_model(step_model, shift, self.shift_targets)
            if self.settings.simulator == "native":
                data = self.native_physics.step(step_model, data, config_id)
            else:
                data = jax.lax.fori_loop(0, self.settings.substeps,
                                         lambda _, d: mjx.step(step_model, d), data)
            return ((data, slots, held) if shift is None else (data, slots, held, delta6)), None

        steps = self.settings.control_steps
        start = (state.pipeline_state, state.info["integrals"], jnp.zeros(6, jnp.float32))
        if shift is None:
            (data, slots, _), _ = jax.lax.scan(control_step, start, jnp.arange(steps))
            return self.finish(state, data, slots)
        (data, slots, _, command), _ = jax.lax.scan(
            control_step, start + (state.info["command"],), jnp.arange(steps))
        return self.finish(state.replace(info={**state.info, "command": command}), data, slots)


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
        done, info = end_policy_step({**next_state.info, "steps": state.info["steps"]},
                                     self.episode_length, next_state.done)
        metrics = {"success": jnp.float32(0.0), "overflow": jnp.float32(0.0),
                   **next_state.metrics}
        return next_state.replace(done=done, metrics=metrics, info=info)

    @functools.cached_property
    def _inner_metrics(self) -> frozenset:
        """The metrics the wrapped env's own states carry (traced once)."""
        return frozenset(jax.eval_shape(self.env.reset, jax.random.PRNGKey(0)).metrics)

    def step_selection(self, state: State, order: jax.Array) -> State:
        raise ValueError("this env has no controllers: train it with method ee-space")

    def controller_features(self, state: State) -> jax.Array:
        raise ValueError("this env has no controllers: train it with method ee-space")


def finite_step(state: State) -> jax.Array:
    """Whether a step's (or each of a batch's) observation and reward are all finite."""
    return jnp.all(jnp.isfinite(state.obs), axis=-1) & jnp.isfinite(state.reward)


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
