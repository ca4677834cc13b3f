"""python -m experiments.tables.sweep --task blockfit [--methods ee-space,exp-single]
[--seeds 8] [--preset cpu|gpu] [--set key=value ...] [--variant NAME] [--results DIR]
[--runs DIR] [--jobs N] [--checkpoint-every N]

Trains every method (default: all seven) on one task, each method's seeds in one program
(`train.run.run`), and writes one record per (task, method) to
`DIR/<task>/<preset>/<method>.json` (default DIR: runs/results; the committed records,
which `make report` reads, are experiments/results). It resumes: a method
whose record exists with the same config is skipped, so an interrupted sweep (Ctrl-C or a
killed process) starts again at the first unfinished method and never recomputes or loses
a finished one; records are written atomically. With `--checkpoint-every N` each method
trains in segments of N updates and resumes inside the run from its last checkpoint.
With `--jobs N`, N methods train at once, each in its own process on the same device.
`--variant NAME` applies one of `VARIANTS` to every method and records under
`<task>/<preset>_<variant>/`. Checkpoints and tensorboard scalars go to
`runs/sweep/<task>/<group>/<method>/` (group: the preset or preset_variant). `make report`
reads the committed records; `python -m experiments.tables.report --results runs/results
--out runs/report` reads these.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse
import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from experiments import EVIDENCE, WORK_RESULTS
from experiments.executors import EXECUTORS
from train.cli import (add_run_arguments, add_task_argument, entry_parser, join_and_pick_preset,
                       parse_overrides)
from train.config import (METHODS, ConfigError, TrainConfig, check_checkpoint_every,
                          make_config, of_todays_configurations, task_spec)
from tasks import shifts, task_settings

DISPLAY_ONLY_KEYS = ("progress_lines",)  # config keys that change no number of a run
# Named changes of every method's config (`--variant`), as --set texts; a variant's records
# live beside the preset's, under <task>/<preset>_<variant>/. They ask the block tables'
# generalisation question: does EE-Space fall behind the object-centric methods on
# test-large at the paper's horizon and budget (appendix E.1: T x T_MDP = 1200 control
# steps, about 10M env steps; one rollout is one 120-step episode), or at its T = 80,
# T_MDP = 15 ablation (the budget of the GPU preset's 15-step episodes cut to 300k)?
# The `budget` variant (with --preset cpu: records under <task>/cpu_budget/) is each task's
# own (tasks.TaskSpec.variants): every method with the same seeds, env steps and learning
# settings, sized so that one method trains in well under an hour on 2 CPU cores.
# Variants that each task defines for itself; `budget-blind` (the walls out of the
# observation) and `budget-blind-hiding` (and controllers hidden in training) train the
# 3-Exp-Features policies that experiments.studies.unseen_controllers evaluates on other banks;
# `budget-randomised` trains over the shifts' training ranges, for experiments.studies.transfer;
# `long` trains on a GPU preset for longer (Hex-Screw's from its start without a curriculum);
# `stiff-handle` gives Door's lever a return spring twice as stiff.
TASK_VARIANTS = ("budget", "budget-blind", "budget-blind-hiding", "budget-randomised", "long",
                 "stiff-handle")
VARIANTS = {
    "paper-horizon": {"task.episode_length": "120", "num_steps": "120",
                      "total_env_steps": "10080000"},
    "t80": {"task.control_steps": "80", "task.episode_length": "15", "num_steps": "15",
            "total_env_steps": "300000"},
    **{name: {} for name in TASK_VARIANTS},  # each task's own settings
    "randomised": {"task.randomize": shifts.TRAINING},
    # half the training episodes from a task's reverse curriculum of starts nearer the goal
    # (Hex-Screw's `curriculum_share`), evaluated from the task's own start
    "curriculum": {"task.curriculum_share": "0.5"},
    "curriculum-randomised": {"task.curriculum_share": "0.5", "task.randomize": shifts.TRAINING},
}


def variant_settings(task: str, variant: str | None) -> dict[str, str]:
    """The --set texts of `variant` for `task`: the generic ones, then the task's own, a
    `task.randomize` of `tasks.shifts.TRAINING` written out as the ranges it stands for;
    a ConfigError for a per-task variant the task does not define."""
    if variant is None:
        return {}
    own = task_spec(task).variants.get(variant)
    if own is None and variant in TASK_VARIANTS:
        raise ConfigError(f"task {task!r} defines no {variant!r} variant "
                          f"(tasks.TaskSpec.variants)")
    settings = {**VARIANTS[variant], **(own or {})}
    if settings.get("task.randomize") == shifts.TRAINING:
        from experiments.studies.transfer import usable_shifts

        settings["task.randomize"] = shifts.training_randomization(usable_shifts(task, {}))
    return settings


def record_group(preset: str, variant: str | None) -> str:
    """The folder of a sweep's records under <task>/: the preset, or preset_variant."""
    return preset if variant is None else f"{preset}_{variant}"


def record_path(results_dir: Path, config: TrainConfig, group: str) -> Path:
    """Where the record of `config`'s (task, method) lives in record group `group`."""
    return Path(results_dir) / config.task / group / f"{config.method}.json"


def plan(task: str, methods: list[str], seeds: int, preset: str,
         overrides: dict[str, str]) -> list[TrainConfig]:
    """One config per method, every one checked before anything compiles."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"unknown method {unknown[0]!r}; expected some of {', '.join(METHODS)}")
    return [make_config(task, method, preset, overrides, seeds=seeds) for method in methods]


def finished(config: TrainConfig, path: Path) -> bool:
    """Whether `path` already holds `config`'s record. A record that names no code
    revision or no task config cannot be told from a run of other code or physics, and one
    made on other configurations (`of_todays_configurations`: other wall layouts or
    starts) is stale: neither is finished, and each is trained again. A record made with
    another config is an error, not something to overwrite: the user chooses to delete it
    or move on. A setting newer than the record (a TrainConfig key or a task setting)
    counts as recorded at its default."""
    from train.record import RecordError, read_record

    if not path.exists():
        return False
    try:
        record = read_record(path)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path} is not a readable record ({error}); delete it to train "
                          f"that method again") from None
    except RecordError as error:
        raise ConfigError(str(error)) from None
    if "revision" not in record or "task_config" not in record:
        print(f"{path} names no code revision or task config: training it again", flush=True)
        return False
    if not of_todays_configurations(record):
        print(f"{path} was made on other configurations of {config.task} (its "
              f"configuration digest differs): training it again", flush=True)
        return False
    defaults = {f.name: f.default_factory() if f.default_factory is not dataclasses.MISSING
                else f.default for f in dataclasses.fields(TrainConfig)}
    recorded = {**defaults, **record["config"]}  # a key newer than the record: its default
    changed = {k: (recorded.get(k), v) for k, v in dataclasses.asdict(config).items()
               if recorded.get(k) != v and k not in DISPLAY_ONLY_KEYS}
    task_defaults = task_settings(config.task)
    recorded_task = {**task_defaults, **record["task_config"]}
    changed.update({f"task's {k}": (recorded_task.get(k), v)
                    for k, v in task_settings(config.task, **config.task_settings).items()
                    if recorded_task.get(k) != v})
    if changed:
        details = ", ".join(f"{k} {old!r} there, {new!r} now" for k, (old, new) in changed.items())
        raise ConfigError(f"{path} was made with another config ({details}); delete it or "
                          f"pass --results elsewhere")
    return True


def method_command(args: argparse.Namespace, preset: str, method: str) -> list[str]:
    """The command of this sweep for `method` alone (its own process, or its own job)."""
    return [sys.executable, "-m", "experiments.tables.sweep", "--task", args.task, "--methods",
            method, "--seeds", str(args.seeds), "--preset", preset, "--results",
            str(args.results), "--runs", str(args.runs),
            *(f"--set={pair}" for pair in args.overrides),
            *([f"--variant={args.variant}"] if args.variant else []),
            *([f"--checkpoint-every={args.checkpoint_every}"] if args.checkpoint_every else [])]


def run_as_jobs(args: argparse.Namespace, preset: str, methods: list[str]) -> int:
    """Train `methods` as jobs of submitit's `args.executor` (`experiments.executors`),
    `args.jobs` at once; each writes its own record. Returns the number that failed."""
    from experiments.executors import parse_slurm, run_commands, submitit_executor

    executor = submitit_executor(args.executor, args.runs / "submitit", parse_slurm(args.slurm))
    did = run_commands(executor, [(method, method_command(args, preset, method))
                                  for method in methods],
                       lambda text: print(f"sweep of {args.task}: {text}", flush=True),
                       args.jobs)
    return sum(not phrase.endswith(" finished") for phrase in did)


# Concurrent runs' JAX preallocation, all of them together, as a share of the GPU's
# memory (ours): the rest is left to what allocates beside JAX, MuJoCo Warp's own memory
# pool, which no JAX setting bounds. The bench's env programs peaked under 1 GiB of JAX
# memory at 4096 envs, and a Hex-Screw GPU batch's env states are 354 MB.
JAX_MEMORY_SHARE = 0.6


def run_concurrently(args: argparse.Namespace, preset: str, methods: list[str],
                     environment: dict) -> int:
    """Train `methods` at once, `args.jobs` at a time, each in its own process of this
    sweep on the same device, under `environment` (compiling in parallel on the host's
    cores; JAX's share of GPU memory, JAX_MEMORY_SHARE, split evenly). Each writes its own
    record, so the sweep resumes as a sequential one does. Returns the number of methods
    that failed."""
    jobs = min(args.jobs, len(methods))
    env = {**environment, "XLA_PYTHON_CLIENT_MEM_FRACTION": f"{JAX_MEMORY_SHARE / jobs:.3f}"}
    pending, running, failed = list(methods), {}, []
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a `timeout` ends them all
    try:
        _schedule(pending, running, failed, jobs, launch=lambda method: subprocess.Popen(
            [*method_command(args, preset, method), f"--concurrent={jobs}"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    finally:
        for process, _ in running.values():
            process.terminate()
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr, flush=True)
    return len(failed)


def _schedule(pending: list, running: dict, failed: list, jobs: int, launch) -> None:
    """Run `launch(method)` for every pending method, `jobs` at a time, relaying each
    process's output line by line behind its method's name."""

    def relay(method: str, process: subprocess.Popen) -> None:
        for line in process.stdout:
            print(f"[{method}] {line}", end="", flush=True)

    while pending or running:
        while pending and len(running) < jobs:
            method = pending.pop(0)
            process = launch(method)
            thread = threading.Thread(target=relay, args=(method, process), daemon=True)
            thread.start()
            running[method] = (process, thread)
        time.sleep(0.5)
        for method, (process, thread) in list(running.items()):
            if process.poll() is not None:
                thread.join()
                del running[method]
                if process.returncode:
                    failed.append(method)


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    add_task_argument(parser)
    parser.add_argument("--methods", default=",".join(METHODS),
                        help="comma-separated; default all: " + ",".join(METHODS))
    parser.add_argument("--results", type=Path, default=WORK_RESULTS,
                        help=f"where records go (default {WORK_RESULTS}; the committed "
                             f"ones: {EVIDENCE.relative_to(EVIDENCE.parents[1])})")
    parser.add_argument("--runs", type=Path, default=Path("runs") / "sweep")
    parser.add_argument("--jobs", type=int, default=1,
                        help="methods trained at once, each in its own process (default 1)")
    parser.add_argument("--variant", choices=sorted(VARIANTS),
                        help="a named change of every method's config (VARIANTS), recorded "
                             "under <task>/<preset>_<variant>/")
    parser.add_argument("--executor", choices=EXECUTORS,
                        help="train each method as a job of submitit's executor (local "
                             "processes, or the SLURM queue: one GPU a job), --jobs at once")
    parser.add_argument("--slurm", action="append", default=[], metavar="KEY=VALUE",
                        help="with --executor slurm: a parameter of the jobs (partition=gpu, "
                             "timeout_min=600, ...)")
    parser.add_argument("--concurrent", type=int, default=1, help=argparse.SUPPRESS)
    add_run_arguments(parser)  # --seeds, --preset, --set (for every method), --distributed
    args = parser.parse_args(argv)
    environment = dict(os.environ)  # the jobs' own
    if args.jobs > 1:  # this process only schedules: it must not take the memory they share
        os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    try:
        preset = join_and_pick_preset(args)
        group = record_group(preset, args.variant)
        overrides = {**variant_settings(args.task, args.variant),
                     **parse_overrides(args.overrides)}
        configs = plan(args.task, [m for m in args.methods.split(",") if m], args.seeds,
                       preset, overrides)
        for config in configs:
            check_checkpoint_every(args.checkpoint_every, config)
        todo = [c for c in configs if not finished(c, record_path(args.results, c, group))]
        if args.jobs < 1:
            raise ConfigError(f"--jobs must be at least 1, not {args.jobs}")
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    began = time.perf_counter()
    if args.executor and todo:
        failures = run_as_jobs(args, preset, [c.method for c in todo])
        print(f"sweep of {args.task}: {len(todo) - failures} of {len(todo)} methods trained "
              f"as {args.executor} jobs in {time.perf_counter() - began:.0f} s; records in "
              f"{args.results / args.task / group}", flush=True)
        return 1 if failures else 0
    if args.jobs > 1 and len(todo) > 1:
        failures = run_concurrently(args, preset, [c.method for c in todo], environment)
        print(f"sweep of {args.task}: {len(todo) - failures} of {len(todo)} methods trained "
              f"{min(args.jobs, len(todo))} at a time in {time.perf_counter() - began:.0f} s; "
              f"records in {args.results / args.task / group}", flush=True)
        return 1 if failures else 0
    import jax

    from train.compilation_cache import enable_compilation_cache
    from train.integrity import CheckpointError
    from train.record import write_record
    from train.run import run

    enable_compilation_cache()
    if preset == "cpu" and args.variant is None:
        print(f"cpu preset: a small smoke version of the sweep ({configs[0].num_envs} envs x "
              f"{configs[0].num_updates * configs[0].env_steps_per_update:,} env steps per seed),"
              f" not the paper's training budget", flush=True)
    done = [c.method for c in configs if c not in todo]
    if done:
        print(f"already finished, skipped: {', '.join(done)}", flush=True)
    durations = []
    for index, config in enumerate(todo, 1):
        print(f"[{index}/{len(todo)}] {config.task} {config.method}: {config.seeds} seeds x "
              f"{config.num_envs} envs, {config.num_updates} updates", flush=True)
        began = time.perf_counter()
        try:
            results = run(config, args.runs / config.task / group / config.method, resume=True,
                          checkpoint_every=args.checkpoint_every)
        except CheckpointError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        results["concurrent_runs"] = args.concurrent  # runs sharing the device with this one
        if jax.process_index() == 0:
            write_record(record_path(args.results, config, group), results)
        durations.append(time.perf_counter() - began)
        summary = ", ".join(f"{split} {s['mean']:.3f}"
                            for split, s in results["final"]["per_split"].items())
        left = sum(durations) / len(durations) * (len(todo) - index)
        print(f"[{index}/{len(todo)}] {config.method} done in {durations[-1]:.0f} s: {summary}; "
              f"about {left / 60:.0f} min left", flush=True)
    print(f"sweep of {args.task} complete: {len(configs)} methods in "
          f"{args.results / args.task / group} ({time.perf_counter() - began:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
