"""`experiments.pictures.rollout`'s episode tool: a bad `--set` stops before anything
compiles, and
the trace prints each policy step's metrics up to the episode's end."""

import numpy as np
import pytest

from experiments.pictures import rollout

pytestmark = pytest.mark.smoke


def test_a_bad_setting_is_a_one_line_error_before_compiling(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        rollout.main(["--task", "blockfit", "--no-frames", "--set", "no_such_key=1",
                      "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "unknown key 'no_such_key'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_the_trace_has_a_line_per_step_until_the_episode_ends():
    done = np.array([0.0, 0.0, 1.0, 0.0, 0.0])
    episode = {"done": done,
               "metrics": {"success": done, "panel_angle": np.arange(5.0) / 10,
                           "wrench": np.zeros((5, 6))}}  # not a scalar a step: left out
    header, *steps = rollout.trace_lines(episode)
    assert header.split() == ["step", "panel_angle", "success"]
    assert [line.split() for line in steps] == [["1", "0", "0"], ["2", "0.1", "0"],
                                                ["3", "0.2", "1"]]
