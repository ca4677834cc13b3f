"""What a training run leaves: the run record (`summarize`: config, code revision and
digest, device, per-seed curves, final success by configuration and split), written with
tensorboard scalars and each seed's orbax checkpoint (`write_run`), and read back as a
policy (`load_policy`).
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import io
import json
import os
import subprocess
import tokenize
from pathlib import Path

import jax
import numpy as np

import tasks
from tasks.base import SPLITS, evaluation_ids
from train.agent import Agent
from train.config import TrainConfig, recorded_config
from train.envs import make_env
from train.integrity import (DIGESTS, CheckpointError, folder_digests, read_json,
                             restore_checked, verify_digests)
from train.ppo import RunningStats


def summarize(config: TrainConfig, env, output, compiles: list, train_s: float,
              num_devices: int = 1) -> dict:
    """The run record: config, code revision, devices, the compile of each program in each
    process (`train.run.process_compiles`; `compile_s` sums this process's), per-seed
    curves, final success by configuration and split."""
    curves = output.curves
    env_steps = int(config.num_updates * config.env_steps_per_update)
    device = jax.devices()[0]
    agent = Agent(config, env)
    return {
        "config": dataclasses.asdict(config),
        "task_config": tasks.task_settings(config.task, **config.task_settings),
        "has_success": env.has_success,
        "action_space": {"policy_outputs": agent.num_outputs, "controllers": env.num_controllers,
                         "discrete_actions": agent.discrete_actions,
                         "policy_input_size": agent.input_size,
                         "policy_steps_per_env_step": config.policy_steps_per_env_step},
        "revision": code_revision(), "code": code_digest(),
        "configurations": tasks.configuration_digest(config.task),
        "device": device.device_kind, "platform": device.platform, "num_devices": num_devices,
        "compile_s": round(sum(p["s"] for p in compiles[-1]["programs"].values()), 2),
        "compiles": compiles, "train_s": round(train_s, 2),
        "env_steps_per_seed": env_steps,
        "env_steps_per_s": round(config.seeds * env_steps / train_s, 1),
        "curves": {"env_steps": np.asarray(curves["env_steps"][0]).tolist(),
                   **{k: np.asarray(curves[k]).round(4).tolist() for k in
                      ("success", "return", "episodes", "episodes_seen", "entropy",
                       "value_loss", "explained_variance", "approx_kl", "nonfinite_steps")}},
        "final": success_summary(env, output.eval_success),
        "final_sampled": success_summary(env, output.eval_sampled_success),
        "final_return": success_summary(env, output.eval_return),
        "final_sampled_return": success_summary(env, output.eval_sampled_return),
    }


def success_summary(env, success) -> dict:
    """Per-split (mean, sd and per-seed means) and per-configuration values of a (seeds, C)
    array in `evaluation_ids` order: success, or an episode return."""
    success = np.asarray(success)
    splits = [s for s in SPLITS for _ in env.split_ids(s)]
    per_split = {}
    for split in (s for s in SPLITS if len(env.split_ids(s))):
        seed_means = success[:, [i for i, s in enumerate(splits) if s == split]].mean(1)
        per_split[split] = {"mean": float(seed_means.mean()), "std": float(seed_means.std()),
                            "per_seed": seed_means.round(4).tolist()}
    return {"per_split": per_split,
            "per_config": {f"{splits[j]}/{env.config_names[i]}": success[:, j].round(4).tolist()
                           for j, i in enumerate(evaluation_ids(env))}}


@functools.cache
def code_revision() -> str:
    """The code revision of this process, read at its first call: $OBJCTRL_REVISION where
    set (on a machine the tree travels to, whose .git, if any, is not this tree's), else
    `tree_revision` of this tree."""
    if os.environ.get("OBJCTRL_REVISION"):
        return os.environ["OBJCTRL_REVISION"]
    return tree_revision(Path(__file__).resolve().parents[1])


def tree_revision(root: Path) -> str:
    """The git commit of the tree at `root`, `+dirty` if tracked files outside
    `experiments/results` changed (records landing there do not change the code), else
    "unknown" where it is no git tree."""
    try:
        git = lambda *args: subprocess.run(["git", *args], cwd=root, capture_output=True,
                                           text=True, check=True).stdout.strip()
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ":/",
                    ":(top,exclude)experiments/results")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


CODE_PACKAGES = ("objctrl", "tasks", "train")  # what a run computes depends on these alone


def executed_source(source: str) -> str:
    """Python `source` without its comments, docstrings and blank lines, trailing spaces
    stripped: the text a run's computation depends on."""
    docstrings = set()
    for node in ast.walk(ast.parse(source)):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):
            docstrings.add((body[0].lineno, body[0].col_offset))
    lines = source.splitlines(keepends=True)
    for token in reversed(list(tokenize.generate_tokens(io.StringIO(source).readline))):
        if token.type == tokenize.COMMENT or (token.type == tokenize.STRING
                                              and token.start in docstrings):
            (first, start), (last, end) = token.start, token.end
            lines[first - 1] = lines[first - 1][:start] + lines[last - 1][end:]
            del lines[first:last]
    return "\n".join(line.rstrip() for line in "".join(lines).splitlines() if line.strip())


@functools.cache
def code_digest() -> str:
    """SHA-256 of the executed source (`executed_source`) and the scene files of
    `CODE_PACKAGES`, read at this process's first call: equal wherever the code a run
    executes is equal, whatever commit carries it and whatever its comments and docstrings
    say."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for package in CODE_PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix in (".py", ".xml", ".json") and "__pycache__" not in path.parts:
                text = path.read_bytes()
                if path.suffix == ".py":
                    text = executed_source(text.decode()).encode()
                digest.update(str(path.relative_to(root)).encode() + b"\0" + text)
    return digest.hexdigest()


RECORD_SCHEMA = 1  # the layout of the records this code writes; one without it is 0


class RecordError(ValueError):
    """A record this code must not read: its schema is newer than `RECORD_SCHEMA`."""


def write_record(path: Path, record: dict) -> None:
    """A record (a run's, a probe's, a bench's) to `path` as `write_json_atomic` writes,
    its first key the schema of its layout (`RECORD_SCHEMA`)."""
    write_json_atomic(path, {"schema": RECORD_SCHEMA,
                             **{key: value for key, value in record.items() if key != "schema"}})


def read_record(path: Path) -> dict:
    """The record at `path`; a RecordError in one line where its schema is newer than this
    code's, whose readers would misread it."""
    record = json.loads(Path(path).read_text())
    if record.get("schema", 0) > RECORD_SCHEMA:
        raise RecordError(f"{path} is a record of schema {record['schema']}, newer than this "
                         f"code's {RECORD_SCHEMA}: read it with the code that wrote it "
                         f"(revision {record.get('revision', '?')})")
    return record


def write_json_atomic(path: Path, record: dict) -> None:
    """Write `record` to `path` through a temporary file and a rename: whenever the
    process is killed, `path` is absent or complete, never half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(record, indent=1))
    os.replace(temporary, path)


def write_run(out_dir: Path, config: TrainConfig, results: dict, output) -> None:
    """results.json, then tensorboard scalars and orbax checkpoints of each seed. Every host
    of a multi-host run calls it (orbax's save is collective); the first host writes."""
    import orbax.checkpoint as ocp
    from tensorboardX import SummaryWriter

    first_host = jax.process_index() == 0
    if first_host:
        write_record(out_dir / "results.json", results)
    steps = results["curves"]["env_steps"]
    checkpointer = ocp.StandardCheckpointer()
    for seed in range(config.seeds):
        if first_host:
            with SummaryWriter(str(out_dir / "tensorboard" / f"seed_{seed}")) as writer:
                for name in ("success", "return", "entropy", "value_loss", "explained_variance",
                             "approx_kl"):
                    for step, value in zip(steps, results["curves"][name][seed]):
                        writer.add_scalar(f"train/{name}", value, step)
                for split, summary in results["final"]["per_split"].items():
                    writer.add_scalar(f"eval/{split}", summary["per_seed"][seed], steps[-1])
        state = jax.tree.map(lambda x: np.asarray(x[seed]),
                             {"params": output.params, "obs_stats": output.obs_stats._asdict()})
        checkpointer.save((out_dir / "checkpoints" / f"seed_{seed}").resolve(), state, force=True)
    checkpointer.wait_until_finished()
    if first_host:
        write_digests(out_dir / "checkpoints")


def write_digests(checkpoints: Path) -> None:
    """`checkpoints/sha256.json`: the SHA-256 of every file of a run's final checkpoints,
    which `load_learnt` checks before it reads one."""
    digests = folder_digests(checkpoints)
    digests.pop(DIGESTS, None)
    write_json_atomic(checkpoints / DIGESTS, digests)


def load_config(run_dir: Path) -> TrainConfig:
    """The TrainConfig of a finished run; a CheckpointError, one line, where its folder or
    record is missing or unreadable."""
    path = Path(run_dir) / "results.json"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} holds no run: no results.json there (a finished "
                              f"run's folder, e.g. runs/<task>/<method>)")
    return recorded_config(read_json(path, "train the run again")["config"])


def load_learnt(run_dir: Path, seed: int = 0) -> tuple:
    """(params, obs_stats) of one seed of a finished run, its files checked against the
    SHA-256s written with them (where the run kept them) and its parameters finite; a
    CheckpointError naming the file otherwise."""
    checkpoints, remedy = Path(run_dir) / "checkpoints", "train the run again"
    folder = checkpoints / f"seed_{seed}"
    if not folder.is_dir():
        raise CheckpointError(f"{folder} does not exist: {run_dir} kept no seed {seed}")
    if (checkpoints / DIGESTS).exists():
        digests = read_json(checkpoints / DIGESTS, remedy)
        verify_digests(checkpoints, {name: digest for name, digest in digests.items()
                                     if name.startswith(f"seed_{seed}/")}, remedy)
    state = restore_checked(folder, remedy)
    return state["params"], RunningStats(**state["obs_stats"])


def load_policy(run_dir: Path, seed: int = 0, task_settings: dict | None = None):
    """(agent, params, obs_stats) of one seed of a finished run, for `ppo.policy_step`, in
    its task with the run's settings or, given, `task_settings` instead."""
    config = load_config(run_dir)
    settings = config.task_settings if task_settings is None else task_settings
    return Agent(config, make_env(config.task, **settings)), *load_learnt(run_dir, seed)
