"""Host side of a training run: compile and time the one program that trains every seed,
then write what came out.

A run directory holds `results.json` (config, per-seed curves, final success per
configuration and per split, wall-clock, env steps per second, device), `tensorboard/seed_K`
scalars and `checkpoints/seed_K` (orbax: each seed's final parameters and observation
statistics, which `load_policy` turns back into a policy).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import numpy as np

from train.agent import Agent
from train.config import TrainConfig
from train.envs import make_env
from train.ppo import SPLITS, RunningStats, evaluation_ids, make_train


class Progress:
    """Prints one line per progress point once every seed has reported it."""

    def __init__(self, config: TrainConfig):
        self.config, self.pending, self.start = config, {}, time.perf_counter()

    def __call__(self, update, env_steps, success, episode_return):
        reports = self.pending.setdefault(int(update), [])
        reports.append((float(success), float(episode_return)))
        if len(reports) == self.config.seeds:
            success, returns = np.array(self.pending.pop(int(update))).T
            print(f"{self.config.task} {self.config.method} update {int(update)}/"
                  f"{self.config.num_updates} ({int(env_steps):,} env steps per seed): "
                  f"success {success.mean():.3f} [{success.min():.2f}, {success.max():.2f}], "
                  f"return {returns.mean():.1f}, {time.perf_counter() - self.start:.0f} s",
                  flush=True)


def run(config: TrainConfig, out_dir: Path | None = None) -> dict:
    """Train `config.seeds` seeds in one program; write the run directory if `out_dir`."""
    env = make_env(config.task)
    train = jax.jit(jax.vmap(make_train(config, env, Progress(config))))
    keys = jax.random.split(jax.random.PRNGKey(config.seed), config.seeds)
    start = time.perf_counter()
    compiled = train.lower(keys).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    output = jax.block_until_ready(compiled(keys))
    train_s = time.perf_counter() - start
    output = jax.device_get(output)
    check_finite(output)
    results = summarize(config, env, output, compile_s, train_s)
    if out_dir is not None:
        write_run(Path(out_dir), config, results, output)
    return results


def check_finite(output) -> None:
    """Fail loudly, naming the seed and update, if any loss or parameter went non-finite."""
    finite = np.asarray(output.curves["finite"])
    if not finite.all():
        seed, update = np.argwhere(~finite)[0]
        raise FloatingPointError(f"non-finite loss or parameters at update {update + 1} of seed "
                                 f"{seed}; lower learning_rate or check the task's physics")


def summarize(config: TrainConfig, env, output, compile_s: float, train_s: float) -> dict:
    """The run record: config, per-seed curves, final success by configuration and split."""
    ids = evaluation_ids(env)
    success = np.asarray(output.eval_success)  # (seeds, C)
    splits = [s for s in SPLITS for _ in env.split_ids(s)]
    per_split = {}
    for split in SPLITS:
        seed_means = success[:, [i for i, s in enumerate(splits) if s == split]].mean(1)
        per_split[split] = {"mean": float(seed_means.mean()), "std": float(seed_means.std()),
                            "per_seed": seed_means.round(4).tolist()}
    curves = output.curves
    env_steps = int(config.num_updates * config.env_steps_per_update)
    device = jax.devices()[0]
    agent = Agent(config, env)
    return {
        "config": dataclasses.asdict(config),
        "action_space": {"policy_outputs": agent.num_outputs, "controllers": env.num_controllers,
                         "policy_input_size": agent.input_size,
                         "policy_steps_per_env_step": config.policy_steps_per_env_step},
        "device": device.device_kind, "platform": device.platform,
        "compile_s": round(compile_s, 2), "train_s": round(train_s, 2),
        "env_steps_per_seed": env_steps,
        "env_steps_per_s": round(config.seeds * env_steps / train_s, 1),
        "curves": {"env_steps": np.asarray(curves["env_steps"][0]).tolist(),
                   **{k: np.asarray(curves[k]).round(4).tolist() for k in
                      ("success", "return", "episodes", "entropy", "value_loss", "approx_kl")}},
        "final": {"per_split": per_split,
                  "per_config": {f"{splits[j]}/{env.config_names[i]}": success[:, j].round(4).tolist()
                                 for j, i in enumerate(ids)}},
    }


def write_run(out_dir: Path, config: TrainConfig, results: dict, output) -> None:
    """results.json, then tensorboard scalars and orbax checkpoints of each seed."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "results.json").write_text(json.dumps(results, indent=1))
    import orbax.checkpoint as ocp
    from tensorboardX import SummaryWriter

    steps = results["curves"]["env_steps"]
    checkpointer = ocp.StandardCheckpointer()
    for seed in range(config.seeds):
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
    agent = Agent(config, make_env(config.task))
    state = ocp.StandardCheckpointer().restore((Path(run_dir) / "checkpoints" /
                                                f"seed_{seed}").resolve())
    return agent, state["params"], RunningStats(**state["obs_stats"])
