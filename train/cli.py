"""The command line `python -m train --task blockfit --method exp-single --seeds 8
[--preset cpu|gpu] [--set key=value ...] [--out DIR] [--resume]

Trains every seed in one program and writes DIR (default runs/<task>/<method>): see
train/run.py. With `--checkpoint-every N` the run checkpoints every N updates (the same
run in segments), and `--resume` continues an interrupted one from DIR. Bad input gives a
one-line error before anything compiles.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import tasks
from train.config import (METHODS, PRESETS, ConfigError, check_checkpoint_every,
                          check_task_settings, make_config, typed_task_settings)
from train.integrity import CheckpointError


def entry_parser(module: str, doc: str) -> argparse.ArgumentParser:
    """The parser of every entry point, `python -m MODULE` (pass `__spec__.name`), its
    description the first paragraph of the module's docstring `doc`."""
    return argparse.ArgumentParser(prog=f"python -m {module}",
                                   description=doc.strip().split("\n\n")[0])


def add_task_argument(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """`--task`: a registered task or package.module:factory; required unless `default`."""
    parser.add_argument("--task", default=default, required=default is None,
                        help=f"{', '.join(tasks.names())}, or package.module:factory")


def add_task_arguments(parser: argparse.ArgumentParser, settings: str,
                       default: str | None = None) -> None:
    """`--task` (`add_task_argument`) and `--set KEY=VALUE` of the task's config, which
    `settings` describes (`experiment_task_settings` reads them)."""
    add_task_argument(parser, default)
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help=settings)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options `python -m train` and `python -m experiments.tables.sweep` share."""
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--preset", choices=sorted(PRESETS),
                        help="device sizes; default gpu when a GPU is present, else cpu")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a config key")
    parser.add_argument("--distributed", action="store_true",
                        help="one host of a multi-host run (jax.distributed.initialize)")
    parser.add_argument("--checkpoint-every", type=int, default=0, metavar="N",
                        help="train in segments of N updates, checkpointing after each, so "
                             "that an interrupted run resumes (the same run as in one piece; "
                             "default 0: one program)")


def join_and_pick_preset(args: argparse.Namespace) -> str:
    """Join the multi-host run if `--distributed` (before JAX computes anything); the
    preset: the one asked for, else gpu when JAX sees a GPU, else cpu."""
    if args.distributed:
        from train.run import init_distributed

        init_distributed()
    return args.preset or ("gpu" if has_gpu() else "cpu")


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    overrides = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects key=value, got {pair!r}")
        overrides[key] = value
    return overrides


def experiment_task_settings(parser: argparse.ArgumentParser, task: str, pairs: list[str],
                             base: dict | None = None) -> dict:
    """An experiment's task settings: `base`, then its `--set KEY=VALUE` `pairs`, each read
    as its field's type of `task`'s config and checked by it, or the parser's one-line
    error; then the compilation cache is on, for the programs the experiment compiles."""
    from train.compilation_cache import enable_compilation_cache

    try:
        settings = {**(base or {}), **typed_task_settings(task, parse_overrides(pairs))}
        check_task_settings(task, settings)
    except (ConfigError, ValueError) as error:
        parser.error(str(error))
    enable_compilation_cache()
    return settings


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser("train", "Train one method on one task, every seed in one program.")
    add_task_argument(parser)
    parser.add_argument("--method", required=True, help=", ".join(METHODS))
    parser.add_argument("--out", type=Path)
    parser.add_argument("--resume", action="store_true",
                        help="continue from DIR's checkpoint (with --checkpoint-every)")
    add_run_arguments(parser)
    args = parser.parse_args(argv)
    try:
        preset = join_and_pick_preset(args)
        config = make_config(args.task, args.method, preset, parse_overrides(args.overrides),
                             seeds=args.seeds)
        check_checkpoint_every(args.checkpoint_every, config)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    from train.compilation_cache import enable_compilation_cache
    from train.run import run

    enable_compilation_cache()
    out = args.out or Path("runs") / config.task / config.method
    print(f"training {config.task} {config.method}: {config.seeds} seeds x {config.num_envs} envs, "
          f"{config.num_updates} updates of {config.env_steps_per_update:,} env steps "
          f"(preset {preset}); writing {out}", flush=True)
    if args.resume and not args.checkpoint_every:
        print("error: --resume needs a run that checkpoints: --checkpoint-every N",
              file=sys.stderr)
        return 2
    try:
        results = run(config, out, resume=args.resume, checkpoint_every=args.checkpoint_every)
    except CheckpointError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    score = "success" if results["has_success"] else "return"  # an env without success
    key = "" if results["has_success"] else "_return"
    mode = results[f"final{key}"]["per_split"]
    for split, summary in results[f"final_sampled{key}"]["per_split"].items():
        print(f"{split}: {score} {summary['mean']:.3f} (sd {summary['std']:.3f}) of the "
              f"policy's samples, {mode[split]['mean']:.3f} of its mode")
    print("(the samples act as the policy trained, drawing each action from it, as the "
          "paper's evaluation did; the mode takes its likeliest action every step, and "
          "differs where the policy still spreads its choice)")
    print(f"compile {results['compile_s']} s, train {results['train_s']} s, "
          f"{results['env_steps_per_s']:,.0f} env steps/s on {results['device']}")
    print(f"wrote {out}: results.json, checkpoints/, tensorboard/")
    return 0


def has_gpu() -> bool:
    import jax

    return jax.default_backend() == "gpu"

