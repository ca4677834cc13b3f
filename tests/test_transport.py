"""The offline GPU machine's transport for the plan (experiments.device.transport): every
committed item fits one call, a call's results travel back and land, a cut-off method's
checkpoint travels and goes once its record lands, and a warm machine's next call finds
what the last one did."""

import json
import shutil
import tarfile

import pytest

from experiments import checkpoints_beside
from experiments.device import transport as dq
from experiments.plan import items as plan_items
from experiments.plan import runner
from tests.test_plan import SWEEP, assert_kept_policy_acts_as_its_run, write_queue

smoke = pytest.mark.smoke  # the fast ones: the smoke tier runs them first


def test_every_checkpointed_learner_of_the_committed_queue_travels_in_one_call():
    """A cut-off learner travels in the next call beside the tree and the wheels, so each
    checkpointed sweep item's largest learner (`resume_mib`) fits what one call carries:
    otherwise `within_carry` never lets it start."""
    tree = dq.travelling_mib(leave_out=(checkpoints_beside(dq.RESULTS_DIR),))
    over = []
    for item in plan_items.load_plan():
        if item["kind"] == "sweep" and "checkpoint_s" in item:
            # a learner's size is its physics implementation's whatever it is, and
            # warp-lang, which an impl=warp config needs, may be absent here
            as_jax = {**item, "set": [*(s for s in item["set"] if not s.startswith("impl=")),
                                      "impl=jax"]}
            largest = max(dq.resume_mib(config) for config in plan_items.sweep_configs(as_jax))
            if tree + dq.WHEELS_MIB + largest > dq.CARRY_MIB:
                over.append(f"{item['id']}: {largest:.1f} MiB")
    assert not over, f"over the {dq.CARRY_MIB} MiB of a call (tree {tree:.1f} MiB): {over}"


@smoke
def test_every_unit_of_the_committed_queue_may_start_in_one_call():
    room = dq.CALL_S - runner.END_MARGIN_S
    late = [(unit.item, unit.start_s) for item in plan_items.load_plan()
            for unit in plan_items.item_state(item).units if unit.start_s > room]
    assert not late, f"these never start in a call of {dq.CALL_S} s"


@smoke
def test_an_archive_over_a_returned_file_travels_in_parts_and_lands_whole(tmp_path):
    """A checkpoint larger than one returned file comes back as parts of at most that
    size, and lands as it was; a part that did not come back is named, nothing lands."""
    import os

    results = tmp_path / "device" / "experiments" / "results"
    kept = results.parent / "artifacts" / "resume" / "door" / "gpu" / "3-combo"
    kept.mkdir(parents=True)
    weights = os.urandom(5000)  # incompressible, as trained weights are
    (kept / "weights").write_bytes(weights)
    out = tmp_path / "out"
    out.mkdir()
    parts = dq.pack(results, 0, out, part_bytes=2000)
    assert [p.name for p in parts] == [f"resume_door_gpu_3-combo.tar.gz.part{k}-of-3"
                                       for k in (1, 2, 3)]
    assert all(p.stat().st_size <= 2000 for p in parts)
    here = tmp_path / "here"
    dq.unpack(out, here)
    assert (here / "experiments/artifacts/resume/door/gpu/3-combo/weights").read_bytes() == weights
    parts[1].unlink()
    with pytest.raises(dq.TransportError, match="part2-of-3 did not come back"):
        dq.unpack(out, tmp_path / "again")
    assert not (tmp_path / "again").exists()


@smoke
def test_a_returned_policy_replaces_the_kept_one_and_leaves_none_of_its_files(tmp_path):
    """Checkpoint files are named by their contents: a kept policy trained again lands as
    the new checkpoint alone, and a record returned alone leaves the checkpoint there."""
    device, here = tmp_path / "device", tmp_path / "here"
    for tree, name in ((device, "new"), (here, "old")):
        seed = tree / "experiments/artifacts/policies/blockfit_gpu_ee-space/checkpoints/seed_0"
        (seed / "d").mkdir(parents=True)
        (seed / "d" / name).write_bytes(name.encode())
        (seed.parents[1] / "results.json").write_text(name)
    out = tmp_path / "out"
    out.mkdir()
    dq.pack(device / "experiments" / "results", 0, out)
    dq.unpack(out, here)
    kept = here / "experiments/artifacts/policies/blockfit_gpu_ee-space"
    assert sorted(p.name for p in (kept / "checkpoints/seed_0/d").iterdir()) == ["new"]
    (device / "experiments/artifacts/policies/blockfit_gpu_ee-space/results.json").write_text("r")
    since = (device / "experiments/artifacts/policies/blockfit_gpu_ee-space/results.json"
             ).stat().st_mtime
    again = tmp_path / "again"
    again.mkdir()
    dq.pack(device / "experiments" / "results", since, again)
    dq.unpack(again, here)
    assert (kept / "results.json").read_text() == "r"
    assert (kept / "checkpoints/seed_0/d/new").exists()


@smoke
def test_a_cut_off_checkpoint_travels_back_and_goes_once_its_record_lands(tmp_path):
    device, here = tmp_path / "device", tmp_path / "here"
    results, runs = device / "experiments" / "results", device / "runs" / "sweep"
    fresh = runs / "hexscrew" / "gpu" / "exp-single" / "resume"
    (fresh / "update_10").mkdir(parents=True)
    (fresh / "update_10" / "weights").write_bytes(b"w")
    (fresh / "state.json").write_text('{"next_update": 10}')
    record = results / "blockfit" / "gpu" / "ee-space.json"
    record.parent.mkdir(parents=True)
    record.write_text("{}")
    item = {"task": "hexscrew", "preset": "gpu"}
    unit = plan_items.Unit("x", "hexscrew exp-single", (), 1, 1, ("exp-single",))
    dq.keep_checkpoints(unit, item, results, runs)
    out = tmp_path / "out"
    out.mkdir()
    names = sorted(p.name for p in dq.pack(results, 0, out))
    assert names == ["results.tar.gz", "resume_hexscrew_gpu_exp-single.tar.gz"]
    with tarfile.open(out / "results.tar.gz") as tar:
        assert tar.getnames() == ["experiments/results/blockfit/gpu/ee-space.json"]
    landed = dq.unpack(out, here)
    kept = here / "experiments" / "artifacts" / "resume" / "hexscrew" / "gpu" / "exp-single"
    assert (kept / "update_10" / "weights").read_bytes() == b"w"
    assert "experiments/results/blockfit/gpu/ee-space.json" in landed
    # The next call: the kept checkpoint goes where the sweep resumes; its record lands.
    next_runs = tmp_path / "next" / "runs"
    dq.restore_checkpoints(here / "experiments" / "results", next_runs)
    assert (next_runs / "hexscrew" / "gpu" / "exp-single" / "resume" / "state.json").exists()
    done = here / "experiments" / "results" / "hexscrew" / "gpu" / "exp-single.json"
    done.parent.mkdir(parents=True)
    done.write_text("{}")
    assert any("removed" in line for line in dq.unpack(tmp_path / "empty", here))
    assert not kept.exists()


@smoke
def test_a_checkpointed_round_trains_only_the_methods_whose_checkpoints_one_call_carries(
        tmp_path, monkeypatch):
    text = SWEEP.format(extra="", lines="round_s = 400\ncheckpoint_every = 1").replace(
        'methods = ["ee-space"]\njobs = 1', 'methods = ["ee-space", "1-ctrlr"]\njobs = 2')
    items = write_queue(tmp_path / "q.toml", text)
    results, runs = tmp_path / "results", tmp_path / "runs"
    first, second = (dq.resume_mib(config) for config in plan_items.sweep_configs(items[0]))
    tree = dq.travelling_mib()
    for room, methods in [(first + second, ("ee-space", "1-ctrlr")),
                          (first + second / 2, ("ee-space",)), (first / 2, None)]:
        monkeypatch.setattr(dq, "CARRY_MIB", tree + dq.WHEELS_MIB + room)
        unit = plan_items.next_unit(items, results, runs, 400, set(), dq.within_carry)
        assert (unit and unit.methods) == methods
        if unit:
            jobs = unit.command[unit.command.index("--jobs") + 1]
            assert unit.command[unit.command.index("--methods") + 1] == ",".join(methods)
            assert jobs == str(len(methods))
            assert unit.command[unit.command.index("--checkpoint-every") + 1] == "1"
    monkeypatch.setattr(dq, "CARRY_MIB", tree + dq.WHEELS_MIB)  # nothing to carry: it runs
    unchecked = write_queue(tmp_path / "u.toml", text.replace("\ncheckpoint_every = 1", ""))
    assert plan_items.next_unit(unchecked, results, runs, 400, set(),
                          dq.within_carry).methods == ("ee-space", "1-ctrlr")


@smoke
def test_the_tree_that_travels_is_what_git_sends(tmp_path):
    """`travelling_mib` counts the files git tracks or would add (here: a checkout without
    untracked files), none under .git or a folder .gitignore names."""
    import subprocess

    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"],
                            cwd=dq.ROOT, capture_output=True, check=True).stdout.decode()
    expected = sum((dq.ROOT / name).lstat().st_size for name in listed.split("\0")
                   if name and (dq.ROOT / name).exists()) / 2**20
    assert dq.travelling_mib() == pytest.approx(expected, abs=0.01)


def test_a_call_trains_what_is_left_and_the_next_finds_it_done(tmp_path):
    items = write_queue(tmp_path / "q.toml", SWEEP.format(
        extra=', "eval_episodes=1"', lines='keep_policies = ["ee-space"]\nround_s = 120'))
    results, runs, out = tmp_path / "experiments" / "results", tmp_path / "runs", tmp_path / "out"
    summary = dq.run_queue(items, results, runs, 400, out)
    assert "reach1d ee-space finished" in summary and "the plan is done" in summary
    assert json.loads((results / "reach1d" / "cpu" / "ee-space.json").read_text())["code"]
    kept = "experiments/artifacts/policies/reach1d_cpu_ee-space"
    with tarfile.open(out / "results.tar.gz") as tar:
        assert "experiments/results/reach1d/cpu/ee-space.json" in tar.getnames()
        names = tar.getnames()
        assert f"{kept}/results.json" in names
        assert any(n.startswith(f"{kept}/checkpoints/seed_0/") for n in names)
    assert "start check ok" in (out / "next.log").read_text()
    again = dq.run_queue(items, results, runs, 400, tmp_path / "again")
    assert again.startswith("did: nothing that fitted")
    assert_kept_policy_acts_as_its_run(runs / "reach1d" / "cpu" / "ee-space",
                                       tmp_path / kept)


def test_the_next_call_to_a_warm_machine_finds_what_the_last_one_did(tmp_path):
    """Each call's tree is a fresh copy of the uncommitted one; with `earlier` (a folder
    the machine keeps between calls), the next call lays what the last one returned into
    its tree first, and does not train a finished method again."""
    items = write_queue(tmp_path / "q.toml", SWEEP.format(
        extra=', "eval_episodes=1"', lines='round_s = 120'))
    results, runs = tmp_path / "experiments" / "results", tmp_path / "runs"
    earlier = tmp_path / "earlier"
    first = dq.run_queue(items, results, runs, 400, tmp_path / "out1", earlier=earlier)
    assert "reach1d ee-space finished" in first
    record = (results / "reach1d" / "cpu" / "ee-space.json").read_text()
    shutil.rmtree(results)  # the next call's tree: the committed one, without that record
    again = dq.run_queue(items, results, runs, 400, tmp_path / "out2", earlier=earlier)
    assert again.startswith("did: nothing that fitted") and "the plan is done" in again
    assert (results / "reach1d" / "cpu" / "ee-space.json").read_text() == record
    shutil.rmtree(results)
    assert "reach1d ee-space finished" in dq.run_queue(items, results, runs, 400,
                                                       tmp_path / "out3")
