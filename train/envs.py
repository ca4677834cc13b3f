"""The tasks the learner trains on, by name: the one place `train` meets `tasks`."""

from __future__ import annotations

from train.config import TASKS, TrainConfig


def make_env(task: str, impl: str = "jax", worlds: int = 1):
    """The environment of `task` (its train split for resets; every split for evaluation),
    its physics under MJX implementation `impl` for batches of up to `worlds` envs."""
    if task in ("blockfit", "blockpush"):
        from tasks import block
        return block.make(task, impl=impl, worlds=worlds)
    if task == "reach1d":
        from train.reach1d import Reach1D
        return Reach1D()
    raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")


def make_train_env(config: TrainConfig):
    """The env of `config`'s run under `config.impl`, Warp's contact room sized for the
    largest batch its program steps at once: every seed's envs, or every seed's evaluation
    episodes of every configuration."""
    env = make_env(config.task)
    if config.impl == "jax":
        return env
    from train.ppo import evaluation_ids

    evaluation = len(evaluation_ids(env)) * config.eval_episodes
    return make_env(config.task, config.impl, config.seeds * max(config.num_envs, evaluation))
