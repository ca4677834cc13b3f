"""Host side of a training run: compile and time the one program that trains every seed,
spread over the visible devices, then write what came out (`train.record`).

A run directory holds `results.json` (config, per-seed curves, final success per
configuration and per split, wall-clock, env steps per second, device), `tensorboard/seed_K`
scalars and `checkpoints/seed_K` (orbax: each seed's final parameters and observation
statistics, which `train.record.load_policy` turns back into a policy). A run with
`checkpoint_every` > 0 trains in segments and keeps `resume/` while it runs: the learner
of every seed, its envs mid-episode and the curves so far after the last finished
segment, from which `run(..., resume=True)` goes on.
Each process's compile of each program it built (seconds, and whether JAX's persistent
cache held it: `timed_compile`) goes into the checkpoint and the record, so a run made in
several processes keeps every one's; the final evaluation compiles only once the last
segment has run.
"""

from __future__ import annotations

import collections
import os
import shutil
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from train.checkpoint import RESUME_DIR, checked_state, restore_segment, save_segment
from train.config import TrainConfig, check_checkpoint_every
from train.envs import make_train_env, shared_leaves
from train.integrity import CheckpointError, run_folder_lock
from train.ppo import ENV_AXIS, Rollouts, make_segments, make_train
from train.record import code_digest, code_revision, summarize, write_run


CACHE_REQUEST = "/jax/compilation_cache/compile_requests_use_cache"
CACHE_HIT = "/jax/compilation_cache/cache_hits"


def cache_state(requests: int, hits: int) -> str:
    """What JAX's persistent compilation cache did for one program: "off" (not asked),
    "warm" (every module read from it), "cold" (none) or "partly"."""
    if requests == 0:
        return "off"
    return "warm" if hits == requests else "cold" if hits == 0 else "partly"


def timed_compile(lower: Callable) -> tuple:
    """(executable, {"s": seconds to trace and compile, "cache": `cache_state`}) of the
    program `lower()` lowers, the cache read from JAX's monitoring events meanwhile."""
    counts = collections.Counter()

    def listen(event: str, **_):
        counts[event] += 1

    jax.monitoring.register_event_listener(listen)
    start = time.perf_counter()
    try:
        compiled = lower().compile()
    finally:
        jax.monitoring.unregister_event_listener(listen)
    return compiled, {"s": round(time.perf_counter() - start, 2),
                      "cache": cache_state(counts[CACHE_REQUEST], counts[CACHE_HIT])}


def process_compiles(programs: dict) -> dict:
    """One process's compile figures: its device, each program's `timed_compile` and, where
    the OS tells a process's age (`process_age_s`), `ready_s`: the seconds from the
    process's start to its first training step (imports, the env, restoring and compiling:
    what a job pays before it trains)."""
    figures = {"device": jax.devices()[0].device_kind, "programs": programs}
    age = process_age_s()
    return figures if age is None else {**figures, "ready_s": round(age, 2)}


def process_age_s() -> float | None:
    """Seconds since this process started (Linux's /proc: its start in clock ticks since
    boot against the uptime); None where /proc does not tell."""
    try:
        stat = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, IndexError, ValueError):
        return None
    return uptime - int(stat[19]) / os.sysconf("SC_CLK_TCK")  # field 22, the start time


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
            every = max(1, self.config.num_updates // self.config.progress_lines)
            if int(update) + every > self.config.num_updates:  # the last progress point
                print(f"final evaluation: {self.config.eval_episodes} episodes a "
                      f"configuration and seed, of the policy's mode and of its samples",
                      flush=True)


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
    """(compiled program, seed keys placed on the mesh, mesh, its `timed_compile`
    figures), on `mesh` (default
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
    compiled, timing = timed_compile(lambda: program.lower(keys))
    return compiled, keys, mesh, timing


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


def run(config: TrainConfig, out_dir: Path | None = None, resume: bool = False,
        checkpoint_every: int = 0) -> dict:
    """Train `config.seeds` seeds; write the run directory if `out_dir`, the first host
    holding its lock (`train.integrity.run_folder_lock`) throughout. With
    `checkpoint_every` > 0 the run goes in segments of that many updates, checkpointed to
    `out_dir/resume` (the runner's choice: the result is the run in one piece's), and
    `resume` continues from the checkpoint there, checked before anything compiles
    (`train.checkpoint.checked_state`)."""
    check_checkpoint_every(checkpoint_every, config)
    if out_dir is None or jax.process_index() != 0:
        return train_and_write(config, None if out_dir is None else Path(out_dir), resume,
                               checkpoint_every)
    with run_folder_lock(Path(out_dir)):
        return train_and_write(config, Path(out_dir), resume, checkpoint_every)


def train_and_write(config: TrainConfig, out_dir: Path | None, resume: bool,
                    checkpoint_every: int) -> dict:
    """`run`'s work, its folder (if any) already locked."""
    code_revision(), code_digest()  # read now: records name the code this process runs
    state = (checked_state(out_dir / RESUME_DIR, config, resume)
             if checkpoint_every and out_dir is not None else None)
    if state is not None and (config.num_updates - state["next_update"]) % checkpoint_every:
        raise CheckpointError(f"{out_dir / RESUME_DIR} holds update {state['next_update']}: "
                              f"--checkpoint-every {checkpoint_every} does not divide the "
                              f"{config.num_updates - state['next_update']} updates left")
    env = make_train_env(config)
    mesh = train_mesh(config)  # each host hears the progress reports of its own devices
    progress = Progress(config, config.seeds * mesh.shape[ENV_AXIS]
                        * len(mesh.local_devices) // mesh.devices.size, env.has_success)
    if checkpoint_every:
        output, compiles, train_s, restarts = run_segments(config, env, progress, mesh,
                                                           out_dir, state, checkpoint_every)
    else:
        compiled, keys, _, timing = compile_train(config, env, progress, mesh)
        compiles = [process_compiles({"train": timing})]
        progress.started()
        start = time.perf_counter()
        output = gather_to_host(jax.block_until_ready(compiled(keys)))
        train_s = time.perf_counter() - start
    check_nonfinite_steps(output.curves, config)
    check_finite(output)
    check_capacity(output, config)
    results = summarize(config, env, output, compiles, train_s, mesh.devices.size)
    if checkpoint_every:
        results["checkpoint_every"] = checkpoint_every  # this process's segment length
        results["env_restarts"] = restarts  # updates whose envs began on fresh resets
    if out_dir is not None:
        write_run(Path(out_dir), config, results, output)
        if checkpoint_every and jax.process_index() == 0:
            shutil.rmtree(Path(out_dir) / RESUME_DIR, ignore_errors=True)
    return results


def rollout_specs(env, envs: PartitionSpec) -> Rollouts:
    """The partition of each leaf of `env`'s rollouts: `envs` for a leaf of every seed's
    envs, none for one that all envs of a batch share (`train.envs.shared_leaves`)."""
    states = jax.tree.map(lambda shared: PartitionSpec() if shared else envs, shared_leaves(env))
    return Rollouts(states, envs)


def run_segments(config: TrainConfig, env, progress, mesh: Mesh, out_dir: Path | None,
                 state: dict | None, checkpoint_every: int):
    """(output, every process's compile figures (`process_compiles`, this one's last),
    train seconds, the updates at which envs restarted) of `config`'s run in segments of
    `checkpoint_every` updates (`train.ppo.make_segments`), each seed's learner, its envs
    and the curves so far checkpointed after every segment; from the checkpoint in
    `out_dir` that `state` (`checked_state`'s) names, if any. A run resumed at any segment
    computes what the run in one piece does, bit for bit; where the checkpoint came
    without its envs (a transport may leave them behind), the envs restart from fresh
    resets at that update, which the last list names. Its train seconds add those of the
    processes before it. A resume neither compiles nor runs the start's program (nor the
    segment's, at the last update), and the final evaluation's compiles after the last
    segment, so a process cut off before it never builds it."""
    if jax.process_count() > 1:
        raise RuntimeError("a run in segments runs on one host; leave --checkpoint-every 0 "
                           "for a multi-host run")
    seeds, update = PartitionSpec("seeds"), PartitionSpec()
    segments = make_segments(config, env, checkpoint_every, progress,
                             env_shards=mesh.shape[ENV_AXIS])
    # a seed's envs split over its env shards
    envs = rollout_specs(segments.env, PartitionSpec("seeds", ENV_AXIS))
    over_seeds = lambda fn, in_specs, axes, out_specs=seeds: jax.jit(jax.shard_map(
        jax.vmap(fn, in_axes=axes), mesh=mesh, in_specs=in_specs, out_specs=out_specs,
        check_vma=False))
    keys = jax.device_put(jax.random.split(jax.random.PRNGKey(config.seed), config.seeds),
                          NamedSharding(mesh, seeds))
    programs = {}
    begin = over_seeds(segments.start, seeds, 0, (seeds, envs))
    if state is None:
        start, programs["start"] = timed_compile(lambda: begin.lower(keys))
        learner, rollouts = start(keys)
    else:  # a resume restores onto the start's shapes and shardings: nothing to run
        learner, rollouts = begin.eval_shape(keys)
    if state is None or state["next_update"] < config.num_updates:
        step, programs["segment"] = timed_compile(lambda: over_seeds(
            segments.run, (seeds, envs, update), (0, 0, None), (seeds, envs, seeds)).lower(
                learner, rollouts, jnp.int32(0)))
    checkpoint = Path(out_dir) / RESUME_DIR if out_dir is not None else None
    first_update, curves, train_s, earlier, restarts = 0, [], 0.0, [], []
    if state is not None:
        (learner, rollouts, curves, first_update, train_s, earlier,
         restarts) = restore_segment(checkpoint, state, learner, rollouts)
        print(f"resuming {config.task} {config.method} at update {first_update} of "
              f"{config.num_updates} from {checkpoint}", flush=True)
        if rollouts is None and first_update < config.num_updates:
            print(f"{checkpoint} holds no envs: they restart from fresh resets at update "
                  f"{first_update}", flush=True)
            restart, programs["restart"] = timed_compile(lambda: over_seeds(
                segments.restart, (seeds, update), (0, None), envs).lower(
                    learner, jnp.int32(first_update)))
            rollouts, restarts = restart(learner, jnp.int32(first_update)), [*restarts,
                                                                              first_update]
    compiles = earlier + [process_compiles(programs)]
    progress.started(first_update)
    began = time.perf_counter()
    for first in range(first_update, config.num_updates, checkpoint_every):
        learner, rollouts, segment_curves = step(learner, rollouts, jnp.int32(first))
        curves.append(jax.device_get(segment_curves))
        check_nonfinite_steps({"nonfinite_steps": np.concatenate(
            [part["nonfinite_steps"] for part in curves], axis=1)}, config)
        if checkpoint is not None:
            save_segment(checkpoint, config, learner, rollouts, curves,
                         first + checkpoint_every,
                         train_s + time.perf_counter() - began, compiles, restarts)
    finish, programs["evaluation"] = timed_compile(
        lambda: over_seeds(segments.finish, seeds, 0).lower(learner))
    evaluation = jax.device_get(finish(learner))
    train_s += time.perf_counter() - began - programs["evaluation"]["s"]
    curves = jax.tree.map(lambda *parts: np.concatenate(parts, axis=1), *curves)
    return evaluation._replace(curves=curves), compiles, train_s, restarts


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


