"""Host side of a training run: compile and time the one program that trains every seed,
spread over the visible devices, then write what came out.

A run directory holds `results.json` (config, per-seed curves, final success per
configuration and per split, wall-clock, env steps per second, device), `tensorboard/seed_K`
scalars and `checkpoints/seed_K` (orbax: each seed's final parameters and observation
statistics, which `load_policy` turns back into a policy). A run with `checkpoint_every` >
0 trains in segments and keeps `resume/` while it runs: the learner of every seed and the
curves so far after the last finished segment, from which `run(..., resume=True)` goes on.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

import tasks
from tasks.base import SPLITS, evaluation_ids
from train.agent import Agent
from train.config import TrainConfig
from train.envs import make_env, make_train_env
from train.ppo import ENV_AXIS, RunningStats, make_segments, make_train


class Progress:
    """Prints one line per progress point once every seed (and every env shard of it) has
    reported it, with the time left estimated from the updates done since `started()`."""

    def __init__(self, config: TrainConfig, reports: int | None = None,
                 has_success: bool = True):
        self.config, self.pending, self.start = config, {}, time.perf_counter()
        self.first_update, self.has_success = 0, has_success
        self.reports = config.seeds if reports is None else reports

    def started(self, first_update: int = 0) -> None:
        """Marks the start of execution (after compiling) at update `first_update` (a
        resumed run's), for the time-left estimate."""
        self.start, self.first_update = time.perf_counter(), first_update

    def __call__(self, update, env_steps, success, episode_return, episodes_seen):
        reports = self.pending.setdefault(int(update), [])
        reports.append((float(success), float(episode_return), float(episodes_seen)))
        if len(reports) == self.reports:
            success, returns, seen = np.array(self.pending.pop(int(update))).T
            elapsed = time.perf_counter() - self.start
            done = max(int(update) - self.first_update, 1)
            left = elapsed * (self.config.num_updates - int(update)) / done
            scores = (f"success {success.mean():.3f} [{success.min():.2f}, {success.max():.2f}], "
                      if self.has_success else "")
            if seen.min() > 0:
                scores += f"return {returns.mean():.1f} ({seen.mean():,.0f} episodes a seed)"
            else:
                scores += "no episode ended yet"
            print(f"{self.config.task} {self.config.method} update {int(update)}/"
                  f"{self.config.num_updates} ({int(env_steps):,} env steps per seed): "
                  f"{scores}, {elapsed:.0f} s, about {left:.0f} s left", flush=True)


def train_mesh(config: TrainConfig, devices=None) -> Mesh:
    """A ("seeds", ENV_AXIS) mesh over the visible devices: the seeds axis as long as the
    most devices that divide the seeds evenly; where devices remain (fewer seeds than
    devices), each seed's envs are split over as many of them as divide its batch."""
    devices = jax.devices() if devices is None else list(devices)
    seeds = max(d for d in range(1, len(devices) + 1) if config.seeds % d == 0)
    envs = max(e for e in range(1, len(devices) // seeds + 1)
               if config.batch_size % (e * config.num_minibatches) == 0
               and config.num_envs % e == 0)
    return Mesh(np.array(devices[:seeds * envs]).reshape(seeds, envs), ("seeds", ENV_AXIS))


def compile_train(config: TrainConfig, env, progress=None, mesh: Mesh | None = None):
    """(compiled program, seed keys placed on the mesh, mesh), on `mesh` (default
    `train_mesh(config)` over every visible device). Each device runs
    `jax.vmap(train)` over its own seeds (`shard_map` over `train_mesh`), or over its share
    of their envs. Seeds are independent, so with whole seeds per device the program has
    no communication and a seed's curves and success are those of a one-device run (its
    parameters to float rounding: tests/test_devices.py)."""
    mesh = train_mesh(config) if mesh is None else mesh
    seeds = PartitionSpec("seeds")
    train = make_train(config, env, progress, env_shards=mesh.shape[ENV_AXIS])
    program = jax.jit(jax.shard_map(jax.vmap(train), mesh=mesh, in_specs=seeds,
                                    out_specs=seeds, check_vma=False))
    keys = np.asarray(jax.random.split(jax.random.PRNGKey(config.seed), config.seeds))
    keys = jax.make_array_from_callback(keys.shape, NamedSharding(mesh, seeds),
                                        lambda index: keys[index])  # each host its shards
    return program.lower(keys).compile(), keys, mesh


def init_distributed() -> None:
    """Join a multi-host run (`--distributed`) through `jax.distributed.initialize`: on a
    cluster JAX detects (SLURM, Open MPI, ...) with no settings, elsewhere from
    JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES and JAX_PROCESS_ID. Call before any JAX
    computation; every host then sees every device, and the mesh spans them all."""
    jax.config.update("jax_cpu_collectives_implementation", "gloo")  # CPU hosts only
    count, index = os.environ.get("JAX_NUM_PROCESSES"), os.environ.get("JAX_PROCESS_ID")
    jax.distributed.initialize(num_processes=None if count is None else int(count),
                               process_id=None if index is None else int(index))


def gather_to_host(output):
    """The whole output on this host: gathered from every host in a multi-host run."""
    if jax.process_count() == 1:
        return jax.device_get(output)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(output, tiled=True)


def run(config: TrainConfig, out_dir: Path | None = None, resume: bool = False) -> dict:
    """Train `config.seeds` seeds; write the run directory if `out_dir`. With
    `checkpoint_every` > 0 the run goes in segments, checkpointed to `out_dir/resume`, and
    `resume` continues from the checkpoint there if it was made by this config and code."""
    code_revision(), code_digest()  # read now: records name the code this process runs
    env = make_train_env(config)
    mesh = train_mesh(config)  # each host hears the progress reports of its own devices
    progress = Progress(config, config.seeds * mesh.shape[ENV_AXIS]
                        * len(mesh.local_devices) // mesh.devices.size, env.has_success)
    if config.checkpoint_every:
        output, compile_s, train_s = run_segments(config, env, progress, mesh, out_dir, resume)
    else:
        start = time.perf_counter()
        compiled, keys, _ = compile_train(config, env, progress, mesh)
        compile_s = time.perf_counter() - start
        progress.started()
        start = time.perf_counter()
        output = gather_to_host(jax.block_until_ready(compiled(keys)))
        train_s = time.perf_counter() - start
    check_nonfinite_steps(output.curves, config)
    check_finite(output)
    check_capacity(output, config)
    results = summarize(config, env, output, compile_s, train_s, mesh.devices.size)
    if out_dir is not None:
        write_run(Path(out_dir), config, results, output)
        if config.checkpoint_every and jax.process_index() == 0:
            shutil.rmtree(Path(out_dir) / RESUME_DIR, ignore_errors=True)
    return results


RESUME_DIR = "resume"


def run_segments(config: TrainConfig, env, progress, mesh: Mesh, out_dir: Path | None,
                 resume: bool):
    """(output, compile seconds, train seconds) of `config`'s run in segments of
    `checkpoint_every` updates (`train.ppo.make_segments`), each seed's learner and the
    curves so far checkpointed after every segment; from the checkpoint in `out_dir` if
    `resume` and it matches. A run resumed at any segment computes what the uninterrupted
    run does, bit for bit; its train seconds add those of the processes before it."""
    if jax.process_count() > 1:
        raise RuntimeError("checkpoint_every > 0 runs on one host; set checkpoint_every=0 "
                           "for a multi-host run")
    seeds = PartitionSpec("seeds")
    segments = make_segments(config, env, progress, env_shards=mesh.shape[ENV_AXIS])
    over_seeds = lambda fn, in_specs, axes: jax.jit(jax.shard_map(
        jax.vmap(fn, in_axes=axes), mesh=mesh, in_specs=in_specs, out_specs=seeds,
        check_vma=False))
    began = time.perf_counter()
    keys = jax.device_put(jax.random.split(jax.random.PRNGKey(config.seed), config.seeds),
                          NamedSharding(mesh, seeds))
    start = over_seeds(segments.start, seeds, 0).lower(keys).compile()
    learner = start(keys)
    step = over_seeds(segments.run, (seeds, PartitionSpec()), (0, None)).lower(
        learner, jnp.int32(0)).compile()
    finish = over_seeds(segments.finish, seeds, 0).lower(learner).compile()
    compile_s = time.perf_counter() - began
    checkpoint = Path(out_dir) / RESUME_DIR if out_dir is not None else None
    first_update, curves, train_s = 0, [], 0.0
    if resume and checkpoint is not None:
        restored = restore_segment(checkpoint, config, learner)
        if restored is not None:
            learner, curves, first_update, train_s = restored
            print(f"resuming {config.task} {config.method} at update {first_update} of "
                  f"{config.num_updates} from {checkpoint}", flush=True)
    progress.started(first_update)
    began = time.perf_counter()
    for first in range(first_update, config.num_updates, config.checkpoint_every):
        learner, segment_curves = step(learner, jnp.int32(first))
        curves.append(jax.device_get(segment_curves))
        check_nonfinite_steps({"nonfinite_steps": np.concatenate(
            [part["nonfinite_steps"] for part in curves], axis=1)}, config)
        if checkpoint is not None:
            save_segment(checkpoint, config, learner, curves, first + config.checkpoint_every,
                         train_s + time.perf_counter() - began)
    evaluation = jax.device_get(finish(learner))
    train_s += time.perf_counter() - began
    curves = jax.tree.map(lambda *parts: np.concatenate(parts, axis=1), *curves)
    return evaluation._replace(curves=curves), compile_s, train_s


def save_segment(checkpoint: Path, config: TrainConfig, learner, curves: list,
                 next_update: int, train_s: float) -> None:
    """Checkpoint `learner` (orbax) and `curves` (one dict per segment, numpy) at
    `next_update` under `checkpoint`: both are written under new names, then `state.json`
    names them (atomically), then older ones go, so a process killed at any point leaves
    the last complete checkpoint."""
    import orbax.checkpoint as ocp

    name = f"update_{next_update}"
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save((checkpoint / name).resolve(), learner, force=True)
    checkpointer.wait_until_finished()
    parts = {f"{i}/{key}": value for i, part in enumerate(curves) for key, value in part.items()}
    temporary = checkpoint / f".{name}.curves.npz"
    np.savez(temporary, **parts)
    os.replace(temporary, checkpoint / f"{name}.curves.npz")
    write_json_atomic(checkpoint / "state.json", {
        "config": dataclasses.asdict(config), "revision": code_revision(),
        "code": code_digest(), "next_update": next_update, "segments": len(curves),
        "train_s": train_s,
        "name": name})
    for old in checkpoint.glob("update_*"):
        if not old.name.startswith(f"{name}.") and old.name != name:
            shutil.rmtree(old) if old.is_dir() else old.unlink()


def restore_segment(checkpoint: Path, config: TrainConfig, learner):
    """(learner, curves, next update, train seconds) from `checkpoint`, the learner restored
    onto the shardings of `learner`; None, saying why, where there is none or it was made
    by another config or other code (`code_digest`: a commit that changes no code, results
    only, keeps a checkpoint valid)."""
    import orbax.checkpoint as ocp

    state_file = checkpoint / "state.json"
    if not state_file.exists():
        return None
    state = json.loads(state_file.read_text())
    if state["config"] != dataclasses.asdict(config) or state.get("code") != code_digest():
        print(f"{checkpoint} was made by another config or other code (revision "
              f"{state['revision']}): starting the run afresh", flush=True)
        return None
    restored = ocp.StandardCheckpointer().restore((checkpoint / state["name"]).resolve(), learner)
    with np.load(checkpoint / f"{state['name']}.curves.npz") as parts:
        curves = [{key.split("/", 1)[1]: parts[key] for key in parts.files
                   if key.startswith(f"{i}/")} for i in range(state["segments"])]
    return restored, curves, state["next_update"], state["train_s"]


def check_nonfinite_steps(curves: dict, config: TrainConfig) -> None:
    """Stop the run, naming the seed, once more of a seed's env steps than
    `config.nonfinite_limit` returned a non-finite observation or reward (`train.ppo.
    end_nonfinite_steps` ended each as an episode): its physics is blowing up."""
    counts = np.asarray(curves["nonfinite_steps"]).sum(axis=1)
    if (counts > config.nonfinite_limit).any():
        seed = int(np.argmax(counts))
        raise FloatingPointError(
            f"{int(counts[seed])} env steps of seed {seed} returned a non-finite observation "
            f"or reward (limit {config.nonfinite_limit}: --set nonfinite_limit=N); each ended "
            f"its episode and its env was reset. Check the task's physics")


def check_finite(output) -> None:
    """Fail loudly, naming the seed and update, if any loss or parameter went non-finite."""
    finite = np.asarray(output.curves["finite"])
    if not finite.all():
        seed, update = np.argwhere(~finite)[0]
        raise FloatingPointError(f"non-finite loss or parameters at update {update + 1} of seed "
                                 f"{seed}; lower learning_rate or check the task's physics")


def check_capacity(output, config: TrainConfig) -> None:
    """Fail loudly if any training episode ran out of Warp's contact or constraint room
    (tasks.physics): its physics dropped contacts, so the run's numbers do not count."""
    training = np.asarray(output.curves["overflowed_episodes"])
    evaluation = np.asarray(output.eval_overflowed)
    if training.any() or evaluation.any():
        raise RuntimeError(f"{int(training.sum())} training and {int(evaluation.sum())} "
                           f"evaluation episodes ran out of MuJoCo Warp's contact room under "
                           f"impl={config.impl}; raise the task's contacts_per_world or run "
                           f"with --set impl=jax")


def summarize(config: TrainConfig, env, output, compile_s: float, train_s: float,
              num_devices: int = 1) -> dict:
    """The run record: config, code revision, devices, per-seed curves, final success by
    configuration and split."""
    curves = output.curves
    env_steps = int(config.num_updates * config.env_steps_per_update)
    device = jax.devices()[0]
    agent = Agent(config, env)
    return {
        "config": dataclasses.asdict(config),
        "task_config": tasks.task_config(config.task, **config.task_settings),
        "has_success": env.has_success,
        "action_space": {"policy_outputs": agent.num_outputs, "controllers": env.num_controllers,
                         "discrete_actions": agent.discrete_actions,
                         "policy_input_size": agent.input_size,
                         "policy_steps_per_env_step": config.policy_steps_per_env_step},
        "revision": code_revision(), "code": code_digest(),
        "device": device.device_kind, "platform": device.platform, "num_devices": num_devices,
        "compile_s": round(compile_s, 2), "train_s": round(train_s, 2),
        "env_steps_per_seed": env_steps,
        "env_steps_per_s": round(config.seeds * env_steps / train_s, 1),
        "curves": {"env_steps": np.asarray(curves["env_steps"][0]).tolist(),
                   **{k: np.asarray(curves[k]).round(4).tolist() for k in
                      ("success", "return", "episodes", "episodes_seen", "entropy",
                       "value_loss", "approx_kl", "nonfinite_steps")}},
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
    the git commit of the code (`+dirty` if tracked files changed), else "unknown"."""
    if os.environ.get("OBJCTRL_REVISION"):
        return os.environ["OBJCTRL_REVISION"]
    root = Path(__file__).resolve().parents[1]
    try:
        git = lambda *args: subprocess.run(["git", *args], cwd=root, capture_output=True,
                                           text=True, check=True).stdout.strip()
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


CODE_PACKAGES = ("objctrl", "tasks", "train")  # what a run computes depends on these alone


@functools.cache
def code_digest() -> str:
    """SHA-256 of the source and scene files of `CODE_PACKAGES`, read at this process's
    first call: equal wherever the code a run executes is equal, whatever commit carries
    it."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for package in CODE_PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix in (".py", ".xml", ".json") and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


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
        write_json_atomic(out_dir / "results.json", results)
    steps = results["curves"]["env_steps"]
    checkpointer = ocp.StandardCheckpointer()
    for seed in range(config.seeds):
        if first_host:
            with SummaryWriter(str(out_dir / "tensorboard" / f"seed_{seed}")) as writer:
                for name in ("success", "return", "entropy", "value_loss", "approx_kl"):
                    for step, value in zip(steps, results["curves"][name][seed]):
                        writer.add_scalar(f"train/{name}", value, step)
                for split, summary in results["final"]["per_split"].items():
                    writer.add_scalar(f"eval/{split}", summary["per_seed"][seed], steps[-1])
        state = jax.tree.map(lambda x: np.asarray(x[seed]),
                             {"params": output.params, "obs_stats": output.obs_stats._asdict()})
        checkpointer.save((out_dir / "checkpoints" / f"seed_{seed}").resolve(), state, force=True)
    checkpointer.wait_until_finished()


def load_policy(run_dir: Path, seed: int = 0):
    """(agent, params, obs_stats) of one seed of a finished run, for `ppo.policy_step`."""
    import orbax.checkpoint as ocp

    record = json.loads((Path(run_dir) / "results.json").read_text())
    config = TrainConfig(**{k: v for k, v in record["config"].items()})
    agent = Agent(config, make_env(config.task, **config.task_settings))
    state = ocp.StandardCheckpointer().restore((Path(run_dir) / "checkpoints" /
                                                f"seed_{seed}").resolve())
    return agent, state["params"], RunningStats(**state["obs_stats"])
