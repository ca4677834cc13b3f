"""`make sweep` (experiments/tables/sweep.py): a sweep killed midway resumes without recomputing
what finished, and ends with the records an uninterrupted sweep writes."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tasks
from experiments import EVIDENCE
from experiments.tables.sweep import VARIANTS, finished, plan, variant_settings
from experiments.tables.sweep import main as sweep
from tasks import task_settings
from train.config import METHODS, ConfigError, make_config

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--task", "reach1d", "--methods", "ee-space,exp-single", "--seeds", "2",
        "--preset", "cpu", "--set", "total_env_steps=1600"]


def start_sweep(results: Path, runs: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "experiments.tables.sweep", *ARGS,
                             "--results", str(results), "--runs", str(runs)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_killed_sweep_resumes_and_matches_an_uninterrupted_one(tmp_path, capsys):
    interrupted, reference = tmp_path / "interrupted", tmp_path / "reference"
    first = interrupted / "reach1d" / "cpu" / "ee-space.json"
    second = first.with_name("exp-single.json")
    process = start_sweep(interrupted, tmp_path / "runs")
    while not first.exists():
        assert process.poll() is None, "the sweep ended before its first record"
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not second.exists()
    assert not [p for p in first.parent.iterdir() if p.name.startswith(".")]  # no temp left
    written, mtime = first.read_bytes(), first.stat().st_mtime_ns

    assert sweep([*ARGS, "--results", str(interrupted), "--runs", str(tmp_path / "runs")]) == 0
    assert "already finished, skipped: ee-space" in capsys.readouterr().out
    assert first.read_bytes() == written and first.stat().st_mtime_ns == mtime

    assert sweep([*ARGS, "--results", str(reference), "--runs", str(tmp_path / "ref-runs")]) == 0
    for method in ("ee-space", "exp-single"):
        got, want = (json.loads((d / "reach1d" / "cpu" / f"{method}.json").read_text())
                     for d in (interrupted, reference))
        assert got["config"] == want["config"] and got["revision"] == want["revision"]
        assert got["final"] == want["final"] and got["curves"] == want["curves"]
        assert got["env_steps_per_s"] > 0 and got["device"]


def test_a_sweep_without_results_writes_under_runs_not_the_committed_records(
        tmp_path, monkeypatch):
    """Without --results a sweep writes to runs/results/ of its working directory: a
    committed record in experiments/results/ can neither stop it nor be overwritten."""
    monkeypatch.chdir(tmp_path)
    assert sweep(["--task", "reach1d", "--methods", "ee-space", "--seeds", "1",
                  "--preset", "cpu", "--set", "total_env_steps=800"]) == 0
    assert (tmp_path / "runs" / "results" / "reach1d" / "cpu" / "ee-space.json").exists()
    assert not (EVIDENCE / "reach1d").exists()


def test_a_record_made_with_another_config_is_a_one_line_error(tmp_path, capsys):
    record = tmp_path / "reach1d" / "cpu" / "ee-space.json"
    record.parent.mkdir(parents=True)
    record.write_text(json.dumps({"config": {"task": "reach1d", "method": "ee-space",
                                             "seeds": 3}, "revision": "0" * 40,
                                  "task_config": {}}))
    assert sweep([*ARGS, "--methods", "ee-space", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {record} was made with another config") and "\n" not in err
    assert "seeds 3 there, 2 now" in err
    assert sweep([*ARGS, "--methods", "ee-space,warp-drive", "--results", str(tmp_path)]) == 2
    assert "unknown method 'warp-drive'" in capsys.readouterr().err
    assert os.listdir(record.parent) == ["ee-space.json"]


def test_a_record_without_revision_runs_again_and_an_unreadable_one_is_an_error(tmp_path):
    config = make_config("reach1d", "ee-space", "cpu", seeds=2)
    record = tmp_path / "ee-space.json"
    whole = {"config": dataclasses.asdict(config), "task_config": {}}
    record.write_text(json.dumps(whole))
    assert not finished(config, record)  # no revision: cannot be told from other code
    record.write_text(json.dumps({**whole, "revision": "abc"}))
    assert finished(config, record)
    older = {k: v for k, v in whole["config"].items() if k != "repeat_penalty"}
    record.write_text(json.dumps({**whole, "config": older, "revision": "abc"}))
    assert finished(config, record)  # a setting newer than the record, at its default
    record.write_text(json.dumps({**whole, "revision": "abc"})[:60])
    with pytest.raises(ConfigError, match=f"{record} is not a readable record"):
        finished(config, record)


def test_a_record_made_with_other_task_physics_is_an_error(tmp_path):
    """The record keeps its task's config (solver settings included): a record of Block
    Push made at 8 solver iterations does not pass for one at the task's 12."""
    config = make_config("blockpush", "ee-space", "cpu", seeds=2)
    record = tmp_path / "ee-space.json"
    physics = task_settings("blockpush")
    layouts = tasks.configuration_digest("blockpush")
    assert physics["solver_iterations"] == 12
    record.write_text(json.dumps({"config": dataclasses.asdict(config),
                                  "task_config": {**physics, "solver_iterations": 8},
                                  "revision": "abc", "configurations": layouts}))
    with pytest.raises(ConfigError, match="task's solver_iterations 8 there, 12 now"):
        finished(config, record)
    record.write_text(json.dumps({"config": dataclasses.asdict(config), "task_config": physics,
                                  "revision": "abc", "configurations": layouts}))
    assert finished(config, record)
    ablation = make_config("blockpush", "ee-space", "cpu", {"task.control_steps": "80"}, seeds=2)
    with pytest.raises(ConfigError, match="control_steps 10 there, 80 now"):
        finished(ablation, record)  # a record of the task's defaults is not the ablation's
    older = {k: v for k, v in physics.items() if k != "wall_edit"}
    record.write_text(json.dumps({"config": dataclasses.asdict(config), "task_config": older,
                                  "revision": "abc", "configurations": layouts}))
    assert finished(config, record)  # a task setting newer than the record, at its default
    edited = make_config("blockpush", "ee-space", "cpu", {"task.wall_edit": "split-last-wall"},
                         seeds=2)
    with pytest.raises(ConfigError, match="wall_edit '' there, 'split-last-wall' now"):
        finished(edited, record)


def test_a_record_made_on_other_layouts_is_trained_again(tmp_path, capsys):
    """A record whose configuration digest is not today's (one made on other wall layouts,
    or before records kept the digest) is stale: the sweep trains it again."""
    config = make_config("blockfit", "ee-space", "cpu", seeds=2)
    record = tmp_path / "ee-space.json"
    whole = {"config": dataclasses.asdict(config), "task_config": task_settings("blockfit"),
             "revision": "abc"}
    for stale in ({}, {"configurations": "0" * 64}):
        record.write_text(json.dumps({**whole, **stale}))
        assert not finished(config, record)
        assert "made on other configurations of blockfit" in capsys.readouterr().out
    record.write_text(json.dumps({**whole,
                                  "configurations": tasks.configuration_digest("blockfit")}))
    assert finished(config, record)


@pytest.mark.parametrize("variant", ["paper-horizon", "t80"])
def test_every_generalisation_variant_is_a_valid_block_fit_config_for_every_method(variant):
    """Both generalisation variants run 1200 control steps an episode (appendix E.1's
    T x T_MDP) on the GPU preset, one episode per rollout, for all seven methods."""
    for config in plan("blockfit", list(METHODS), 8, "gpu", VARIANTS[variant]):
        settings = task_settings("blockfit", **config.task_settings)
        assert settings["control_steps"] * settings["episode_length"] == 1200
        assert config.num_steps == settings["episode_length"]


def test_budget_variant_gives_every_method_of_a_task_the_same_run():
    """The CPU-budget comparison is fair: per task, the seven methods' configs differ in
    the method alone (seeds, env steps, learning settings, task settings all equal)."""
    budgeted = [task for task in tasks.names() if "budget" in tasks.spec(task).variants]
    assert {"blockfit", "door"} <= set(budgeted)
    for task in budgeted:
        configs = plan(task, list(METHODS), 8, "cpu", variant_settings(task, "budget"))
        rest = [{k: v for k, v in dataclasses.asdict(c).items() if k != "method"} for c in configs]
        assert all(r == rest[0] for r in rest), task
        assert configs[0].seeds >= 3
    with pytest.raises(ConfigError, match="defines no 'budget' variant"):
        variant_settings("reach1d", "budget")


def test_a_sweep_as_local_jobs_writes_the_records_a_sequential_sweep_writes(tmp_path):
    """`make sweep EXECUTOR=local` (`--executor local`, SLURM's the same through
    submitit): each method a job, two at once; the records equal a sequential sweep's."""
    small = [*ARGS[:-1], "total_env_steps=800"]
    jobs, reference = tmp_path / "jobs", tmp_path / "reference"
    done = subprocess.run([sys.executable, "-m", "experiments.tables.sweep", *small,
                           "--results", str(jobs), "--runs", str(tmp_path / "runs"),
                           "--executor", "local", "--jobs", "2"], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count(" is job ") == 2 and "2 of 2 methods trained as local jobs" in done.stdout
    assert sweep([*small, "--results", str(reference), "--runs", str(tmp_path / "ref")]) == 0
    for method in ("ee-space", "exp-single"):
        got, want = (json.loads((d / "reach1d" / "cpu" / f"{method}.json").read_text())
                     for d in (jobs, reference))
        assert got["config"] == want["config"] and got["final"] == want["final"]
        assert got["curves"] == want["curves"]


@pytest.mark.smoke
def test_records_carry_their_schema_and_a_newer_one_is_refused_in_one_line(tmp_path, capsys):
    """Every record is written with this code's `RECORD_SCHEMA` first (a record without
    one reads as schema 0, the layout before versions); a record of a newer schema stops
    the sweep and the report in one line, before anything trains, and stays as it was."""
    from experiments.tables import report
    from train.record import RECORD_SCHEMA, read_record, write_record

    written = tmp_path / "a.json"
    write_record(written, {"schema": 0, "revision": "r"})
    assert list(read_record(written)) == ["schema", "revision"]
    assert read_record(written)["schema"] == RECORD_SCHEMA
    record = tmp_path / "reach1d" / "cpu" / "ee-space.json"
    record.parent.mkdir(parents=True)
    record.write_text(json.dumps({"schema": RECORD_SCHEMA + 1, "revision": "f" * 40}))
    assert sweep([*ARGS, "--methods", "ee-space", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {record} is a record of schema {RECORD_SCHEMA + 1}")
    assert "\n" not in err and f"revision {'f' * 40}" in err
    assert report.main(["--results", str(tmp_path), "--preset", "cpu",
                        "--out", str(tmp_path / "report")]) == 2
    assert "newer than this code's" in capsys.readouterr().err
    assert json.loads(record.read_text())["schema"] == RECORD_SCHEMA + 1
