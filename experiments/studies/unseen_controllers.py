"""`python -m experiments.studies.unseen_controllers --run RUN [--beside RUN] [--episodes N]
[--variants NAME,...] [--record PATH]`: a trained 3-Exp-Features policy, with no
retraining, on every bank variant of its task (`tasks.bank`, the task's `bank_variants`:
its own bank, controllers removed, duplicated, distractors added), the success of its
mode and of its samples per split against the bank's size, every seed of the run.
Appendix C.3 says the policy "allows the policy to operate on a variable number of
controllers" and that this was not tested.

`--beside RUN` puts a fixed-bank run of the same task (3-Exp-Single, say) beside it: its
input is one-hot over exactly the k controllers it trained with, so it gets a cell on its
own bank alone. Writes RUN/unseen_controllers.json (or `--record PATH`) as each variant
is done, with the run's config and final success; a variant already there at the same
episode count is not evaluated again.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import json
import sys
import time
from pathlib import Path

import numpy as np

OWN = "own"  # the variant of the task's own bank (`tasks.bank.size_variants`)
RECORD = "unseen_controllers.json"


def variant_success(run_dir: Path, config, observed: int, variant: str, episodes: int) -> dict:
    """Success of every seed of `run_dir`'s policy (its TrainConfig `config`, observations
    of size `observed`) on bank variant `variant` of its task, `episodes` episodes a
    configuration from PRNGKey(0)'s starts: `train.record.success_summary` of its mode,
    the same of its samples on the same starts ("sampled"), and the bank's size."""
    import jax

    from tasks.bank import make_variant
    from train import ppo
    from train.agent import Agent
    from train.record import load_learnt, success_summary

    env = make_variant(config.task, variant, **config.task_settings)
    if env.observation_size != observed:
        return {"controllers": env.num_controllers,
                "skipped": f"its observation has {env.observation_size} numbers, the run's "
                           f"{observed} (a block task's run that observes the walls)"}
    agent = Agent(config, env)
    evaluate = jax.jit(lambda params, stats: [ppo.evaluate(
        agent, params, stats, jax.random.PRNGKey(0), episodes, deterministic)[0]
        for deterministic in (True, False)])
    mode, sampled = np.swapaxes([jax.device_get(evaluate(*load_learnt(run_dir, seed)))
                                 for seed in range(config.seeds)], 0, 1)
    return {"controllers": env.num_controllers, **success_summary(env, mode),
            "sampled": success_summary(env, sampled)}


def evaluate_run(run_dir: Path, variants: list[str], episodes: int, path: Path | None = None,
                 log=print) -> dict:
    """`variant_success` of each of `variants`, kept in `path` (default
    RUN/unseen_controllers.json) as each is done, beside the run's own record's config,
    configuration digest (None where it kept none) and final success; those already there
    for this run at `episodes` are read, not evaluated (a record of another run, a
    retrained one say, is started afresh)."""
    from train.envs import make_env
    from train.record import code_revision, load_config, write_record

    path = path or run_dir / RECORD
    saved = json.loads(path.read_text()) if path.exists() else {}
    record = json.loads((run_dir / "results.json").read_text())
    run = {**{key: record[key] for key in ("config", "task_config", "revision", "device",
                                           "final", "final_sampled")},
           "configurations": record.get("configurations")}
    if saved.get("episodes") != episodes or saved.get("run") != run:  # another run's
        saved = {"episodes": episodes, "variants": {}, "run": run}
        path.parent.mkdir(parents=True, exist_ok=True)
    config = load_config(run_dir)
    observed = make_env(config.task, **config.task_settings).observation_size
    for variant in variants:
        if variant in saved["variants"]:
            continue
        start = time.perf_counter()
        result = variant_success(run_dir, config, observed, variant, episodes)
        saved["variants"][variant] = {**result, "revision": code_revision(),
                                      "seconds": round(time.perf_counter() - start, 1)}
        write_record(path, saved)
        outcome = result.get("skipped") or ", ".join(
            f"{split} {summary['mean']:.3f} / {result['sampled']['per_split'][split]['mean']:.3f}"
            for split, summary in result["per_split"].items())
        log(f"{variant}: {result['controllers']} controllers, mode / samples {outcome} "
            f"({time.perf_counter() - start:.0f} s)")
    return {name: saved["variants"][name] for name in variants}


def table(results: dict, beside: dict | None, method: str, beside_method: str) -> str:
    """A markdown table: one row per variant, the bank's size and each split's success (mean
    over seeds) of the run's mode and samples ("mode / samples"; the mode alone in a
    record without samples), and of the `beside` run on the task's own bank."""
    evaluated = [r["per_split"] for r in results.values() if "per_split" in r]
    splits = list(evaluated[0]) if evaluated else []
    header = ["bank", "controllers"] + [f"{method} {s}" for s in splits]
    if beside is not None:
        header += [f"{beside_method} {s}" for s in splits]

    def cells(result: dict) -> list[str]:
        sampled = result.get("sampled", {}).get("per_split")
        return [f"{result['per_split'][s]['mean']:.3f}"
                + (f" / {sampled[s]['mean']:.3f}" if sampled else "") for s in splits]

    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for name, result in sorted(results.items(), key=lambda item: item[1]["controllers"]):
        row = [name, str(result["controllers"])]
        row += cells(result) if "per_split" in result else ["n/a"] * len(splits)
        if beside is not None:
            row += cells(beside) if name == OWN else ["-"] * len(splits)
        lines.append("| " + " | ".join(row) + " |")
    for name, result in results.items():
        if "skipped" in result:
            lines.append(f"\n{name}: n/a, {result['skipped']}.")
    if beside is not None:
        lines.append(f"\n{beside_method} takes only its own bank: its input is one-hot over "
                     f"the {beside['controllers']} controllers it trained with.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from train.cli import entry_parser

    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("--run", type=Path, required=True, help="a 3-Exp-Features run's DIR")
    parser.add_argument("--beside", type=Path, help="a fixed-bank run of the same task")
    parser.add_argument("--episodes", type=int, help="per configuration (default the run's)")
    parser.add_argument("--variants", help="comma-separated (default every one of the task's)")
    parser.add_argument("--record", type=Path,
                        help=f"where --run's results go (default RUN/{RECORD})")
    args = parser.parse_args(argv)

    import tasks

    records = {}
    for role, run_dir in (("--run", args.run), ("--beside", args.beside)):
        if run_dir is None:
            continue
        if not (run_dir / "results.json").exists():
            parser.error(f"{role} {run_dir}: no results.json (not a finished run)")
        records[role] = json.loads((run_dir / "results.json").read_text())["config"]
    config = records["--run"]
    if config["method"] != "exp-features":
        parser.error(f"--run {args.run} is a {config['method']} run: only 3-Exp-Features "
                     f"takes another bank")
    if "--beside" in records and records["--beside"]["task"] != config["task"]:
        parser.error(f"--beside is a {records['--beside']['task']} run, --run a "
                     f"{config['task']} one")
    known = list(tasks.spec(config["task"]).bank_variants)
    variants = args.variants.split(",") if args.variants else known
    unknown = [v for v in variants if v not in known]
    if unknown or not known:
        parser.error(f"task {config['task']} has no bank variant {', '.join(unknown) or 'at all'}"
                     f"; it has {', '.join(known) or 'none'}")
    if args.episodes is not None and args.episodes < 1:
        parser.error("--episodes must be at least 1")
    episodes = args.episodes or config["eval_episodes"]
    results = evaluate_run(args.run, variants, episodes, args.record)
    beside = None
    if args.beside is not None:
        beside = evaluate_run(args.beside, [OWN], episodes)[OWN]
    print(table(results, beside, config["method"],
                records.get("--beside", {}).get("method", "")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
