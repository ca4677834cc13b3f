"""The GPU work of the paper's tables as one ordered queue (`experiments/device/queue.toml`).

`python -m experiments.device_queue` prints every item of the queue as done, partial (how
far) or waiting, read from the committed records alone. On a GPU machine
`experiments/device/next.sh` calls `run`: a start check, then the first unfinished unit of
work that fits the time left, then the next, until the time is spent; every unit's results
are packed under `--out` as soon as it ends, so a call cut off keeps what finished. Back
here, `unpack DIR` lays what a call returned into the tree, ready to commit. The same
runner works through `experiments/cpu_queue.toml` (`--queue`), the CPU-budget sweeps that
run in the background on a CPU across sessions.

Item kinds (each a TOML table `[[item]]` with `id`, `kind` and `why`):
- `sweep`: `task`, `methods`, `jobs` (methods trained at once), optional `preset` (default
  gpu), `variant`, `seeds` (8), `set` (KEY=VALUE texts for every method), `round_s` (the
  seconds one round of `jobs` methods takes, compile included) and `checkpoint_s`. Done
  when every method has its record with this config (`experiments.sweep.finished`). A
  round whose methods checkpoint (`checkpoint_every`) may start once `checkpoint_s` (the
  seconds to its first checkpoint, compile included; `round_s` where not given; measured
  where a run of the task has measured it, `measured_checkpoint_s`) are left:
  cut off, its learner checkpoints come back under `<results>/resume/` and the next call
  goes on from them; a checkpoint is removed once its method's record lands. Such a round
  trains fewer than `jobs` methods where their checkpoints would not travel in one call
  beside the tree and the wheels (`within_carry`).
  `keep_policies` (methods) keeps those methods' trained policies, their first
  `KEPT_POLICY_SEEDS` seeds without their value networks, as
  `<results>/policies/<task>_<group>_<method>/` for the transfer items.
- `scripted`: `task`, `splits`, `starts`, `impls`, optional `set` (task config texts),
  `split_s`. Done when `<results>/scripted/<task>_<split>_<starts>starts_gpu.json` holds
  every impl for every split.
- `bench`: `args` (of `python -m experiments.bench`) and `unit_s`. Done when a GPU bench
  file under `<results>/bench/` lists the item's id among its `finished` runs.
- `unseen`: `task`, `set` (`python -m train` KEY=VALUE texts), optional `seeds` (8),
  `unit_s`: a 3-Exp-Features run trained at the GPU preset and evaluated, in the same
  unit, on every bank variant of its task (`experiments.unseen_controllers`; the run's
  parameters stay on the machine). Done when `<results>/unseen/<id>.json` holds every
  variant.
- `transfer`: `task`, `episodes`, `unit_s`, optional `set` (task config texts), `policy`
  (a folder under `<results>/policies/`; without it, the task's scripted policy) and
  `exclude` (shift names this item leaves out): `experiments.transfer` under every shift
  the task can feel. Waits until its policy is there; done when the record holds every
  shift not excluded at `episodes`.
- `waiting`: work whose code does not exist yet; `needs` says what.

A unit whose physics needs MuJoCo Warp (`impls` with "warp", or `set` impl=warp) waits
where warp-lang is not installed.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse
import contextlib
import dataclasses
import fnmatch
import functools
import importlib.util
import io
import json
import os
import shutil
import shlex
import signal
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
import tomllib
from pathlib import Path

from experiments import EVIDENCE

QUEUE_FILE = Path(__file__).resolve().parent / "device" / "queue.toml"
CPU_QUEUE_FILE = Path(__file__).resolve().parent / "cpu_queue.toml"  # the CPU-budget sweeps
RESULTS_DIR = EVIDENCE  # the queue's items are the tables' evidence
ROOT = RESULTS_DIR.parents[1]  # the project root: the tree a device call sends
RUNS_DIR = Path("runs") / "sweep"
KINDS = {"sweep": ("task", "methods", "jobs", "round_s"),
         "scripted": ("task", "splits", "starts", "impls", "split_s"),
         "bench": ("args", "unit_s"),
         "unseen": ("task", "set", "unit_s"),
         "transfer": ("task", "episodes", "unit_s"),
         "waiting": ("needs",)}
OPTIONAL = {"sweep": ("preset", "variant", "seeds", "set", "keep_policies", "checkpoint_s"),
            "scripted": ("set",), "bench": (), "unseen": ("seeds",),
            "transfer": ("set", "policy", "exclude"), "waiting": ()}
KEPT_POLICY_SEEDS = 4  # of a kept policy: 4 x 350 kB for a block method, and 4 seeds x 64
#                        episodes give a transfer row's interval from 256 episodes
PACK_MARGIN_S = 30  # seconds kept at the end of a call for packing and the summary
CALL_S = 540  # a device call's seconds for work and packing, where next.sh's NEXT_S is unset
CARRY_MIB = 64.0  # what a device call may carry: the tree that travels and its carried paths
WHEELS_MIB = 12.0  # .whl as experiments/device/wheels.sh builds it (11.7 MiB, MuJoCo 4.1.0)
RETURN_FILE_BYTES = 15 * 2**20  # under the 16 MiB a call returns of one file


class QueueError(ValueError):
    """A malformed queue file, reported before anything runs."""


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


def load_queue(path: Path = QUEUE_FILE) -> list[dict]:
    """The queue's items in order, each checked for its kind's keys."""
    try:
        items = tomllib.loads(Path(path).read_text())["item"]
    except (OSError, tomllib.TOMLDecodeError, KeyError) as error:
        raise QueueError(f"{path}: not a queue file ({error})") from None
    seen = set()
    for item in items:
        kind, name = item.get("kind"), item.get("id")
        if kind not in KINDS or not name or "why" not in item:
            raise QueueError(f"{path}: item {name!r} needs an id, a why and a kind of "
                             f"{', '.join(KINDS)}")
        missing = [key for key in KINDS[kind] if key not in item]
        unknown = set(item) - {"id", "kind", "why", *KINDS[kind], *OPTIONAL[kind]}
        if missing or unknown or name in seen:
            raise QueueError(f"{path}: item {name!r}: missing {missing}, unknown "
                             f"{sorted(unknown)}{', a repeated id' if name in seen else ''}")
        seen.add(name)
    return items


def has_warp() -> bool:
    return importlib.util.find_spec("warp") is not None


def resume_dir(results: Path, task: str, group: str, method: str) -> Path:
    """Where a cut-off method's learner checkpoint is kept between calls (committed)."""
    return results / "resume" / task / group / method


def sweep_configs(item: dict) -> list:
    """A sweep item's TrainConfig of each method, as its sweep makes them."""
    from experiments.sweep import plan, variant_settings
    from train.cli import parse_overrides

    overrides = {**variant_settings(item["task"], item.get("variant")),
                 **parse_overrides(item.get("set", []))}
    return plan(item["task"], item["methods"], item.get("seeds", 8), item.get("preset", "gpu"),
                overrides)


def resume_mib(config) -> float:
    """MiB of one method's resume checkpoint: every seed's network parameters and Adam's
    two moments of them, float32, from the network's shapes (`jax.eval_shape`: nothing
    compiles)."""
    import jax

    from train.agent import Agent

    env, state = abstract_reset(config.task, json.dumps(config.task_settings, sort_keys=True))
    params = jax.eval_shape(Agent(config, env).init, jax.random.PRNGKey(0), state)
    return 3 * 4 * sum(x.size for x in jax.tree.leaves(params)) * config.seeds / 2**20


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
    from experiments.sweep import finished, record_group, record_path
    from train.config import ConfigError
    from train.record import code_digest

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
        state_file = resume_dir(results, config.task, group, config.method) / "state.json"
        if state_file.exists():
            state = json.loads(state_file.read_text())
            if state.get("code") != code_digest():
                return State("waiting", f"{config.method}'s checkpoint (update "
                             f"{state['next_update']}) was made by other code: run revision "
                             f"{state['revision'][:12]} to go on, or delete {state_file.parent}")
            notes.append(f"{config.method} at update {state['next_update']} of "
                         f"{config.num_updates}")
    if not todo:
        return State("done", f"{len(configs)} of {len(configs)} records")
    if any(config.impl == "warp" for config in todo) and not has_warp():
        return State("waiting", "needs warp-lang on the machine (experiments/device/README.md)")
    units = [sweep_unit(item, todo[start:start + item["jobs"]], results, runs)
             for start in range(0, len(todo), item["jobs"])]
    done = len(configs) - len(todo)
    detail = f"{done} of {len(configs)} records" + (f"; {', '.join(notes)}" if notes else "")
    return State("partial" if done or notes else "waiting to run", detail, units)


def run_measures(run: dict, num_updates: int) -> float | None:
    """Seconds from a cold start to `run`'s first checkpoint (a record, or a checkpoint's
    state.json, holding `compiles`, `config` and `train_s`): its processes' slowest compile
    of the start and segment programs, plus `checkpoint_every` of its seconds per update;
    None where it kept no compile figures."""
    if not run.get("compiles"):
        return None
    compile_s = max(sum(p["programs"][name]["s"] for name in ("start", "segment")
                        if name in p["programs"]) for p in run["compiles"])
    per_update = run["train_s"] / max(num_updates, 1)
    return compile_s + run["config"]["checkpoint_every"] * per_update


def measured_checkpoint_s(config, results: Path, group: str) -> float | None:
    """Seconds to `config`'s next checkpoint on a cold machine as measured: from its own
    checkpoint where it was cut off, else the slowest of its task's records in `group`
    made with the same envs per seed and checkpoint interval; None where neither exists."""
    state_file = resume_dir(results, config.task, group, config.method) / "state.json"
    if state_file.exists():
        state = json.loads(state_file.read_text())
        return run_measures(state, state["next_update"])
    measures = []
    for path in sorted((results / config.task / group).glob("*.json")):
        record = json.loads(path.read_text())
        made = record.get("config", {})
        if (made.get("num_envs"), made.get("checkpoint_every")) == (config.num_envs,
                                                                     config.checkpoint_every):
            updates = made["total_env_steps"] // (made["num_envs"] * made["num_steps"])
            measures.append(run_measures(record, updates))
    measures = [m for m in measures if m is not None]
    return max(measures) if measures else None


def sweep_unit(item: dict, batch: list, results: Path, runs: Path) -> Unit:
    """The unit that trains the configs `batch` of sweep `item` at once."""
    from experiments.sweep import record_group

    preset, variant = item.get("preset", "gpu"), item.get("variant")
    methods = tuple(config.method for config in batch)
    command = (sys.executable, "-m", "experiments.sweep", "--task", item["task"],
               "--methods", ",".join(methods), "--preset", preset,
               "--seeds", str(item.get("seeds", 8)), "--jobs", str(len(batch)),
               "--results", str(results), "--runs", str(runs),
               *(["--variant", variant] if variant else []),
               *(f"--set={pair}" for pair in item.get("set", [])))
    checkpointed = all(config.checkpoint_every for config in batch)
    group = record_group(preset, variant)
    measured = [measured_checkpoint_s(config, results, group) for config in batch]
    if checkpointed and all(s is not None for s in measured):
        start_s = max(measured)
    else:
        start_s = item.get("checkpoint_s", item["round_s"]) if checkpointed else item["round_s"]
    return Unit(item["id"], f"{item['task']} {','.join(methods)}", command, item["round_s"],
                start_s, methods)


def travelling_mib(root: Path = ROOT, leave_out: tuple[Path, ...] = ()) -> float:
    """MiB of what a device call sends of the tree at `root`: every file but git's, those
    under a folder that `.gitignore` or this clone's `.git/info/exclude` names (folder
    patterns, the only kind they hold) and those under `leave_out`. Where .git does not
    travel (a device machine) it counts the same files as here."""
    ignore_files = [root / ".gitignore", root / ".git" / "info" / "exclude"]
    patterns = [line.strip() for path in ignore_files if path.is_file()
                for line in path.read_text().splitlines()
                if line.strip() and not line.startswith("#")]
    anywhere = [p.strip("/") for p in patterns if not p.startswith("/")]
    at_root = [p.strip("/") for p in patterns if p.startswith("/")]
    total = 0
    for folder, folders, files in os.walk(root):
        here = Path(folder)
        names = anywhere + (at_root if here == root else [])
        folders[:] = [name for name in folders if name != ".git" and here / name not in leave_out
                      and not any(fnmatch.fnmatch(name, pattern) for pattern in names)]
        total += sum((here / name).lstat().st_size for name in files)
    return total / 2**20


def within_carry(unit: Unit, item: dict, results: Path, runs: Path) -> Unit | None:
    """Sweep `unit` less its methods past the first whose learner checkpoints, cut off,
    would not travel in the next call (`CARRY_MIB`) beside the tree and the wheels; None
    where the first's alone would not. A unit that never checkpoints carries nothing."""
    from experiments.sweep import record_group

    configs = {config.method: config for config in sweep_configs(item)}
    batch = [configs[method] for method in unit.methods]
    if not all(config.checkpoint_every for config in batch):
        return unit
    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    kept = tuple(resume_dir(results, item["task"], group, config.method) for config in batch)
    room = CARRY_MIB - WHEELS_MIB - travelling_mib(leave_out=kept)
    fitting = []
    for config in batch:
        room -= resume_mib(config)
        if room < 0:
            break
        fitting.append(config)
    if not fitting:
        return None
    return unit if len(fitting) == len(batch) else sweep_unit(item, fitting, results, runs)


def scripted_path(results: Path, task: str, split: str, starts: int) -> Path:
    return results / "scripted" / f"{task}_{split}_{starts}starts_gpu.json"


def scripted_state(item: dict, results: Path, runs: Path) -> State:
    """Which splits have a GPU record of every impl made on today's configurations; a unit
    per split left."""
    from train.config import of_todays_configurations

    units, done = [], 0
    for split in item["splits"]:
        path = scripted_path(results, item["task"], split, item["starts"])
        record = json.loads(path.read_text()) if path.exists() else None
        if (record and set(item["impls"]) <= set(record["success"])
                and of_todays_configurations({**record, "task": item["task"]})):
            done += 1
            continue
        command = (sys.executable, "-m", "experiments.scripted", "--task", item["task"],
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
        record = json.loads(path.read_text())
        if record.get("platform") == "gpu" and item["id"] in record.get("finished", []):
            return State("done", f"rows in {path.name}")
    command = (sys.executable, "-m", "experiments.bench", *item["args"],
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
    evaluated = json.loads(path.read_text())["variants"] if path.exists() else {}
    if set(variants) <= set(evaluated):
        return State("done", f"{len(variants)} of {len(variants)} bank variants")
    run_dir = runs.parent / "unseen" / item["id"]
    train = (sys.executable, "-m", "train", "--task", item["task"], "--method", "exp-features",
             "--preset", "gpu", "--seeds", str(item.get("seeds", 8)), "--out", str(run_dir),
             *(f"--set={pair}" for pair in item["set"]))
    evaluate = (sys.executable, "-m", "experiments.unseen_controllers", "--run", str(run_dir),
                "--record", str(path))
    done = shlex.join(("test", "-f", str(run_dir / "results.json")))
    script = f"{done} || {shlex.join(train)}; {done} && {shlex.join(evaluate)}"
    detail = f"{len(set(variants) & set(evaluated))} of {len(variants)} bank variants"
    return State("partial" if evaluated else "waiting to run", detail,
                 [Unit(item["id"], f"{item['task']} exp-features on other banks",
                       ("bash", "-c", script), item["unit_s"], item["unit_s"])])


def policy_dir(results: Path, task: str, group: str, method: str) -> Path:
    """Where a sweep item's `keep_policies` keeps a method's trained policy (committed)."""
    return results / "policies" / f"{task}_{group}_{method}"


def keep_policy(run_dir: Path, target: Path, seeds: int = KEPT_POLICY_SEEDS) -> None:
    """The finished run `run_dir`'s record and its first `seeds` seeds' policies (what
    `experiments.transfer --run` reads) as `target`, in place of what was there (and the
    manifest of `target`'s folder written again, `experiments.artifacts`): each
    seed's checkpoint with the parameters its action distribution does not read set to
    zero (`policy_only`), which orbax's compressed store keeps in next to no bytes (half a
    kept MLP policy is its value network, and every kept policy travels in each call)."""
    import orbax.checkpoint as ocp

    from experiments.artifacts import write_manifest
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
    return results / "policies" / item["policy"] if "policy" in item else None


def transfer_path(results: Path, item: dict) -> Path:
    """A transfer item's record: its policy's (`experiments.transfer.record_name`)."""
    from experiments.transfer import record_name

    name = record_name(item["task"], transfer_policy_dir(results, item), "scripted")
    return results / "transfer" / item["task"] / f"{name}.json"


def transfer_state(item: dict, results: Path, runs: Path) -> State:
    """Done once the item's record, made on today's configurations, holds every shift the
    task can feel (less `exclude`) at the item's episodes; else one unit of
    `experiments.transfer`, which goes on from the shifts already there. An item whose
    policy is not kept yet, or was trained on other configurations, waits."""
    import tasks
    from experiments.transfer import SHIFTS, applicable_shifts, usable_shifts
    from train.config import of_todays_configurations

    path = transfer_path(results, item)
    record = json.loads(path.read_text()) if path.exists() else {}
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
        if not of_todays_configurations(json.loads((run_dir / "results.json").read_text())):
            return State("waiting", f"{detail}; the policy {run_dir.name} was trained on "
                                    f"other configurations: its sweep item trains it again")
        policy = ("--run", str(run_dir))
    command = (sys.executable, "-m", "experiments.transfer", "--task", item["task"], *policy,
               "--episodes", str(item["episodes"]), "--record", str(path),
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
              tried: set[str]) -> Unit | None:
    """The first unit, in queue order, not yet tried in this call that may start in
    `seconds_left` (its `start_s`), a sweep's with the methods whose checkpoints one call
    carries (`within_carry`); an item whose first unit may not lets later ones go first."""
    for item in items:
        for unit in item_state(item, results, runs).units:
            if unit.label in tried:
                continue
            if unit.start_s > seconds_left:
                break  # the item's later units wait for this one
            if unit.methods:
                unit = within_carry(unit, item, results, runs)
            if unit is None or unit.label in tried:
                break
            return unit
    return None


def queue_lines(items: list[dict], results: Path = RESULTS_DIR,
                runs: Path = RUNS_DIR) -> list[str]:
    """One line per item: its number, id, state and why it is where it is."""
    lines = []
    for number, item in enumerate(items, 1):
        state = item_state(item, results, runs)
        lines.append(f"{number}. {item['id']}: {state.status} ({state.detail})")
    return lines


def start_check() -> str:
    """One line saying whether this machine runs the project: JAX's device, one jitted
    program on it, the XLA flags in force and a task built; raises if any of it fails."""
    began = time.perf_counter()
    import jax
    import jax.numpy as jnp
    import mujoco

    import tasks

    device = jax.devices()[0]
    value = float(jax.jit(lambda x: (x @ x).sum())(jnp.ones((64, 64))))
    if value != 64 ** 3:
        raise RuntimeError(f"a 64 x 64 matrix product summed to {value}, not {64 ** 3}")
    env = tasks.make("blockfit")
    return (f"start check ok in {time.perf_counter() - began:.1f} s: {device.device_kind} "
            f"({device.platform}), jax {jax.__version__}, mujoco {mujoco.__version__}, "
            f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, warp "
            f"{'present' if has_warp() else 'absent'}, blockfit with {env.num_controllers} "
            f"controllers")


def run_unit(unit: Unit, seconds: float, log, environment: dict | None = None) -> int:
    """Run `unit`'s command under `environment` for at most `seconds` (then SIGTERM to its
    whole process group, and SIGKILL 20 s later), its output to `log`; its exit status
    (124 when cut off)."""
    process = subprocess.Popen(unit.command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True, env=environment)
    deadline = time.monotonic() + seconds

    def stop():
        for sig, wait in ((signal.SIGTERM, 20), (signal.SIGKILL, 10)):
            try:
                os.killpg(process.pid, sig)
                process.wait(wait)
                return
            except (ProcessLookupError, subprocess.TimeoutExpired):
                continue

    timer = threading.Timer(max(seconds, 1), stop)
    timer.start()
    try:
        for line in process.stdout:
            log.write(line)
            log.flush()
        process.wait()
    finally:
        timer.cancel()
    return 124 if time.monotonic() >= deadline and process.returncode else process.returncode


def keep_checkpoints(unit: Unit, item: dict, results: Path, runs: Path) -> None:
    """After a sweep unit: a method that left a learner checkpoint and no record keeps it
    under `<results>/resume/`; a method whose record landed drops its kept one, and keeps
    its policy if the item's `keep_policies` names it."""
    from experiments.sweep import record_group

    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    for method in unit.methods:
        kept = resume_dir(results, item["task"], group, method)
        fresh = runs / item["task"] / group / method / "resume"
        if (results / item["task"] / group / f"{method}.json").exists():
            shutil.rmtree(kept, ignore_errors=True)
            run_dir = runs / item["task"] / group / method
            if method in item.get("keep_policies", []) and (run_dir / "results.json").exists():
                keep_policy(run_dir, policy_dir(results, item["task"], group, method))
        elif (fresh / "state.json").exists():  # without its envs: a call's carry holds the
            #  learner (`resume_mib`), and a resume without envs restarts them, on record
            shutil.rmtree(kept, ignore_errors=True)
            shutil.copytree(fresh, kept, ignore=shutil.ignore_patterns("*.envs"))


def restore_checkpoints(results: Path, runs: Path) -> None:
    """Before a call's first unit: every kept checkpoint goes where its sweep resumes."""
    for kept in sorted((results / "resume").glob("*/*/*")):
        task, group, method = kept.relative_to(results / "resume").parts
        target = runs / task / group / method / "resume"
        if not target.exists():
            shutil.copytree(kept, target)


def pack(results: Path, since: float, out: Path, part_bytes: int = RETURN_FILE_BYTES
         ) -> list[Path]:
    """Every file under `results` changed since `since` (epoch s), as
    `out/results.tar.gz`, and each kept checkpoint as its own archive, paths inside
    relative to the repository root; an archive over `part_bytes` (what one returned file
    may hold) is cut into parts `NAME.partK-of-N` that `unpack` joins."""
    root = results.resolve().parents[1]
    changed = [p for p in results.rglob("*") if p.is_file() and p.stat().st_mtime >= since
               and "resume" not in p.relative_to(results).parts[:1]]
    written = []

    def archive(name: str, paths: list[Path]) -> None:
        if paths:
            path = out / name
            with tarfile.open(path, "w:gz") as tar:
                for p in paths:
                    tar.add(p.resolve(), arcname=str(p.resolve().relative_to(root)))
            written.extend(split_file(path, part_bytes))

    archive("results.tar.gz", changed)
    for kept in sorted((results / "resume").glob("*/*/*")):
        files = [p for p in kept.rglob("*") if p.is_file()]
        if any(p.stat().st_mtime >= since for p in files):
            archive(f"resume_{'_'.join(kept.relative_to(results / 'resume').parts)}.tar.gz",
                    files)
    return written


def split_file(path: Path, part_bytes: int) -> list[Path]:
    """`path` itself if it holds at most `part_bytes`; else its bytes in order as
    `path.part1-of-N` ... `path.partN-of-N` of at most `part_bytes` each, `path` removed."""
    size = path.stat().st_size
    if size <= part_bytes:
        return [path]
    count = -(-size // part_bytes)
    parts = [path.with_name(f"{path.name}.part{k}-of-{count}") for k in range(1, count + 1)]
    with path.open("rb") as source:
        for part in parts:
            part.write_bytes(source.read(part_bytes))
    path.unlink()
    return parts


def joined_archives(folder: Path, scratch: Path) -> list[Path]:
    """The archives in `folder` (a call's returned files), those that came in parts
    joined under `scratch`; a QueueError naming any part that did not come back."""
    archives = list(folder.glob("*.tar.gz"))
    for first in sorted(folder.glob("*.tar.gz.part1-of-*")):
        name, count = first.name.split(".part1-of-")
        parts = [folder / f"{name}.part{k}-of-{count}" for k in range(1, int(count) + 1)]
        missing = [part.name for part in parts if not part.exists()]
        if missing:
            raise QueueError(f"{name}: {', '.join(missing)} did not come back")
        joined = scratch / name
        with joined.open("wb") as out:
            for part in parts:
                out.write(part.read_bytes())
        archives.append(joined)
    return sorted(archives, key=lambda path: path.name)


def run_queue(items: list[dict], results: Path, runs: Path, seconds: float, out: Path,
              environment: dict | None = None, earlier: Path | None = None) -> str:
    """The device call's work: the start check, then units in queue order while they fit
    `seconds`, each packed under `out` as it ends; every command runs in a process of its
    own under `environment` (this one's by default), so that this process never holds the
    accelerator. With `earlier` (a folder on the machine that outlives a call), what
    earlier calls to this machine returned is laid into the tree first, as `unpack` lays
    it here, and this call's returns are kept there too: a unit one call finished is not
    run again by the next, whose tree is this machine's copy of the uncommitted one.
    Returns the call's summary line (also `out/summary.txt`)."""
    began, since = time.monotonic(), time.time() - 1
    out.mkdir(parents=True, exist_ok=True)
    log = (out / "next.log").open("a")
    say = lambda text: (print(text, flush=True), log.write(text + "\n"), log.flush())
    check = subprocess.run([sys.executable, "-m", "experiments.device_queue", "check"],
                           capture_output=True, text=True, env=environment)
    lines = check.stdout.strip().splitlines()
    if check.returncode or not lines:
        say(f"start check FAILED (exit {check.returncode}): {check.stderr.strip()[-2000:]}")
        summary = "start check failed; nothing ran"
        (out / "summary.txt").write_text(summary + "\n")
        return summary
    say(lines[-1])
    root = results.resolve().parents[1]
    if earlier is not None:
        for call in sorted(earlier.glob("call_*")):
            unpack(call, root)
        kept_here = earlier / f"call_{time.time_ns()}"
    restore_checkpoints(results, runs)
    did, tried = [], set()
    while True:
        left = seconds - (time.monotonic() - began) - PACK_MARGIN_S
        unit = next_unit(items, results, runs, left, tried) if left > 10 else None
        if unit is None:
            break
        tried.add(unit.label)
        say(f"queue: {unit.item}: {unit.label} (about {unit.seconds:.0f} s, {left:.0f} s left)")
        unit_began = time.monotonic()
        code = run_unit(unit, left, _Relay(log), environment)
        item = next(i for i in items if i["id"] == unit.item)
        if unit.methods:
            keep_checkpoints(unit, item, results, runs)
        outcome = {0: "finished", 124: "cut off at the call's limit"}.get(code, f"failed ({code})")
        say(f"queue: {unit.label}: {outcome} in {time.monotonic() - unit_began:.0f} s")
        did.append(f"{unit.label} {outcome}")
        returned = pack(results, since, out)
        if earlier is not None:
            shutil.rmtree(kept_here, ignore_errors=True)
            kept_here.mkdir(parents=True)
            for path in returned:
                shutil.copy2(path, kept_here / path.name)
    pending = [line for line in queue_lines(items, results, runs) if ": done (" not in line]
    summary = (f"did: {'; '.join(did) or 'nothing that fitted'}. next: "
               f"{pending[0] if pending else 'the queue is done'}")
    say(summary)
    (out / "summary.txt").write_text(summary + "\n")
    return summary


class _Relay:
    """A unit's output, to this process's stdout and the call's log."""

    def __init__(self, log):
        self.log = log

    def write(self, text: str) -> None:
        sys.stdout.write(text)
        self.log.write(text)

    def flush(self) -> None:
        sys.stdout.flush()
        self.log.flush()


def replaced_folder(path: Path) -> Path | None:
    """The folder that a returned file at `path` (relative to the tree) replaces whole: its
    method's resume checkpoint (`<results>/resume/<task>/<group>/<method>`) or a kept
    policy's checkpoints (`<results>/policies/<name>/checkpoints`); None for any other."""
    parts = path.parts
    if "resume" in parts[:-4]:
        return Path(*parts[:parts.index("resume") + 4])
    if "policies" in parts[:-3] and parts[parts.index("policies") + 2] == "checkpoints":
        return Path(*parts[:parts.index("policies") + 3])
    return None


def unpack(folder: Path, root: Path = ROOT) -> list[str]:
    """Lay a call's returned archives (those cut in parts joined) into the tree at `root`
    and drop the kept checkpoint of every method whose record came back; the names of
    what landed. A checkpoint that comes back (`replaced_folder`) replaces the one there
    whole: its files are named by their contents, so one laid over another would leave
    the old one's files beside it."""
    landed = []
    with tempfile.TemporaryDirectory() as scratch:
        for archive in joined_archives(Path(folder), Path(scratch)):
            with tarfile.open(archive) as tar:
                names = tar.getnames()
                for replaced in sorted({replaced_folder(Path(name)) for name in names} - {None}):
                    shutil.rmtree(root / replaced, ignore_errors=True)
                tar.extractall(root, filter="data")
                landed += names
    results = root / RESULTS_DIR.relative_to(ROOT)
    for kept in sorted((results / "resume").glob("*/*/*")):
        task, group, method = kept.relative_to(results / "resume").parts
        if (results / task / group / f"{method}.json").exists():
            shutil.rmtree(kept)
            landed.append(f"removed {kept.relative_to(root)} (its record landed)")
    return landed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.device_queue",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("action", nargs="?", default="status",
                        choices=("status", "check", "run", "unpack"))
    parser.add_argument("folder", nargs="?", type=Path, help="unpack: a call's returned files")
    parser.add_argument("--queue", type=Path, default=QUEUE_FILE)
    parser.add_argument("--results", type=Path, default=RESULTS_DIR)
    parser.add_argument("--runs", type=Path, default=RUNS_DIR)
    parser.add_argument("--seconds", type=float, default=CALL_S,
                        help="run: the call's time for work and packing")
    parser.add_argument("--out", type=Path, default=Path(os.environ.get("OUT", "/tmp/out")))
    parser.add_argument("--earlier", type=Path,
                        default=os.environ.get("OBJCTRL_EARLIER_RETURNS") or None,
                        help="run: where this machine keeps what its calls returned")
    args = parser.parse_args(argv)
    environment = dict(os.environ)  # the units' own: this process keeps off the accelerator
    if args.action in ("status", "run"):
        import jax

        jax.config.update("jax_platforms", "cpu")  # reading records needs no accelerator
    try:
        items = load_queue(args.queue)
        if args.action == "status":
            print("\n".join(queue_lines(items, args.results, args.runs)))
        elif args.action == "check":
            print(start_check())
        elif args.action == "run":
            run_queue(items, args.results, args.runs, args.seconds, args.out, environment,
                      args.earlier and Path(args.earlier))
        else:
            if args.folder is None:
                parser.error("unpack needs the folder a call's files came back to")
            print("\n".join(unpack(args.folder)))
    except QueueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
