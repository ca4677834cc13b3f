"""Training configuration: a frozen dataclass whose defaults are the paper's PPO table
(appendix C.1, Table 5) for the task, plus presets that size a run for a device.

Every check happens here, before anything compiles: an unknown task, method or key, or an
impossible value, raises `ConfigError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import tasks
from tasks import physics
from train.networks import FEATURE_POOLS

METHODS = ("ee-space", "1-ctrlr", "3-priority", "3-combo", "exp-single", "exp-multi",
           "exp-features")
EXPANDED_METHODS = ("exp-single", "exp-multi", "exp-features")
REPEAT_RULES = ("mask", "penalty")
CLIP_DECAY_STEPS = ("epoch", "update")  # what "every epoch" of appendix C.1 counts
VALUE_CLIPS = ("policy", "off")
# How max_grad_norm clips: the whole loss's gradient (PPO2's), or the policy's part
# (surrogate and entropy) and the value's part each on its own, then their sum.
GRAD_CLIPS = ("joint", "apart")
TIME_LIMITS = ("terminal", "bootstrap")  # how GAE treats an episode ended by its time limit
TASK_PREFIX = "task."  # `--set task.episode_length=15`: a key of the task's own config
TASK_FIXED_KEYS = ("split",)  # task settings a run does not choose (the split is the evaluation's)

# Per-device sizes (our choice: the paper does not give its number of envs); a task's own
# presets (tasks.TaskSpec.gpu_preset, cpu_preset) refine them.
PRESETS = {
    "cpu": dict(num_envs=16, num_steps=50, num_minibatches=10, total_env_steps=6_400,
                eval_episodes=8),
    "gpu": dict(num_envs=1000, eval_episodes=32),
}


class ConfigError(ValueError):
    """A bad training configuration, reported before anything compiles."""


def task_spec(task: str) -> tasks.TaskSpec:
    """The registry's entry for `task`; a ConfigError naming the registered tasks if none."""
    try:
        return tasks.spec(task)
    except ValueError as error:
        raise ConfigError(str(error)) from None


@dataclass(frozen=True)
class TrainConfig:
    """One (task, method) training run over `seeds` seeds.

    `num_steps` counts environment steps per env per update (the paper's "num steps"); an
    Expanded-MDP method asks its policy N_c = 3 times per environment step, so its batch
    holds 3 x num_envs x num_steps transitions. The clip range decays by `clip_decay`
    "after every epoch", down to `clip_min` (appendix C.1): `clip_decay_every` says whether
    that epoch is one pass over the batch ("epoch", the literal reading: 4 decays per
    update) or one rollout-and-train update ("update": stable-baselines' PPO2, the paper's
    implementation, evaluates its clip schedule once per update). `value_clip` "policy"
    clips the value around its rollout estimate with the policy's clip range (PPO2's
    default), "off" leaves the value loss unclipped. `time_limit` "bootstrap" treats a time
    limit as truncation (GAE bootstraps through it from the value of the state it cut off);
    "terminal" as the end of the episode, as stable-baselines' PPO2 (the paper's
    implementation) did, which the paper's tasks keep as their setting. `impl` is the MJX physics
    implementation (`tasks.physics`); `make_config` defaults it to "warp" where an NVIDIA GPU
    and warp-lang are present. How often a run checkpoints is not a config key but the
    runner's choice (`train.run.run`'s `checkpoint_every`): a run in segments is the run in
    one piece. An env step whose
    observation or reward is not finite ends that env's episode, as with reward 0
    (`train.ppo.end_nonfinite_steps`); a seed with more than `nonfinite_limit` of them stops
    the run. `features_pool` is how 3-Exp-Features' value pools the controllers: "sum"
    (appendix C.3) or "mean" (a scale that does not follow the bank's size; other methods
    ignore it). `hide_controllers` is the chance that each non-null controller of a training
    episode's bank is hidden from 3-Exp-Features for that whole episode (never selected,
    absent from the value's pool; `train.envs.HidingControllers`), so that the policy does
    not learn a fixed index or count; evaluation sees the whole bank. `reward_scaling`
    multiplies the rewards the advantages and the value learn from (Brax PPO's switch of
    that name): with a success bonus of 1000 the value's loss otherwise swamps the shared
    gradient-norm clip and the policy stops moving; the recorded returns stay in the
    task's units. `task_settings` are the
    values of the task's own settings (`tasks.TaskSpec.settings`: physics, controllers,
    rewards, episode length) that this run changes from the task's defaults, e.g.
    {"control_steps": 80, "episode_length": 15} for appendix E.1's T = 80 ablation.
    """

    task: str  # a registered task (tasks.names()) or package.module:factory
    method: str
    seeds: int = 8
    seed: int = 0  # seed keys are split from PRNGKey(seed)
    num_envs: int = 64  # per seed
    num_steps: int = 500
    total_env_steps: int = 1_000_000  # per seed
    gamma: float = 0.995
    gae_lambda: float = 0.95
    ent_coef: float = 0.01
    learning_rate: float = 2.5e-4
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    grad_clip: str = "joint"  # GRAD_CLIPS
    num_minibatches: int = 50
    update_epochs: int = 4
    clip: float = 0.2
    clip_decay: float = 0.99
    clip_min: float = 0.04
    clip_decay_every: str = "epoch"
    value_clip: str = "policy"
    hidden: int = 256  # two hidden layers of this width, policy and value (appendix C.2)
    repeats: str = "mask"  # "mask" repeats out, or "penalty" (the original's -0.1)
    repeat_penalty: float = 0.1
    eval_episodes: int = 16  # per configuration, deterministic policy
    impl: str = "jax"
    time_limit: str = "bootstrap"  # or "terminal": the paper tasks' setting (their paper_ppo)
    progress_lines: int = 10  # progress printed this many times over the run
    nonfinite_limit: int = 100  # env steps a seed may end for non-finite numbers, then stop
    features_pool: str = "sum"  # 3-Exp-Features' value: "sum" (the paper's) or "mean"
    hide_controllers: float = 0.0  # 3-Exp-Features: chance a controller hides for an episode
    reward_scaling: float = 1.0  # rewards times this before the advantages (Brax's name)
    task_settings: dict = dataclasses.field(default_factory=dict)  # the task config's changes

    def __post_init__(self):
        check_task_settings(self.task, self.task_settings)
        if self.method not in METHODS:
            raise ConfigError(f"unknown method {self.method!r}; expected one of "
                              f"{', '.join(METHODS)}")
        for name, allowed in (("repeats", REPEAT_RULES), ("clip_decay_every", CLIP_DECAY_STEPS),
                              ("value_clip", VALUE_CLIPS), ("time_limit", TIME_LIMITS),
                              ("grad_clip", GRAD_CLIPS),
                              ("features_pool", FEATURE_POOLS)):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        try:  # the name alone: whether this machine has it is make_config's check
            physics.check_impl_name(self.impl)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        for name in ("seeds", "num_envs", "num_steps", "total_env_steps", "num_minibatches",
                     "update_epochs", "hidden", "eval_episodes", "progress_lines"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        for name in ("learning_rate", "max_grad_norm", "clip", "clip_min", "reward_scaling"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("gamma", "gae_lambda", "clip_decay"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        if self.batch_size % self.num_minibatches:
            raise ConfigError(f"num_minibatches={self.num_minibatches} does not divide the batch "
                              f"of {self.batch_size} transitions (num_envs x num_steps"
                              f"{' x 3' if self.expanded else ''})")
        if self.num_updates < 1:
            raise ConfigError(f"total_env_steps={self.total_env_steps} is less than one update "
                              f"({self.num_envs * self.num_steps} env steps)")
        if not 0 <= self.hide_controllers < 1:
            raise ConfigError(f"hide_controllers must be in [0, 1), got {self.hide_controllers}")
        if self.hide_controllers and self.method != "exp-features":
            raise ConfigError(f"hide_controllers is 3-Exp-Features' (its policy takes any bank); "
                              f"method {self.method} has a fixed one")
        if self.nonfinite_limit < 0:
            raise ConfigError(f"nonfinite_limit must be at least 0, got {self.nonfinite_limit}")

    @property
    def expanded(self) -> bool:
        return self.method in EXPANDED_METHODS

    @property
    def policy_steps_per_env_step(self) -> int:
        return 3 if self.expanded else 1

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps * self.policy_steps_per_env_step

    @property
    def num_updates(self) -> int:
        return self.total_env_steps // (self.num_envs * self.num_steps)

    @property
    def env_steps_per_update(self) -> int:
        return self.num_envs * self.num_steps


def check_task_settings(task: str, settings: dict) -> None:
    """A ConfigError unless `task` is registered and `settings` make a valid config of it
    (its config dataclass's own checks) without choosing its split or task."""
    spec = task_spec(task)
    if not settings:
        return
    if spec.settings is None:
        raise ConfigError(f"task {task!r} has no config to change (task settings "
                          f"{', '.join(settings)})")
    for key in TASK_FIXED_KEYS:
        if key in settings:
            raise ConfigError(f"task setting {key!r} is not a run's to choose")
    try:
        spec.settings(**settings)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"task settings {settings} for {task!r}: {error}") from None


BOOL_TEXTS = {"true": True, "1": True, "false": False, "0": False}


def _bool(text: str) -> bool:
    """True or False from "true"/"1" or "false"/"0" (any case)."""
    if text.lower() not in BOOL_TEXTS:
        raise ValueError(text)
    return BOOL_TEXTS[text.lower()]


def _parse(field: dataclasses.Field, text: str):
    kind = {"int": int, "float": float, "str": str, "bool": _bool}.get(field.type)
    if kind is None:
        raise ConfigError(f"{field.name} ({field.type}) cannot be set from text")
    try:
        return kind(float(text)) if kind is int and "e" in text.lower() else kind(text)
    except ValueError:
        raise ConfigError(f"{field.name}={text!r} is not a valid {field.type}") from None


def typed_overrides(config_class, texts: dict[str, str], fixed: tuple[str, ...] = ()) -> dict:
    """Values for dataclass `config_class`'s fields from the CLI's `--set key=value` texts,
    each read as its field's type; a ConfigError for an unknown key, one in `fixed`, or a
    value that does not read as its type."""
    fields = {f.name: f for f in dataclasses.fields(config_class) if f.name not in fixed}
    for key in texts:
        if key not in fields:
            raise ConfigError(f"unknown key {key!r}; settable keys: {', '.join(fields)}")
    return {key: _parse(fields[key], text) for key, text in texts.items()}


def typed_task_settings(task: str, texts: dict[str, str]) -> dict:
    """`task_settings` from the CLI's `--set task.key=value` texts (prefix stripped), each
    read as the type of its field of the task's config."""
    spec = task_spec(task)
    if spec.settings is None:
        return dict(texts)  # check_task_settings names the problem
    return typed_overrides(type(spec.settings()), texts, fixed=TASK_FIXED_KEYS)


RUN_OPTION_KEYS = ("checkpoint_every",)  # in older records' configs; run options now


def recorded_config(values: dict) -> TrainConfig:
    """The TrainConfig of a record's or a checkpoint's `config`, less `RUN_OPTION_KEYS`;
    read where its physics implementation may be absent (a Warp run's policy evaluated
    under JAX), which `tasks.physics.put` checks where an env is built with it."""
    return TrainConfig(**{k: v for k, v in values.items() if k not in RUN_OPTION_KEYS})


def check_checkpoint_every(checkpoint_every: int, config: TrainConfig) -> None:
    """A ConfigError unless `checkpoint_every` (updates a segment) is 0, one program, or
    divides the run's updates."""
    if checkpoint_every < 0 or (checkpoint_every and config.num_updates % checkpoint_every):
        raise ConfigError(f"--checkpoint-every {checkpoint_every} must be 0 or divide the "
                          f"run's {config.num_updates} updates")


def make_config(task: str, method: str, preset: str | None = None,
                overrides: dict[str, str] | None = None, **values) -> TrainConfig:
    """The paper's defaults for `task`, then `preset` ("cpu" or "gpu"), then `values`, then
    `overrides` given as text (the CLI's --set key=value; a key `task.NAME` sets the task
    config's NAME, into `task_settings`)."""
    if preset is not None and preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")
    spec = task_spec(task)
    own = {"gpu": spec.gpu_preset, "cpu": spec.cpu_preset}.get(preset, {})
    sizes = {**PRESETS.get(preset, {}), **own}
    overrides = overrides or {}
    task_texts = {k.removeprefix(TASK_PREFIX): v for k, v in overrides.items()
                  if k.startswith(TASK_PREFIX)}
    ppo_texts = {k: v for k, v in overrides.items() if not k.startswith(TASK_PREFIX)}
    settings = {**values.pop("task_settings", {}), **typed_task_settings(task, task_texts)}
    merged = {**spec.paper_ppo, **sizes, "impl": physics.default_impl(), **values,
              **typed_overrides(TrainConfig, ppo_texts,
                                fixed=("task", "method", "task_settings"))}
    config = TrainConfig(task=task, method=method, task_settings=settings, **merged)
    try:
        physics.check_impl(config.impl)  # a run to make here; a record may name any impl
    except ValueError as error:
        raise ConfigError(str(error)) from None
    if ":" in task:  # an import path, not a registered task
        check_foreign_env(config)
    return config


def check_foreign_env(config: TrainConfig) -> None:
    """A ConfigError unless the env at import path `config.task` can be made, and has
    controllers where `config.method` selects them (the registry's tasks all have)."""
    try:
        env = tasks.make(config.task)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    if config.method != "ee-space" and env.num_controllers == 0:
        raise ConfigError(f"task {config.task!r} has no controllers: train it with method "
                          f"ee-space")


def of_todays_configurations(record: dict) -> bool:
    """Whether `record` (a run's, or an evaluation's naming its "task") was made on its
    task's configurations as they are now (the digest of `tasks.configuration_digest`; a
    record made before records kept it counts as made on others where the task has
    configuration files or poses)."""
    task = record["config"]["task"] if "config" in record else record["task"]
    return record.get("configurations") == tasks.configuration_digest(task)
