"""The tasks of the paper (section 4, appendix B) behind one registry and one contract.

The package holds the framework (this registry, `base`: the task contract and the
episode, `physics`, `runtime`, the foreign-env adapters `gymnax_env` and `base.adapt`, the
test task `reach1d`) and one folder per robot family (`block/`, `franka/`), its scenes
next to its code. A task is a module that defines `TASKS`, a tuple of `TaskSpec`s: how to
make its env (a `tasks.base.Task`), its settings dataclass, its column of the paper's PPO
table and its GPU preset. `make(name, split=..., impl=..., max_envs=...)` builds one,
`names()` lists them, and `spec(name)` gives the rest. A name may also be an import path
`package.module:factory` of any Brax `Env` factory (called with no arguments), or
`gymnax:NAME` for a gymnax environment (`tasks.gymnax_env`): such an env trains on its
train split alone, with the defaults of `tasks.base.adapt` for the extras it lacks. Nothing outside `tasks/` names a task. Importing the package changes nothing in the
process: entry points call `tasks.runtime.prepare_process()` first.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.util
import pkgutil
from typing import Any, Callable, Mapping


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """What the registry knows of a task.

    `make(split, impl, max_envs, **overrides)` returns its env; `settings(**overrides)` its
    settings dataclass (a run record keeps it); `paper_ppo` the task's column of the paper's
    PPO table (appendix C.1, Table 5), `gpu_preset` and `cpu_preset` the task's sizes of a
    GPU and a CPU run where the generic presets do not suit it, all as
    `train.config.TrainConfig` keys; `gpu_preset_tuning` how the GPU preset was chosen, as
    the report states it beside the results; `variants` the task's own settings of a sweep
    variant (`experiments.tables.sweep.VARIANTS`), as `--set` texts: the `budget` variant, a
    reduced comparison of every method on a CPU, is defined by each task that has one;
    `bank_variants` its banks of other sizes by name (`tasks.bank.BankVariant`), on which
    experiments.studies.unseen_controllers evaluates a 3-Exp-Features policy;
    `configuration_files`
    the data files its configurations are made of (a block task's wall layouts) and
    `poses` a short statement of what its code poses where no data file holds it (a
    Franka task's starts), changed whenever that changes: a run record keeps their digest
    (`configuration_digest`), and a record of another is stale.
    """

    name: str
    make: Callable[..., Any]
    settings: Callable[..., Any] | None = None
    paper_ppo: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    gpu_preset: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    cpu_preset: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    gpu_preset_tuning: str = "not tuned on any method"
    variants: Mapping[str, Mapping[str, str]] = dataclasses.field(default_factory=dict)
    bank_variants: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    configuration_files: tuple = ()
    poses: str = ""


_REGISTRY: dict[str, TaskSpec] = {}
_FOREIGN: dict[str, TaskSpec] = {}  # import-path envs asked for so far (not in `names()`)
_MODULES_READ = []  # non-empty once this package's modules have been read for TASKS


def register(task: TaskSpec) -> TaskSpec:
    """Add `task` to the registry (a name registered again is replaced)."""
    _REGISTRY[task.name] = task
    return task


def _discover() -> None:
    """Register the `TASKS` of every module of this package and its families, once."""
    if _MODULES_READ:
        return
    for module in pkgutil.walk_packages(__path__, prefix=f"{__name__}."):
        for task in getattr(importlib.import_module(module.name), "TASKS", ()):
            _REGISTRY.setdefault(task.name, task)
        _MODULES_READ.append(module.name)


def names() -> tuple[str, ...]:
    """The registered task names."""
    _discover()
    return tuple(sorted(_REGISTRY))


def spec(name: str) -> TaskSpec:
    """The registered task `name`, or the env factory at import path `package.module:factory`;
    a ValueError listing the registered tasks for anything else."""
    _discover()
    if name in _REGISTRY:
        return _REGISTRY[name]
    module_name, colon, attribute = name.partition(":")
    if colon and module_name == "gymnax" and attribute:
        from tasks.gymnax_env import Gymnax

        if importlib.util.find_spec("gymnax") is None:
            raise ValueError(f"task {name!r} needs gymnax: pip install gymnax")
        factory = functools.partial(Gymnax.make, attribute)
    elif colon and module_name and attribute:
        try:
            factory = getattr(importlib.import_module(module_name), attribute)
        except (ImportError, AttributeError) as error:
            raise ValueError(f"cannot load task factory {name!r}: {error}") from None
    if colon and module_name and attribute:
        return _FOREIGN.setdefault(name, TaskSpec(
            name, make=lambda split="train", impl="jax", max_envs=1,
            **overrides: _foreign_env(name, factory, overrides)))
    raise ValueError(f"unknown task {name!r}; registered: {', '.join(names())}, or an import "
                     f"path package.module:factory")


ENV_METHODS = ("reset", "step", "observation_size", "action_size")  # what makes an env


def _foreign_env(name: str, factory: Callable, overrides: dict):
    """`factory(**overrides)`, or a one-line ValueError where it raises or returns
    something without an env's `ENV_METHODS`."""
    from tasks.gymnax_env import Gymnax, is_gymnax

    try:
        env = factory(**overrides)
    except Exception as error:  # the factory is the user's code: say what it raised
        raise ValueError(f"task factory {name!r} raised {type(error).__name__}: {error}") from None
    if is_gymnax(env):
        env = Gymnax(*env) if isinstance(env, tuple) else Gymnax(env)
    missing = []
    for attribute in ENV_METHODS:
        defined = (any(attribute in vars(cls) for cls in type(env).__mro__)
                   or attribute in getattr(env, "__dict__", {}))
        try:
            getattr(env, attribute)
        except Exception as error:  # a property of the user's env raised: name what it said
            if not defined:
                missing.append(attribute)
                continue
            raise ValueError(f"task factory {name!r}: its env's {attribute} raised "
                             f"{type(error).__name__}: {error}") from None
    if missing:
        raise ValueError(f"task factory {name!r} returned a {type(env).__name__}, not an env "
                         f"(it lacks {', '.join(missing)})")
    return env


def make(name: str, split: str = "train", impl: str = "jax", max_envs: int = 1, **overrides):
    """The env of task `name` on `split`, its physics under MJX implementation `impl` for
    batches of up to `max_envs` envs, with settings `overrides`; the contract's defaults
    (`tasks.base.adapt`) filled in where a foreign env lacks them."""
    from tasks.base import adapt

    return adapt(spec(name).make(split=split, impl=impl, max_envs=max_envs, **overrides))


def task_settings(name: str, **overrides) -> dict:
    """The settings of task `name`'s env (physics, controllers, rewards) with `overrides`,
    as a run record keeps them beside its TrainConfig; empty for a task whose settings are
    its code."""
    settings = spec(name).settings
    return {} if settings is None else dataclasses.asdict(settings(**overrides))


def configuration_digest(name: str) -> str | None:
    """SHA-256 of task `name`'s `configuration_files` and `poses`, as a run record keeps it
    beside the code digest, so that a record of other configurations (other wall layouts,
    other starts) is known stale; None for a task that declares neither."""
    import hashlib

    task = spec(name)
    if not task.configuration_files and not task.poses:
        return None
    digest = hashlib.sha256()
    for path in task.configuration_files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    if task.poses:
        digest.update(b"poses\0" + task.poses.encode())
    return digest.hexdigest()
