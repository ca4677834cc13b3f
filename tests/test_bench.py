"""`make bench`'s merging of result files returned from device machines."""

import json

from experiments.speed.bench import merge_files


def test_merge_keeps_each_rows_latest_measurement_not_the_trees_copy(tmp_path):
    """Two calls on one device, each returning the committed rows of its tree as well as its
    own: the second call's copy of a committed row must not undo the first call's
    re-measurement of it."""
    row = lambda name, rate, rev: {"name": name, "impl": "jax", "batch": 4096,
                                   "env_steps_per_s": rate, "step_compile_s": 1.0,
                                   "physics_steps_per_s": rate * 20, "revision": rev}
    device = {"device": "GPU X", "platform": "gpu", "peak_bytes_in_use": 1}
    committed = [row("fit-env", 1.0, "old"), row("push-env", 2.0, "old")]
    (tmp_path / "GPU_X.json").write_text(json.dumps({**device, "results": committed}))
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    first.write_text(json.dumps({**device, "finished": ["a"],
                                 "results": [committed[0], row("push-env", 3.0, "new")]}))
    second.write_text(json.dumps({**device, "finished": ["b"],
                                  "results": committed + [row("fit-env", 4.0, "new")]}))
    [written] = merge_files([first, second], tmp_path)
    rates = {r["name"]: r["env_steps_per_s"] for r in json.loads(written.read_text())["results"]}
    assert rates == {"fit-env": 4.0, "push-env": 3.0}
    assert json.loads(written.read_text())["finished"] == ["a", "b"]  # both calls' runs ended
    assert "| fit | jax | 4096 |" in written.with_suffix(".md").read_text()


def test_a_peer_side_measured_in_another_call_joins_the_row_and_keeps_its_revision(tmp_path):
    """The Brax peer's two sides run as separate jobs (`--peer-sides`): a call that returns
    Brax's side keeps our side, measured at another revision, in the same row; a side not
    yet measured reads so in the table."""
    side = lambda rate, rev: {"env_steps_per_s": rate, "to_threshold": [1000, 2.0],
                              "final_success": 0.9, "revision": rev}
    peer = {"name": "fit-peer-ee-space", "impl": "jax", "batch": 1024, "env_steps": 9000,
            "threshold": 0.9}
    device = {"device": "GPU X", "platform": "gpu", "peak_bytes_in_use": 1}
    (tmp_path / "GPU_X.json").write_text(json.dumps(
        {**device, "results": [{**peer, "ours": side(5.0, "old"), "revision": "old"}]}))
    brax = tmp_path / "brax.json"
    returned = {**peer, "brax": side(7.0, "new"), "revision": "new"}
    brax.write_text(json.dumps({**device, "finished": ["bench-peer-brax"],
                                "results": [returned]}))
    [written] = merge_files([brax], tmp_path)
    [row] = json.loads(written.read_text())["results"]
    assert (row["ours"]["revision"], row["brax"]["revision"]) == ("old", "new")
    assert (row["ours"]["env_steps_per_s"], row["brax"]["env_steps_per_s"]) == (5.0, 7.0)
    alone = tmp_path / "alone"
    alone.mkdir()
    brax.rename(alone / "brax.json")
    [written] = merge_files([alone / "brax.json"], alone)
    assert "| ours | not measured yet |" in written.with_suffix(".md").read_text()
