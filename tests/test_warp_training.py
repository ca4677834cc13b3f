"""PPO under MuJoCo Warp's physics (where warp-lang is installed; CI has none): a run in
segments, killed after its first checkpoint and resumed, ends as the uninterrupted run.
Warp's data holds arrays that every env of a batch shares (its contact buffer), which the
learner's start and the segments' partitions must leave unbatched."""

import jax
import numpy as np
import pytest

from train import run as train_run
from train.config import make_config
from tests.cutoffs import run_killed_after_first_checkpoint
from train.record import load_policy


def test_a_warp_run_killed_after_a_checkpoint_resumes_to_the_uninterrupted_run(tmp_path):
    pytest.importorskip("warp")
    config = make_config("blockpush", "exp-multi", "cpu", seeds=2, num_envs=4, num_steps=4,
                         num_minibatches=1, total_env_steps=64, eval_episodes=1, impl="warp")
    whole = train_run.run(config, tmp_path / "whole", checkpoint_every=2)
    run_killed_after_first_checkpoint(config, tmp_path / "resumed", 2)
    resumed = train_run.run(config, tmp_path / "resumed", resume=True, checkpoint_every=2)
    assert config.num_updates == 4 and resumed["curves"] == whole["curves"]
    assert resumed["final"] == whole["final"]
    for a, b in zip(jax.tree.leaves(load_policy(tmp_path / "whole", 0)[1:]),
                    jax.tree.leaves(load_policy(tmp_path / "resumed", 0)[1:])):
        np.testing.assert_array_equal(a, b)
