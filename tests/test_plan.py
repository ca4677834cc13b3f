"""The plan (experiments.plan): the committed plans build, units run in plan order within
their time, each item's progress is read from the records alone, and finished work is
never run again, on a workstation or as submitit jobs."""

import io
import json
import sys

import pytest

import tasks
from experiments.plan import items as plan_items
from experiments.plan import runner
from tasks.base import evaluation_ids
from train.record import code_digest

smoke = pytest.mark.smoke  # the fast ones: the smoke tier runs them first


def write_queue(path, text):
    path.write_text(text)
    return plan_items.load_plan(path)


@smoke
@pytest.mark.parametrize("queue", [plan_items.PLAN_FILE, plan_items.CPU_PLAN_FILE])
def test_committed_queue_builds_every_config(queue):
    items = plan_items.load_plan(queue)
    lines = plan_items.plan_lines(items)
    assert len(lines) == len(items)
    assert not [line for line in lines if "stands in the way" in line]
    sweeps = [item for item in items if item["kind"] == "sweep"]
    # each sweep names its physics, so a record under one never blocks the other's sweep
    assert all({"impl=jax", "impl=warp"} & set(item["set"]) for item in sweeps)
    if not plan_items.has_warp():  # a Warp sweep waits for warp-lang, building no config
        assert all("needs warp-lang" in line for item, line in zip(items, lines)
                   if item["kind"] == "sweep" and "impl=warp" in item["set"])


@smoke
def test_malformed_queue_is_refused(tmp_path):
    with pytest.raises(plan_items.PlanError, match="missing"):
        write_queue(tmp_path / "q.toml", '[[item]]\nid = "a"\nkind = "bench"\nwhy = "x"\n')
    with pytest.raises(plan_items.PlanError, match="kind"):
        write_queue(tmp_path / "q.toml", '[[item]]\nid = "a"\nkind = "train"\nwhy = "x"\n')
    with pytest.raises(plan_items.PlanError, match="--impls"):  # else finished by JAX alone
        write_queue(tmp_path / "q.toml", '[[item]]\nid = "a"\nkind = "bench"\n'
                    'args = ["--tasks", "blockfit"]\nunit_s = 60\nwhy = "x"\n')


SCRIPTED = '''
[[item]]
id = "{id}"
kind = "scripted"
task = "reach1d"
splits = ["train"]
starts = 4
impls = ["jax"]
split_s = {seconds}
why = "test"
'''


@smoke
def test_a_unit_that_does_not_fit_lets_a_later_one_go_first(tmp_path):
    items = write_queue(tmp_path / "q.toml", SCRIPTED.format(id="long", seconds=100)
                        + SCRIPTED.format(id="short", seconds=10).replace("train", "test-small"))
    results, runs = tmp_path / "results", tmp_path / "runs"
    assert plan_items.next_unit(items, results, runs, 200, set()).item == "long"
    assert plan_items.next_unit(items, results, runs, 50, set()).item == "short"
    assert plan_items.next_unit(items, results, runs, 5, set()) is None
    tried = {plan_items.next_unit(items, results, runs, 50, set()).label}
    assert plan_items.next_unit(items, results, runs, 50, tried) is None  # tried once a call
    path = plan_items.scripted_path(results, "reach1d", "test-small", 4)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"success": {"jax": {}}}))
    assert plan_items.item_state(items[1], results, runs).status == "done"


@smoke
def test_a_bench_of_warp_waits_where_warp_lang_is_absent(tmp_path, monkeypatch):
    [item] = write_queue(tmp_path / "q.toml", '[[item]]\nid = "bench-w"\nkind = "bench"\n'
                         'args = ["--impls", "jax", "warp"]\nunit_s = 60\nwhy = "x"\n')
    monkeypatch.setattr(plan_items, "has_warp", lambda: False)
    state = plan_items.item_state(item, tmp_path)
    assert state.status == "waiting" and "warp-lang" in state.detail and not state.units
    monkeypatch.setattr(plan_items, "has_warp", lambda: True)
    assert len(plan_items.item_state(item, tmp_path).units) == 1


def test_a_bench_cut_off_with_rows_runs_again_until_it_finishes(tmp_path):
    [item] = write_queue(tmp_path / "q.toml", '[[item]]\nid = "bench-x"\nkind = "bench"\n'
                         'args = ["--tasks", "reach1d", "--impls", "jax"]\nunit_s = 60\n'
                         'why = "test"\n')
    results = tmp_path / "results"
    (results / "bench").mkdir(parents=True)
    rows = [{"name": "reach1d-env", "queue_item": "bench-x"}]
    record = {"device": "GPU X", "platform": "gpu", "finished": [], "results": rows}
    (results / "bench" / "GPU_X.json").write_text(json.dumps(record))
    assert plan_items.item_state(item, results, tmp_path).status == "waiting to run"
    record["finished"] = ["bench-x"]
    (results / "bench" / "GPU_X.json").write_text(json.dumps(record))
    assert plan_items.item_state(item, results, tmp_path).status == "done"


@smoke
def test_a_unit_past_its_time_is_cut_off():
    sleep = (sys.executable, "-c", "import time; time.sleep(60)")
    unit = plan_items.Unit("x", "sleep", sleep, 1, 1)
    assert runner.run_unit(unit, 1, io.StringIO()) == 124


@smoke
def test_a_sweep_item_whose_checkpoint_other_code_made_waits_for_that_code(tmp_path):
    """A kept checkpoint of other code (another `code_digest`) cannot be resumed by this
    code: its item waits, naming the revision to run, instead of failing on the device."""
    items = write_queue(tmp_path / "q.toml", SWEEP.format(
        extra="", lines="round_s = 400\ncheckpoint_every = 1"))
    results, runs = tmp_path / "results", tmp_path / "runs" / "sweep"
    kept = plan_items.resume_dir(results, "reach1d", "cpu", "ee-space")
    kept.mkdir(parents=True)
    state = {"next_update": 2, "revision": "dfb9f2762dde05eb", "code": "another digest"}
    (kept / "state.json").write_text(json.dumps(state))
    waiting = plan_items.item_state(items[0], results, runs)
    assert waiting.status == "waiting" and "run revision dfb9f2762dde to go on" in waiting.detail
    (kept / "state.json").write_text(json.dumps({**state, "code": code_digest()}))
    assert "ee-space at update 2" in plan_items.item_state(items[0], results, runs).detail


SWEEP = '''
[[item]]
id = "reach"
kind = "sweep"
task = "reach1d"
methods = ["ee-space"]
jobs = 1
preset = "cpu"
seeds = 1
set = ["impl=jax", "num_envs=4", "num_steps=8", "num_minibatches=2", "total_env_steps=64"{extra}]
{lines}
why = "test"
'''


@smoke
@pytest.mark.parametrize("checkpoint_every, checkpoint_s, least_start", [
    (0, "\ncheckpoint_s = 250", 400),  # no checkpoint: a cut-off round loses everything
    (1, "\ncheckpoint_s = 250", 250),  # cut off after its first checkpoint, it goes on
    (1, "", 400),  # the first checkpoint's time unstated: the whole round's
])
def test_a_checkpointed_round_starts_only_where_its_first_checkpoint_fits(
        tmp_path, checkpoint_every, checkpoint_s, least_start):
    every = f"\ncheckpoint_every = {checkpoint_every}" if checkpoint_every else ""
    items = write_queue(tmp_path / "q.toml",
                        SWEEP.format(extra="", lines=f"round_s = 400{checkpoint_s}{every}"))
    results, runs = tmp_path / "results", tmp_path / "runs"
    assert plan_items.next_unit(items, results, runs, least_start, set()).item == "reach"
    assert plan_items.next_unit(items, results, runs, least_start - 1, set()) is None


def test_a_workstation_runs_the_plan_with_no_transport(tmp_path, capsys):
    """`python -m experiments.plan run` on any machine: the start check, what is left in
    plan order (a kept policy kept), nothing packed; `--until` starts only what fits; the
    next run finds the plan done."""
    path = tmp_path / "plan.toml"
    write_queue(path, SWEEP.format(extra=', "eval_episodes=1"',
                                   lines='keep_policies = ["ee-space"]\nround_s = 120'))
    results, runs = tmp_path / "results", tmp_path / "runs"
    args = ["run", "--plan", str(path), "--results", str(results), "--runs", str(runs)]
    assert runner.main([*args, "--until", "100"]) == 0  # 120 s do not fit 100 - END_MARGIN_S
    assert "did: nothing that fitted" in capsys.readouterr().out
    assert runner.main(args) == 0
    out = capsys.readouterr().out
    assert "start check ok" in out and "reach1d ee-space finished" in out
    assert (results / "reach1d" / "cpu" / "ee-space.json").exists()
    assert (results.parent / "artifacts" / "policies" / "reach1d_cpu_ee-space"
            / "results.json").exists()
    assert not list(tmp_path.glob("**/*.tar.gz"))
    assert runner.main(args) == 0 and "the plan is done" in capsys.readouterr().out


def test_submitit_runs_a_two_item_plan_with_its_local_executor(tmp_path):
    """`python -m experiments.plan run --executor local`: each unit a job of submitit's
    local executor, two at once; both records land, both kept policies are kept, and the
    next run finds the plan done. `--until` with an executor is refused in one line."""
    import subprocess

    two = SWEEP.format(extra=', "eval_episodes=1"',
                       lines='keep_policies = ["ee-space"]\nround_s = 120')
    two += two.replace('id = "reach"', 'id = "reach-1"').replace('"ee-space"', '"1-ctrlr"')
    path = tmp_path / "plan.toml"
    write_queue(path, two)
    results, runs = tmp_path / "results", tmp_path / "runs"
    command = [sys.executable, "-m", "experiments.plan", "run", "--plan", str(path),
               "--results", str(results), "--runs", str(runs), "--executor", "local",
               "--parallel", "2"]
    run = lambda *extra: subprocess.run([*command, *extra], capture_output=True, text=True,
                                        cwd=plan_items.ROOT)
    first = run()
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.count(" is job ") == 2 and first.stdout.count("finished (job") == 2
    for method in ("ee-space", "1-ctrlr"):
        assert (results / "reach1d" / "cpu" / f"{method}.json").exists()
        assert (results.parent / "artifacts" / "policies" / f"reach1d_cpu_{method}"
                / "results.json").exists()
    assert "the plan is done" in run().stdout
    refused = run("--until", "60")
    assert refused.returncode == 2 and "--until paces units on this machine" in refused.stderr


def assert_kept_policy_acts_as_its_run(run, kept):
    """The kept policy's action distribution equals the run's at random inputs (an
    EE-Space Gaussian: the mean's network and the log std), and its value network is
    zero."""
    import jax
    import numpy as np

    from train.record import load_policy

    assert sorted(path.name for path in (kept / "checkpoints").iterdir()) == ["seed_0",
                                                                           "sha256.json"]
    agent, params, stats = load_policy(run)
    _, kept_params, kept_stats = load_policy(kept)
    assert np.array_equal(stats.mean, kept_stats.mean)
    inputs = jax.random.normal(jax.random.PRNGKey(0), (32, stats.mean.shape[0]))
    act = lambda p: jax.vmap(lambda x: agent.distribution(p, x, None)[0])(inputs)
    for ours, theirs in zip(jax.tree.leaves(act(kept_params)), jax.tree.leaves(act(params))):
        np.testing.assert_array_equal(ours, theirs)
    values = jax.vmap(lambda x: agent.distribution(kept_params, x, None)[1])(inputs)
    zeroed = [x for x, y in zip(jax.tree.leaves(kept_params), jax.tree.leaves(params))
              if not np.array_equal(x, y)]
    assert zeroed and all(not np.any(x) for x in zeroed) and not np.any(values)


UNSEEN = '''
[[item]]
id = "reach-unseen"
kind = "unseen"
task = "reach1d"
seeds = 2
set = ["num_envs=16", "num_minibatches=4", "total_env_steps=1024", "eval_episodes=2"]
unit_s = 60
why = "test"
'''


def test_an_unseen_item_trains_and_evaluates_in_one_unit_then_is_done(tmp_path):
    """An `unseen` item's one unit trains its 3-Exp-Features run and evaluates it on every
    bank variant of the task into `<results>/unseen/<id>.json`; then the item is done."""
    import subprocess

    import tasks

    items = write_queue(tmp_path / "q.toml", UNSEEN)
    results, runs = tmp_path / "results", tmp_path / "runs" / "sweep"
    state = plan_items.item_state(items[0], results, runs)
    assert state.status == "waiting to run" and len(state.units) == 1
    subprocess.run(state.units[0].command, check=True, capture_output=True)
    record = json.loads(plan_items.unseen_path(results, items[0]).read_text())
    assert set(record["variants"]) == set(tasks.spec("reach1d").bank_variants)
    assert record["run"]["config"]["method"] == "exp-features"
    assert {"per_split", "sampled"} <= set(record["variants"]["own"])  # mode and samples
    assert plan_items.item_state(items[0], results, runs).status == "done"


TRANSFER = '''
[[item]]
id = "fit-transfer"
kind = "transfer"
task = "blockfit"
episodes = 4
unit_s = 60
why = "test"
'''


@smoke
def test_a_trained_transfer_item_waits_for_its_kept_policy_then_runs_it(tmp_path):
    """A `transfer` item with a `policy` waits until that policy, trained on today's
    configurations, is kept under `<results>/policies/`; then its unit runs
    experiments.studies.transfer on it, without the
    `exclude`d shifts, into the record named after it."""
    from experiments.studies.transfer import SHIFTS, applicable_shifts, usable_shifts

    items = write_queue(tmp_path / "q.toml", TRANSFER + '''policy = "blockfit_gpu_exp-single"
exclude = ["native MuJoCo"]
''')
    results, runs = tmp_path / "results", tmp_path / "runs" / "sweep"
    state = plan_items.item_state(items[0], results, runs)
    assert state.status == "waiting" and "blockfit_gpu_exp-single" in state.detail
    policy = plan_items.policy_dir(results, "blockfit", "gpu", "exp-single")
    (policy / "checkpoints" / "seed_0").mkdir(parents=True)
    trained = {"config": {"task": "blockfit"}, "configurations": "other layouts' digest"}
    (policy / "results.json").write_text(json.dumps(trained))
    state = plan_items.item_state(items[0], results, runs)  # of other layouts: it waits
    assert state.status == "waiting" and "trained on other configurations" in state.detail
    trained["configurations"] = tasks.configuration_digest("blockfit")
    (policy / "results.json").write_text(json.dumps(trained))
    state = plan_items.item_state(items[0], results, runs)
    kept, _ = applicable_shifts(list(SHIFTS), usable_shifts("blockfit", {}),
                                 tasks.task_settings("blockfit"))
    record = results / "transfer" / "blockfit" / "gpu_exp-single.json"
    assert state.status == "waiting to run"
    assert plan_items.transfer_path(results, items[0]) == record
    assert state.units[0].command[2:] == (
        "experiments.studies.transfer", "--task", "blockfit", "--run", str(policy), "--episodes",
        "4", "--record", str(record), "--shifts", ",".join(k for k in kept if k != "native MuJoCo"))


def test_a_transfer_item_is_done_once_every_shift_the_task_feels_is_recorded(tmp_path):
    """A `transfer` item's unit runs experiments.studies.transfer on the task's scripted policy
    into `<results>/transfer/<task>/scripted.json`; the item is partial while a shift the
    task can feel is missing there (or the record has other episodes), then done."""
    from experiments.studies.transfer import SHIFTS, applicable_shifts, usable_shifts

    items = write_queue(tmp_path / "q.toml", TRANSFER)
    results, runs = tmp_path / "results", tmp_path / "runs" / "sweep"
    state = plan_items.item_state(items[0], results, runs)
    assert state.status == "waiting to run" and len(state.units) == 1
    command = state.units[0].command
    assert command[2:] == ("experiments.studies.transfer", "--task", "blockfit", "--episodes",
                           "4", "--record", str(plan_items.transfer_path(results, items[0])))
    kept, skipped = applicable_shifts(list(SHIFTS), usable_shifts("blockfit", {}),
                                      tasks.task_settings("blockfit"))
    assert "joint damping x2" in skipped and "nominal" in kept
    path = plan_items.transfer_path(results, items[0])
    assert path == results / "transfer" / "blockfit" / "scripted.json"
    path.parent.mkdir(parents=True)
    write = lambda names, episodes, layouts=tasks.configuration_digest("blockfit"): (
        path.write_text(json.dumps({"task": "blockfit", "configurations": layouts,
                                    "episodes": episodes,
                                    "shifts": {name: {} for name in names}})))
    write(kept, 4, "other layouts' digest")  # evaluated on other layouts: evaluated again
    assert plan_items.item_state(items[0], results, runs).status == "waiting to run"
    write(kept[:-1], 4)
    assert plan_items.item_state(items[0], results, runs).status == "partial"
    write(kept, 8)
    assert plan_items.item_state(items[0], results, runs).status == "waiting to run"
    write(kept, 4)
    assert plan_items.item_state(items[0], results, runs).status == "done"


@smoke
def test_a_measured_first_checkpoint_sizes_the_round(tmp_path):
    """Where a record of the task (same envs, same checkpoint interval) kept its compile
    figures, the round may start once its slowest process's start to its first training
    step (`ready_s`, else its cold compile of the start and segment programs) plus
    checkpoint_every of its seconds per update are left, not the item's estimate; a
    cut-off method's own checkpoint measures it first; with every update done, the final
    evaluation alone."""
    items = write_queue(tmp_path / "q.toml", SWEEP.format(
        extra="", lines="round_s = 400\ncheckpoint_s = 250\ncheckpoint_every = 1"))
    results, runs = tmp_path / "results", tmp_path / "runs"
    (config,) = plan_items.sweep_configs(items[0])
    made = {"config": {"num_envs": 4, "num_steps": 8, "total_env_steps": 64},
            "checkpoint_every": 1,
            "train_s": 20.0, "compiles": [
                {"device": "d", "programs": {"start": {"s": 30.0}, "segment": {"s": 50.0},
                                             "evaluation": {"s": 9.0}}},
                {"device": "d", "programs": {"start": {"s": 3.0}, "segment": {"s": 5.0}}}]}
    path = results / "reach1d" / "cpu" / "1-ctrlr.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(made))
    assert plan_items.next_unit(items, results, runs, 90, set()).item == "reach"  # 80 + 20 / 2
    assert plan_items.next_unit(items, results, runs, 89, set()) is None
    checkpoint = plan_items.resume_dir(results, "reach1d", "cpu", "ee-space")
    checkpoint.mkdir(parents=True)
    (checkpoint / "state.json").write_text(json.dumps({
        **made, "next_update": 1, "train_s": 100.0, "code": code_digest(),
        "revision": "abc"}))
    assert plan_items.next_unit(items, results, runs, 180, set()).item == "reach"  # 80 + 100
    assert plan_items.next_unit(items, results, runs, 179, set()) is None
    own = runs / "reach1d" / "cpu" / "ee-space" / "resume"  # this machine's run, further on
    own.mkdir(parents=True)
    (own / "state.json").write_text(json.dumps({
        **made, "next_update": 2, "train_s": 20.0, "code": code_digest(), "revision": "abc"}))
    # every update done: the final evaluation's compile (9) and its env steps, mode and
    # samples, at 10 s per update's 32 env steps
    settings = json.dumps(config.task_settings, sort_keys=True)
    env, _ = plan_items.abstract_reset("reach1d", settings)
    evaluation = 9.0 + 10.0 * (2 * len(evaluation_ids(env)) * config.eval_episodes
                               * env.episode_length) / 32
    assert plan_items.next_unit(items, results, runs, evaluation + 0.1, set()).item == "reach"
    assert plan_items.next_unit(items, results, runs, evaluation - 0.1, set()) is None
    assert "ee-space at update 2 of" in plan_items.item_state(items[0], results, runs).detail
    # a process that kept its start-up (`ready_s`: 95 s to its first step, of which 80 s
    # compiling): its 15 s besides compiling come first
    (own / "state.json").write_text(json.dumps({
        **made, "compiles": [{**made["compiles"][0], "ready_s": 95.0}], "next_update": 2,
        "train_s": 20.0, "code": code_digest(), "revision": "abc"}))
    assert plan_items.next_unit(items, results, runs, evaluation + 15.1, set()).item == "reach"
    assert plan_items.next_unit(items, results, runs, evaluation + 14.9, set()) is None
    own.joinpath("state.json").write_text(json.dumps({
        **made, "compiles": [{**made["compiles"][0], "ready_s": 95.0}], "next_update": 1,
        "train_s": 20.0, "code": code_digest(), "revision": "abc"}))
    assert plan_items.next_unit(items, results, runs, 115.1, set()).item == "reach"  # 95 + 20
    assert plan_items.next_unit(items, results, runs, 114.9, set()) is None
