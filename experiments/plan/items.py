"""The items of the plan (`plan.toml`, `cpu_plan.toml`): each item's kind, its
progress read from the records alone, and the units of work left (`next_unit`); the
runner (`experiments.plan.runner`) runs them.

Item kinds (each a TOML table `[[item]]` with `id`, `kind` and `why`):
- `sweep`: `task`, `methods`, `jobs` (methods trained at once), optional `preset` (default
  gpu), `variant`, `seeds` (8), `set` (KEY=VALUE texts for every method), `round_s` (the
  seconds one round of `jobs` methods takes, compile included) and `checkpoint_s`. Done
  when every method has its record with this config (`experiments.tables.sweep.finished`). A
  round whose methods checkpoint (`checkpoint_every`, updates a segment: the sweep's
  `--checkpoint-every`) may start once `checkpoint_s` (the
  seconds to its first checkpoint, compile included; `round_s` where not given; measured
  where a run of the task has measured it, `measured_checkpoint_s`, which for a method cut
  off with every update done is its final evaluation alone) are left.
  `keep_policies` (methods) keeps those methods' trained policies, their first
  `KEPT_POLICY_SEEDS` seeds without their value networks, as
  `<artifacts>/policies/<task>_<group>_<method>/` (`experiments.policies_beside`) for
  the transfer items.
- `scripted`: `task`, `splits`, `starts`, `impls`, optional `set` (task config texts),
  `split_s`. Done when `<results>/scripted/<task>_<split>_<starts>starts_gpu.json` holds
  every impl for every split.
- `bench`: `args` (of `python -m experiments.speed.bench`, naming its `--impls`) and
  `unit_s`. Done when a GPU bench file under `<results>/bench/` lists the item's id among
  its `finished` runs.
- `unseen`: `task`, `set` (`python -m train` KEY=VALUE texts), optional `seeds` (8),
  `unit_s`: a 3-Exp-Features run trained at the GPU preset and evaluated, in the same
  unit, on every bank variant of its task (`experiments.studies.unseen_controllers`; the run's
  parameters stay on the machine). Done when `<results>/unseen/<id>.json` holds every
  variant.
- `transfer`: `task`, `episodes`, `unit_s`, optional `set` (task config texts), `policy`
  (a folder under `<artifacts>/policies/`; without it, the task's scripted policy) and
  `exclude` (shift names this item leaves out): `experiments.studies.transfer` under every shift
  the task can feel. Waits until its policy is there; done when the record holds every
  shift not excluded at `episodes`.
- `waiting`: work whose code does not exist yet; `needs` says what.

A unit whose physics needs MuJoCo Warp (`impls` with "warp", `set` impl=warp, or a
bench's `args` naming warp) waits where warp-lang is not installed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib.util
import io
import json
import shlex
import shutil
import sys
import tomllib
from pathlib import Path
from typing import Callable

from experiments import EVIDENCE, checkpoints_beside, policies_beside
from train.record import read_record

PLAN_FILE = Path(__file__).resolve().parent / "plan.toml"
CPU_PLAN_FILE = Path(__file__).resolve().parent / "cpu_plan.toml"  # the CPU-budget sweeps
RESULTS_DIR = EVIDENCE  # the plan's items are the tables' evidence
ROOT = RESULTS_DIR.parents[1]  # the project root
RUNS_DIR = Path("runs") / "sweep"
KINDS = {"sweep": ("task", "methods", "jobs", "round_s"),
         "scripted": ("task", "splits", "starts", "impls", "split_s"),
         "bench": ("args", "unit_s"),
         "unseen": ("task", "set", "unit_s"),
         "transfer": ("task", "episodes", "unit_s"),
         "waiting": ("needs",)}
OPTIONAL = {"sweep": ("preset", "variant", "seeds", "set", "keep_policies", "checkpoint_every",
                      "checkpoint_s"),
            "scripted": ("set",), "bench": (), "unseen": ("seeds",),
            "transfer": ("set", "policy", "exclude"), "waiting": ()}
KEPT_POLICY_SEEDS = 4  # of a kept policy: 4 x 350 kB for a block method, and 4 seeds x 64
#                        episodes give a transfer row's interval from 256 episodes


class PlanError(ValueError):
    """A malformed plan file, reported before anything runs."""


@dataclasses.dataclass(frozen=True)
class Unit:
    """One command of an item: what it runs, how long it takes and the least time left in
    which it may start (`seconds`, or less where a cut-off unit goes on from a checkpoint
    next time)."""

    item: str
    label: str
    command: tuple[str, ...]
    seconds: float
    start_s: float
    methods: tuple[str, ...] = ()  # a sweep unit's methods (for its checkpoints)


@dataclasses.dataclass
class State:
    """An item's progress: `done`, `partial` (with `detail`) or `waiting`, and its units."""

    status: str
    detail: str
    units: list = dataclasses.field(default_factory=list)


def load_plan(path: Path = PLAN_FILE) -> list[dict]:
    """The plan's items in order, each checked for its kind's keys."""
    try:
        items = tomllib.loads(Path(path).read_text())["item"]
    except (OSError, tomllib.TOMLDecodeError, KeyError) as error:
        raise PlanError(f"{path}: not a plan file ({error})") from None
    seen = set()
    for item in items:
        kind, name = item.get("kind"), item.get("id")
        if kind not in KINDS or not name or "why" not in item:
            raise PlanError(f"{path}: item {name!r} needs an id, a why and a kind of "
                             f"{', '.join(KINDS)}")
        missing = [key for key in KINDS[kind] if key not in item]
        unknown = set(item) - {"id", "kind", "why", *KINDS[kind], *OPTIONAL[kind]}
        if missing or unknown or name in seen:
            raise PlanError(f"{path}: item {name!r}: missing {missing}, unknown "
                             f"{sorted(unknown)}{', a repeated id' if name in seen else ''}")
        if kind == "bench" and "--impls" not in item["args"]:
            raise PlanError(f"{path}: bench item {name!r} must name its --impls (without "
                            "warp-lang a bench measures JAX alone and would finish it)")
        seen.add(name)
    return items


def has_warp() -> bool:
    return importlib.util.find_spec("warp") is not None


def resume_dir(results: Path, task: str, group: str, method: str) -> Path:
    """Where a cut-off method's learner checkpoint is kept beside the records, for a run
    elsewhere to go on from (`experiments.device.transport`)."""
    return checkpoints_beside(results) / task / group / method


def kept_checkpoints(results: Path) -> list[tuple[tuple[str, ...], Path]]:
    """Every method's checkpoint kept beside `results` (`resume_dir`): ((task, group,
    method), its folder), in order."""
    root = checkpoints_beside(results)
    return [(kept.relative_to(root).parts, kept) for kept in sorted(root.glob("*/*/*"))]


def checkpoint_state(results: Path, runs: Path, task: str, group: str,
                     method: str) -> Path | None:
    """The state.json of a cut-off method's checkpoint: its run's own (under `runs`, where
    this machine's sweep resumes), else the one kept beside the records; None if neither."""
    for folder in (runs / task / group / method / "resume", resume_dir(results, task, group,
                                                                        method)):
        if (folder / "state.json").exists():
            return folder / "state.json"
    return None


def sweep_configs(item: dict) -> list:
    """A sweep item's TrainConfig of each method, as its sweep makes them."""
    from experiments.tables.sweep import plan, variant_settings
    from train.cli import parse_overrides

    overrides = {**variant_settings(item["task"], item.get("variant")),
                 **parse_overrides(item.get("set", []))}
    return plan(item["task"], item["methods"], item.get("seeds", 8), item.get("preset", "gpu"),
                overrides)


@functools.cache
def abstract_reset(task: str, settings: str) -> tuple:
    """(env, the shapes of its reset state) of `task` with the task settings `settings`
    (JSON), built once a process."""
    import jax

    from train.envs import make_env

    env = make_env(task, **json.loads(settings))
    return env, jax.eval_shape(env.reset, jax.random.PRNGKey(0))


def sweep_state(item: dict, results: Path, runs: Path) -> State:
    """Which of a sweep item's methods have their records; units of `jobs` methods each."""
    from experiments.tables.sweep import finished, record_group, record_path
    from train.cli import parse_overrides
    from train.config import ConfigError
    from train.record import code_digest

    if parse_overrides(item.get("set", [])).get("impl") == "warp" and not has_warp():
        return State("waiting", "needs warp-lang on the machine (experiments/device/README.md)")
    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    configs = sweep_configs(item)
    todo, notes = [], []
    for config in configs:
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # its "training it again" note
                if finished(config, record_path(results, config, group)):
                    continue
        except ConfigError as error:
            return State("waiting", f"a record of another config stands in the way: {error}")
        todo.append(config)
        state_file = checkpoint_state(results, runs, config.task, group, config.method)
        if state_file is not None:
            state = json.loads(state_file.read_text())
            if state.get("code") != code_digest():
                return State("waiting", f"{config.method}'s checkpoint (update "
                             f"{state['next_update']}) was made by other code: run revision "
                             f"{state['revision'][:12]} to go on, or delete {state_file.parent}")
            notes.append(f"{config.method} at update {state['next_update']} of "
                         f"{config.num_updates}")
    if not todo:
        return State("done", f"{len(configs)} of {len(configs)} records")
    units = [sweep_unit(item, todo[start:start + item["jobs"]], results, runs)
             for start in range(0, len(todo), item["jobs"])]
    done = len(configs) - len(todo)
    detail = f"{done} of {len(configs)} records" + (f"; {', '.join(notes)}" if notes else "")
    return State("partial" if done or notes else "waiting to run", detail, units)


def compile_s(process: dict, programs) -> float:
    """One process's compile (a `compiles` entry) of those of `programs` it built."""
    return sum(process["programs"][name]["s"] for name in programs if name in process["programs"])


def slowest_compile_s(run: dict, programs: tuple[str, ...]) -> float:
    """The slowest of `run`'s processes' compile of `programs` (those it built)."""
    return max(compile_s(p, programs) for p in run["compiles"])


def run_measures(run: dict, updates_done: int, updates: int) -> float | None:
    """Seconds from a cold start to a checkpoint `updates` updates on, at the pace of `run`
    (a record, or a checkpoint's state.json, holding `compiles` and the `train_s` of its
    first `updates_done` updates): its processes' slowest start to their first training
    step (`ready_s`; where none kept it, their slowest compile of the start and segment
    programs), plus `updates` of its seconds per update; None where it kept no compile
    figures."""
    if not run.get("compiles"):
        return None
    per_update = run["train_s"] / max(updates_done, 1)
    return slowest_start_s(run) + updates * per_update


def slowest_start_s(run: dict) -> float:
    """The slowest of `run`'s processes from its start to its first training step: its
    `ready_s`, or its compile of the start and segment programs where it kept none."""
    return max(p.get("ready_s", compile_s(p, ("start", "segment"))) for p in run["compiles"])


def evaluation_measures(run: dict, updates_done: int, config) -> float | None:
    """Seconds from a cold start to the end of a run whose every update is done (`run`,
    its checkpoint's state.json): the final evaluation's compile (the segment's stands in
    where no process of it built the evaluation) plus its env steps, mode and samples of
    `eval_episodes` episodes a configuration to the episode length, at the run's seconds
    per update's env steps (an update also learns: on the long side), after the slowest
    process's start-up besides compiling (`ready_s` less its compiles, where kept). None
    where the run kept no compile figures."""
    from tasks.base import evaluation_ids

    if not run.get("compiles"):
        return None
    built = any("evaluation" in p["programs"] for p in run["compiles"])
    evaluation_compile_s = slowest_compile_s(run, ("evaluation",) if built else ("segment",))
    env, _ = abstract_reset(config.task, json.dumps(config.task_settings, sort_keys=True))
    steps = 2 * len(evaluation_ids(env)) * config.eval_episodes * env.episode_length
    updates = steps / (config.num_envs * config.num_steps)
    start_up = max((p["ready_s"] - compile_s(p, set(p["programs"]) - {"evaluation"})
                    for p in run["compiles"] if "ready_s" in p), default=0.0)
    return start_up + evaluation_compile_s + updates * run["train_s"] / max(updates_done, 1)


def measured_checkpoint_s(config, every: int, results: Path, runs: Path,
                          group: str) -> float | None:
    """Seconds to `config`'s next checkpoint (or, with every update done, its end) on a
    cold machine as measured: from its own checkpoint where it was cut off, else the
    slowest of its task's records in `group` made with the same envs per seed and
    checkpoint interval; None where neither exists."""
    state_file = checkpoint_state(results, runs, config.task, group, config.method)
    if state_file is not None:
        state = json.loads(state_file.read_text())
        done = state["next_update"]
        if done >= config.num_updates:
            return evaluation_measures(state, done, config)
        return run_measures(state, done, min(every, config.num_updates - done))
    measures = []
    for path in sorted((results / config.task / group).glob("*.json")):
        record = read_record(path)
        made = record.get("config", {})
        made_every = record.get("checkpoint_every", made.get("checkpoint_every"))
        if (made.get("num_envs"), made_every) == (config.num_envs, every):
            updates = made["total_env_steps"] // (made["num_envs"] * made["num_steps"])
            measures.append(run_measures(record, updates, every))
    measures = [m for m in measures if m is not None]
    return max(measures) if measures else None


def sweep_unit(item: dict, batch: list, results: Path, runs: Path) -> Unit:
    """The unit that trains the configs `batch` of sweep `item` at once."""
    from experiments.tables.sweep import record_group

    preset, variant = item.get("preset", "gpu"), item.get("variant")
    methods = tuple(config.method for config in batch)
    command = (sys.executable, "-m", "experiments.tables.sweep", "--task", item["task"],
               "--methods", ",".join(methods), "--preset", preset,
               "--seeds", str(item.get("seeds", 8)), "--jobs", str(len(batch)),
               "--results", str(results), "--runs", str(runs),
               *(["--variant", variant] if variant else []),
               *(f"--set={pair}" for pair in item.get("set", [])))
    every = item.get("checkpoint_every", 0)
    if every:
        command += ("--checkpoint-every", str(every))
    group = record_group(preset, variant)
    measured = [measured_checkpoint_s(config, every, results, runs, group) for config in batch]
    if every and all(s is not None for s in measured):
        start_s = max(measured)
    else:
        start_s = item.get("checkpoint_s", item["round_s"]) if every else item["round_s"]
    return Unit(item["id"], f"{item['task']} {','.join(methods)}", command, item["round_s"],
                start_s, methods)


def scripted_path(results: Path, task: str, split: str, starts: int) -> Path:
    return results / "scripted" / f"{task}_{split}_{starts}starts_gpu.json"


def scripted_state(item: dict, results: Path, runs: Path) -> State:
    """Which splits have a GPU record of every impl made on today's configurations; a unit
    per split left."""
    from train.config import of_todays_configurations

    units, done = [], 0
    for split in item["splits"]:
        path = scripted_path(results, item["task"], split, item["starts"])
        record = read_record(path) if path.exists() else None
        if (record and set(item["impls"]) <= set(record["success"])
                and of_todays_configurations({**record, "task": item["task"]})):
            done += 1
            continue
        command = (sys.executable, "-m", "experiments.probes.scripted", "--task", item["task"],
                   "--split", split, "--starts", str(item["starts"]), "--impls", *item["impls"],
                   "--out", str(path), *(f"--set={pair}" for pair in item.get("set", [])))
        units.append(Unit(item["id"], f"{item['task']} {split} scripted", command,
                          item["split_s"], item["split_s"]))
    detail = f"{done} of {len(item['splits'])} splits"
    if not units:
        return State("done", detail)
    if "warp" in item["impls"] and not has_warp():
        return State("waiting", f"{detail}; needs warp-lang on the machine")
    return State("partial" if done else "waiting to run", detail, units)


def bench_state(item: dict, results: Path, runs: Path) -> State:
    """Done once a GPU bench file lists this item's id among its `finished` runs (a run cut
    off keeps its rows there, tagged with the id, and runs again)."""
    for path in sorted((results / "bench").glob("*.json")):
        record = read_record(path)
        if record.get("platform") == "gpu" and item["id"] in record.get("finished", []):
            return State("done", f"rows in {path.name}")
    if "warp" in item["args"] and not has_warp():
        return State("waiting", "no rows yet; needs warp-lang on the machine")
    command = (sys.executable, "-m", "experiments.speed.bench", *item["args"],
               "--out", str(results / "bench"), "--tag", item["id"])
    return State("waiting to run", "no rows yet",
                 [Unit(item["id"], f"bench {' '.join(item['args'])}", command, item["unit_s"],
                       item["unit_s"])])


def unseen_path(results: Path, item: dict) -> Path:
    return results / "unseen" / f"{item['id']}.json"


def unseen_state(item: dict, results: Path, runs: Path) -> State:
    """Done once the item's record holds every bank variant of its task; else one unit
    that trains the run (unless its record is already there) and evaluates it."""
    import tasks

    path = unseen_path(results, item)
    variants = list(tasks.spec(item["task"]).bank_variants)
    evaluated = read_record(path)["variants"] if path.exists() else {}
    if set(variants) <= set(evaluated):
        return State("done", f"{len(variants)} of {len(variants)} bank variants")
    run_dir = runs.parent / "unseen" / item["id"]
    train = (sys.executable, "-m", "train", "--task", item["task"], "--method", "exp-features",
             "--preset", "gpu", "--seeds", str(item.get("seeds", 8)), "--out", str(run_dir),
             *(f"--set={pair}" for pair in item["set"]))
    evaluate = (sys.executable, "-m", "experiments.studies.unseen_controllers", "--run",
                str(run_dir), "--record", str(path))
    done = shlex.join(("test", "-f", str(run_dir / "results.json")))
    script = f"{done} || {shlex.join(train)}; {done} && {shlex.join(evaluate)}"
    detail = f"{len(set(variants) & set(evaluated))} of {len(variants)} bank variants"
    return State("partial" if evaluated else "waiting to run", detail,
                 [Unit(item["id"], f"{item['task']} exp-features on other banks",
                       ("bash", "-c", script), item["unit_s"], item["unit_s"])])


def policy_dir(results: Path, task: str, group: str, method: str) -> Path:
    """Where a sweep item's `keep_policies` keeps a method's trained policy (committed)."""
    return policies_beside(results) / f"{task}_{group}_{method}"


def keep_policy(run_dir: Path, target: Path, seeds: int = KEPT_POLICY_SEEDS) -> None:
    """The finished run `run_dir`'s record and its first `seeds` seeds' policies (what
    `experiments.studies.transfer --run` reads) as `target`, in place of what was there (and the
    manifest of `target`'s folder written again, `experiments.plan.artifacts`): each
    seed's checkpoint with the parameters its action distribution does not read set to
    zero (`policy_only`), which orbax's compressed store keeps in next to no bytes (half a
    kept MLP policy is its value network, and every kept policy travels in each call)."""
    import orbax.checkpoint as ocp

    from experiments.plan.artifacts import write_manifest
    from train.record import load_learnt, load_policy, write_digests

    shutil.rmtree(target, ignore_errors=True)
    (target / "checkpoints").mkdir(parents=True)
    shutil.copy2(run_dir / "results.json", target / "results.json")
    checkpointer, agent = ocp.StandardCheckpointer(), None
    for seed in range(seeds):
        if not (run_dir / "checkpoints" / f"seed_{seed}").exists():
            continue
        if agent is None:
            agent, params, stats = load_policy(run_dir, seed)
        else:
            params, stats = load_learnt(run_dir, seed)
        state = {"params": policy_only(agent, params), "obs_stats": stats._asdict()}
        checkpointer.save((target / "checkpoints" / f"seed_{seed}").resolve(), state)
    checkpointer.wait_until_finished()
    write_digests(target / "checkpoints")
    write_manifest(target.parent)


def policy_only(agent, params):
    """`params` with every leaf that `agent`'s action distribution does not read (the
    value network's) set to zero: a leaf is read where setting it to NaN turns the
    distribution at a zero input NaN. Actions from the result equal those from `params`."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from objctrl.compose import NUM_SLOTS

    state = jax.eval_shape(agent.env.reset, jax.random.PRNGKey(0))
    shapes = jax.eval_shape(lambda s: agent.policy_input(
        s.obs, s, jnp.zeros(NUM_SLOTS, jnp.int32), 0)[0], state)
    inputs = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)
    leaves, tree = jax.tree.flatten(params)

    def read(index: int) -> bool:
        probe = [jnp.full_like(x, jnp.nan) if i == index else x for i, x in enumerate(leaves)]
        dist, _ = agent.distribution(jax.tree.unflatten(tree, probe), inputs, None)
        return any(bool(jnp.isnan(x).any()) for x in jax.tree.leaves(dist))

    return jax.tree.unflatten(tree, [x if read(i) else np.zeros_like(x)
                                     for i, x in enumerate(leaves)])


def transfer_policy_dir(results: Path, item: dict) -> Path | None:
    """A transfer item's kept policy folder; None for the task's scripted policy."""
    return policies_beside(results) / item["policy"] if "policy" in item else None


def transfer_path(results: Path, item: dict) -> Path:
    """A transfer item's record: its policy's (`experiments.studies.transfer.record_name`)."""
    from experiments.studies.transfer import record_name

    name = record_name(item["task"], transfer_policy_dir(results, item), "scripted")
    return results / "transfer" / item["task"] / f"{name}.json"


def transfer_state(item: dict, results: Path, runs: Path) -> State:
    """Done once the item's record, made on today's configurations, holds every shift the
    task can feel (less `exclude`) at the item's episodes; else one unit of
    `experiments.studies.transfer`, which goes on from the shifts already there. An item whose
    policy is not kept yet, or was trained on other configurations, waits."""
    import tasks
    from experiments.studies.transfer import SHIFTS, applicable_shifts, usable_shifts
    from train.config import of_todays_configurations

    path = transfer_path(results, item)
    record = read_record(path) if path.exists() else {}
    if record and not of_todays_configurations(record):
        record = {}  # evaluated on other configurations: evaluated again
    feels, _ = applicable_shifts(list(SHIFTS), usable_shifts(item["task"], {}),
                                 tasks.task_settings(item["task"]))
    kept = [name for name in feels if name not in item.get("exclude", [])]
    done = (set(record.get("shifts", {})) & set(kept)
            if record.get("episodes") == item["episodes"] else set())
    detail = f"{len(done)} of {len(kept)} shifts"
    if done == set(kept):
        return State("done", detail)
    policy, run_dir = (), transfer_policy_dir(results, item)
    if run_dir is not None:
        if not (run_dir / "results.json").exists():
            return State("waiting", f"{detail}; needs the policy {run_dir.name} (a sweep "
                                    f"item's keep_policies)")
        if not of_todays_configurations(read_record(run_dir / "results.json")):
            return State("waiting", f"{detail}; the policy {run_dir.name} was trained on "
                                    f"other configurations: its sweep item trains it again")
        policy = ("--run", str(run_dir))
    command = (sys.executable, "-m", "experiments.studies.transfer", "--task", item["task"],
               *policy, "--episodes", str(item["episodes"]), "--record", str(path),
               *(["--shifts", ",".join(kept)] if "exclude" in item else []),
               *(f"--set={pair}" for pair in item.get("set", [])))
    label = f"{item['task']} {item.get('policy', 'scripted')} transfer"
    return State("partial" if done else "waiting to run", detail,
                 [Unit(item["id"], label, command, item["unit_s"], item["unit_s"])])


def item_state(item: dict, results: Path = RESULTS_DIR, runs: Path = RUNS_DIR) -> State:
    """`item`'s progress, read from the records under `results`; its sweeps' runs go to
    `runs`."""
    if item["kind"] == "waiting":
        return State("waiting", f"needs {item['needs']}")
    return {"sweep": sweep_state, "scripted": scripted_state, "bench": bench_state,
            "unseen": unseen_state, "transfer": transfer_state}[item["kind"]](item, results, runs)


def next_unit(items: list[dict], results: Path, runs: Path, seconds_left: float,
              tried: set[str], fits: Callable | None = None) -> Unit | None:
    """The first unit, in plan order, not yet tried in this run that may start in
    `seconds_left` (its `start_s`); with `fits` (a transport's `fits(unit, item, results,
    runs) -> unit or None`), a sweep's with the methods it lets through. An item whose
    first unit may not start lets later ones go first."""
    for item in items:
        for unit in item_state(item, results, runs).units:
            if unit.label in tried:
                continue
            if unit.start_s > seconds_left:
                break  # the item's later units wait for this one
            if unit.methods and fits is not None:
                unit = fits(unit, item, results, runs)
            if unit is None or unit.label in tried:
                break
            return unit
    return None


def plan_lines(items: list[dict], results: Path = RESULTS_DIR,
               runs: Path = RUNS_DIR) -> list[str]:
    """One line per item: its number, id, state and why it is where it is."""
    lines = []
    for number, item in enumerate(items, 1):
        state = item_state(item, results, runs)
        lines.append(f"{number}. {item['id']}: {state.status} ({state.detail})")
    return lines


