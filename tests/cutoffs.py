"""A training run killed right after a checkpoint, shared by the resume tests."""

import pytest

from train import run as train_run


def run_killed_after_first_checkpoint(config, out_dir, every: int) -> None:
    """Train `config` in segments of `every` updates into `out_dir`, killed (a
    KeyboardInterrupt) right after its first checkpoint is saved."""
    save = train_run.save_segment

    def save_then_die(*args, **kwargs):
        save(*args, **kwargs)
        raise KeyboardInterrupt

    train_run.save_segment = save_then_die
    try:
        with pytest.raises(KeyboardInterrupt):
            train_run.run(config, out_dir, checkpoint_every=every)
    finally:
        train_run.save_segment = save
