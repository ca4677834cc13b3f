"""python -m experiments.sweep --task blockfit [--methods ee-space,exp-single] [--seeds 8]
[--preset cpu|gpu] [--set key=value ...] [--results DIR] [--runs DIR]

Trains every method (default: all seven) on one task, each method's seeds in one program
(`train.run.run`), and writes one record per (task, method) to
`DIR/<task>/<preset>/<method>.json` (default DIR: experiments/results). It resumes: a method
whose record exists with the same config is skipped, so an interrupted sweep (Ctrl-C or a
killed process) starts again at the first unfinished method and never recomputes or loses
a finished one; records are written atomically. Checkpoints and tensorboard scalars go to
`runs/sweep/<task>/<preset>/<method>/`. `make report` reads the records.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from train.__main__ import add_run_arguments, parse_overrides, start
from train.config import METHODS, ConfigError, TrainConfig, make_config
from train.envs import task_config

RESULTS_DIR = Path(__file__).resolve().parent / "results"
DISPLAY_ONLY_KEYS = ("progress_lines",)  # config keys that change no number of a run


def record_path(results_dir: Path, config: TrainConfig, preset: str) -> Path:
    """Where the record of `config`'s (task, method) lives."""
    return Path(results_dir) / config.task / preset / f"{config.method}.json"


def plan(task: str, methods: list[str], seeds: int, preset: str,
         overrides: dict[str, str]) -> list[TrainConfig]:
    """One config per method, every one checked before anything compiles."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"unknown method {unknown[0]!r}; expected some of {', '.join(METHODS)}")
    return [make_config(task, method, preset, overrides, seeds=seeds) for method in methods]


def finished(config: TrainConfig, path: Path) -> bool:
    """Whether `path` already holds `config`'s record. A record made with another config
    is an error, not something to overwrite: the user chooses to delete it or move on."""
    if not path.exists():
        return False
    record = json.loads(path.read_text())
    changed = {k: (record["config"].get(k), v) for k, v in dataclasses.asdict(config).items()
               if record["config"].get(k) != v and k not in DISPLAY_ONLY_KEYS}
    if "task_config" in record:  # a record older than task configs holds its TrainConfig alone
        changed.update({f"task's {k}": (record["task_config"].get(k), v)
                        for k, v in task_config(config.task).items()
                        if record["task_config"].get(k) != v})
    if changed:
        details = ", ".join(f"{k} {old!r} there, {new!r} now" for k, (old, new) in changed.items())
        raise ConfigError(f"{path} was made with another config ({details}); delete it or "
                          f"pass --results elsewhere")
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.sweep",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--methods", default=",".join(METHODS),
                        help="comma-separated; default all: " + ",".join(METHODS))
    parser.add_argument("--results", type=Path, default=RESULTS_DIR)
    parser.add_argument("--runs", type=Path, default=Path("runs") / "sweep")
    add_run_arguments(parser)  # --seeds, --preset, --set (for every method), --distributed
    args = parser.parse_args(argv)
    try:
        preset = start(args)
        configs = plan(args.task, [m for m in args.methods.split(",") if m], args.seeds,
                       preset, parse_overrides(args.overrides))
        todo = [c for c in configs if not finished(c, record_path(args.results, c, preset))]
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    import jax

    import objctrl
    from train.run import run, write_json_atomic

    objctrl.enable_compilation_cache()
    if preset == "cpu":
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
        results = run(config, args.runs / config.task / preset / config.method)
        if jax.process_index() == 0:
            write_json_atomic(record_path(args.results, config, preset), results)
        durations.append(time.perf_counter() - began)
        summary = ", ".join(f"{split} {s['mean']:.3f}"
                            for split, s in results["final"]["per_split"].items())
        left = sum(durations) / len(durations) * (len(todo) - index)
        print(f"[{index}/{len(todo)}] {config.method} done in {durations[-1]:.0f} s: {summary}; "
              f"about {left / 60:.0f} min left", flush=True)
    print(f"sweep of {args.task} complete: {len(configs)} methods in "
          f"{args.results / args.task / preset}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
