"""The tasks the learner trains on, by name: the one place `train` meets `tasks`."""

from __future__ import annotations

from train.config import TASKS


def make_env(task: str):
    """The environment of `task` (its train split for resets; every split for evaluation)."""
    if task in ("blockfit", "blockpush"):
        from tasks import block
        return block.make(task)
    if task == "reach1d":
        from train.reach1d import Reach1D
        return Reach1D()
    raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
