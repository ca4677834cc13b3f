"""No silent corruption (train/integrity.py): a damaged checkpoint of each kind is refused
in one line before anything trains on it, `--resume` says what it found, and one run
folder has one writer."""

import json
import shutil
import threading

import jax
import numpy as np
import pytest

from tests.cutoffs import run_killed_after_first_checkpoint
from train import run as train_run
from train.cli import main as cli
from train.config import make_config
from train.integrity import CheckpointError, run_folder_lock
from train.record import load_learnt

SMALL = dict(seeds=2, num_envs=8, num_steps=10, num_minibatches=2, total_env_steps=320,
             eval_episodes=2)
EVERY = 2  # updates a segment: checkpoints at updates 2 and 4


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A Reach1D run cut off after its first checkpoint (update 2 of 4), and the same run
    finished."""
    root = tmp_path_factory.mktemp("runs")
    config = make_config("reach1d", "exp-single", "cpu", **SMALL)
    train_run.run(config, root / "finished", checkpoint_every=EVERY)
    run_killed_after_first_checkpoint(config, root / "cut", EVERY)
    return config, root


def copy(runs, name, tmp_path):
    _, root = runs
    shutil.copytree(root / name, tmp_path / name)
    return tmp_path / name


def largest_file(folder):
    return max((p for p in folder.rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)


def overwrite(path, at: int = 16, size: int = 4):
    data = bytearray(path.read_bytes())
    data[at:at + size] = bytes(255 - b for b in data[at:at + size])
    path.write_bytes(bytes(data))


def refused(config, folder, capsys) -> str:
    """The one-line error of resuming `config` in `folder`, through the CLI's path."""
    with pytest.raises(CheckpointError) as error:
        train_run.run(config, folder, resume=True, checkpoint_every=EVERY)
    message = str(error.value)
    assert "\n" not in message
    return message


def test_a_damaged_orbax_file_is_refused_naming_it(runs, tmp_path, capsys):
    config, _ = runs
    folder = copy(runs, "cut", tmp_path)
    state = json.loads((folder / "resume" / "state.json").read_text())
    damaged = largest_file(folder / "resume" / state["name"])
    overwrite(damaged)
    assert str(damaged) in refused(config, folder, capsys)
    assert "damaged" in refused(config, folder, capsys)


@pytest.mark.parametrize("part", ["state.json", "curves"])
def test_a_truncated_state_or_curves_file_is_refused_before_compiling(runs, tmp_path, capsys,
                                                                     monkeypatch, part):
    config, _ = runs
    folder = copy(runs, "cut", tmp_path)
    state = json.loads((folder / "resume" / "state.json").read_text())
    path = folder / "resume" / ("state.json" if part == "state.json"
                                else f"{state['name']}.curves.npz")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    monkeypatch.setattr(train_run, "make_train_env", lambda *a: pytest.fail("compiled"))
    assert str(path) in refused(config, folder, capsys)


def test_a_checkpoint_come_without_its_envs_restarts_them_and_the_record_says_where(
        runs, tmp_path, capsys):
    """A transport may carry a checkpoint without its envs (the largest part): the run goes
    on from the learner on fresh resets at that update, says so, and its record lists the
    update; with the envs there it lists none."""
    config, root = runs
    folder = copy(runs, "cut", tmp_path)
    state = json.loads((folder / "resume" / "state.json").read_text())
    shutil.rmtree(folder / "resume" / f"{state['name']}.envs")
    restarted = train_run.run(config, folder, resume=True, checkpoint_every=EVERY)
    assert "holds no envs: they restart from fresh resets at update 2" in capsys.readouterr().out
    assert restarted["env_restarts"] == [state["next_update"]]
    finished = json.loads((root / "finished" / "results.json").read_text())
    assert finished["env_restarts"] == []
    assert restarted["curves"]["return"] != finished["curves"]["return"]


def test_non_finite_parameters_in_a_checkpoint_are_refused(runs, tmp_path, capsys):
    """A checkpoint whose parameters are NaN (written so, its SHA-256s matching) is refused
    once restored, before the run trains on."""
    import orbax.checkpoint as ocp

    config, _ = runs
    folder = copy(runs, "cut", tmp_path)
    resume = folder / "resume"
    state = json.loads((resume / "state.json").read_text())
    learner = ocp.StandardCheckpointer().restore((resume / state["name"]).resolve())
    leaves, tree = jax.tree.flatten(learner["params"])
    leaves[0] = np.full_like(np.asarray(leaves[0]), np.nan)
    poisoned = {**learner, "params": jax.tree.unflatten(tree, leaves)}
    shutil.rmtree(resume / state["name"])
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save((resume / state["name"]).resolve(), poisoned)
    checkpointer.wait_until_finished()
    state.pop("files")  # as a checkpoint written before checksums: only its restore is checked
    (resume / "state.json").write_text(json.dumps(state))
    assert "non-finite parameters" in refused(config, folder, capsys)


def test_resume_without_a_checkpoint_says_so_and_a_changed_key_is_refused(runs, tmp_path,
                                                                           capsys):
    config, _ = runs
    fresh = make_config("reach1d", "exp-single", "cpu", **{**SMALL, "total_env_steps": 160})
    train_run.run(fresh, tmp_path / "fresh", resume=True, checkpoint_every=EVERY)
    assert "--resume: no checkpoint in" in capsys.readouterr().out
    folder = copy(runs, "cut", tmp_path)
    changed = make_config("reach1d", "exp-single", "cpu", **{**SMALL, "learning_rate": 1e-3})
    message = refused(changed, folder, capsys)
    assert "another config" in message and "learning_rate 0.00025 there, 0.001 now" in message
    assert (folder / "resume" / "state.json").exists()  # kept, not overwritten
    with pytest.raises(CheckpointError, match="pass --resume to go on from it"):
        train_run.run(config, folder, checkpoint_every=EVERY)


def test_a_second_writer_of_a_run_folder_is_refused_in_one_line(tmp_path, capsys):
    """While one process holds a run folder, a second run into it fails at once, through
    the CLI in one line; the lock goes with its holder."""
    args = ["--task", "reach1d", "--method", "ee-space", "--preset", "cpu", "--seeds", "1",
            "--set", "total_env_steps=1600", "--out", str(tmp_path / "run")]
    held, release = threading.Event(), threading.Event()

    def hold():
        with run_folder_lock(tmp_path / "run"):
            held.set()
            release.wait(60)

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait(10)
    try:
        assert cli(args) == 2
        err = capsys.readouterr().err
        assert "is being written by process" in err and err.count("\n") == 1, err
    finally:
        release.set()
        holder.join()
    assert cli(args) == 0  # free again
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'run'}" in out and "final evaluation:" in out
    assert "the samples act as the policy trained" in out


def test_a_damaged_final_checkpoint_is_refused_where_a_policy_is_loaded(runs, tmp_path,
                                                                       capsys):
    """`load_learnt` (what transfer, rollout, unseen controllers and kept policies read)
    checks each file against the SHA-256 written with it; rollout and transfer say so in
    one line, as they do for a folder that holds no run."""
    from experiments.pictures import rollout
    from experiments.studies import transfer

    folder = copy(runs, "finished", tmp_path)
    load_learnt(folder, 1)  # intact
    damaged = largest_file(folder / "checkpoints" / "seed_1")
    overwrite(damaged)
    with pytest.raises(CheckpointError, match="damaged"):
        load_learnt(folder, 1)
    load_learnt(folder, 0)  # the other seed's files are intact
    overwrite(largest_file(folder / "checkpoints" / "seed_0"))
    assert transfer.main(["--task", "reach1d", "--run", str(folder), "--episodes", "2",
                          "--record", str(tmp_path / "t.json")]) == 2
    assert "is damaged" in capsys.readouterr().err
    for run_dir, message in ((tmp_path / "missing", "holds no run"),
                             (runs[1] / "finished", "has no MuJoCo scene")):
        assert rollout.main(["--task", "reach1d", "--run", str(run_dir), "--no-frames",
                             "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err


def test_a_resumed_run_records_every_processs_compiles_and_the_evaluation_once(runs, tmp_path):
    """The cut-off process compiled the start and segment programs and never the final
    evaluation (its checkpoint says so); the resuming process compiled no start program
    (it restores onto the start's shapes); its record keeps both processes' figures, the
    evaluation's in the second only, and `compile_s` is the second's sum; each kept its
    start-up to its first training step (`ready_s`)."""
    config, _ = runs
    folder = copy(runs, "cut", tmp_path)
    state = json.loads((folder / "resume" / "state.json").read_text())
    (cut,) = state["compiles"]
    assert set(cut["programs"]) == {"start", "segment"}
    results = train_run.run(config, folder, resume=True, checkpoint_every=EVERY)
    first, second = results["compiles"]
    assert first == cut and set(second["programs"]) == {"segment", "evaluation"}
    assert results["compile_s"] == pytest.approx(
        sum(p["s"] for p in second["programs"].values()), abs=0.02)
    assert all(p["cache"] in ("off", "cold", "warm", "partly")
               for p in second["programs"].values())
    # each process's start to its first training step holds its compiles before it
    assert cut["ready_s"] >= cut["programs"]["start"]["s"] + cut["programs"]["segment"]["s"]
    assert second["ready_s"] >= second["programs"]["segment"]["s"]


def test_a_run_cut_off_before_its_evaluation_resumes_to_it_alone(runs, tmp_path,
                                                                 monkeypatch):
    """A run cut off after its last checkpoint (update 4 of 4), in its final evaluation,
    resumes compiling the evaluation and nothing else, and ends where the uninterrupted
    run ends."""
    config, root = runs
    save = train_run.save_segment

    def save_then_die_at_the_end(*args):
        save(*args)
        if args[5] == config.num_updates:  # next_update
            raise KeyboardInterrupt

    monkeypatch.setattr(train_run, "save_segment", save_then_die_at_the_end)
    with pytest.raises(KeyboardInterrupt):
        train_run.run(config, tmp_path / "cut", checkpoint_every=EVERY)
    monkeypatch.setattr(train_run, "save_segment", save)
    results = train_run.run(config, tmp_path / "cut", resume=True, checkpoint_every=EVERY)
    assert set(results["compiles"][-1]["programs"]) == {"evaluation"}
    finished = json.loads((root / "finished" / "results.json").read_text())
    assert (results["final"], results["final_return"]) == (finished["final"],
                                                         finished["final_return"])


@pytest.mark.smoke
def test_envs_with_zero_size_arrays_checkpoint_and_restore_bit_for_bit(tmp_path, monkeypatch):
    """MJX's env state holds arrays of zero size (`act` of a model without activations),
    which orbax refuses to save where it runs without a dispatcher: a checkpoint stores the
    envs without them and a resume rebuilds them, every other leaf bit for bit, onto the
    template's shapes."""
    from orbax.checkpoint._src.serialization import jax_array_handlers

    from train.checkpoint import checked_state, restore_segment, save_segment

    strict = jax_array_handlers.check_array_values
    monkeypatch.setattr(jax_array_handlers, "check_array_values",
                        lambda values, infos, raise_error=True: strict(values, infos, True))
    config = make_config("reach1d", "exp-single", "cpu", **SMALL)
    learner = {"w": jax.numpy.arange(3.0)}
    rollouts = {"qpos": jax.random.normal(jax.random.key(0), (2, 4, 3)),
                "act": jax.numpy.zeros((2, 4, 0)), "step": jax.numpy.arange(8).reshape(2, 4)}
    save_segment(tmp_path, config, learner, rollouts, [{"success": np.zeros((2, 2))}], 2,
                 1.0, [], [])
    state = checked_state(tmp_path, config, resume=True)
    _, envs, *_ = restore_segment(tmp_path, state, jax.eval_shape(lambda: learner),
                                  jax.eval_shape(lambda: rollouts))
    assert jax.tree.structure(envs) == jax.tree.structure(rollouts)
    for restored, saved in zip(jax.tree.leaves(envs), jax.tree.leaves(rollouts)):
        assert restored.shape == saved.shape and restored.dtype == saved.dtype
        np.testing.assert_array_equal(restored, saved)
