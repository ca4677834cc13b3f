"""python -m experiments.probes.scripted --task blockfit [--split train] [--starts 64]
[--impls jax warp] [--native] [--set K=V] [--out FILE]

Runs a task's hand-written controller-selection policy (`Task.scripted_policy`, the proof
that a task is solvable with its controllers) and prints its success per configuration:
under each MJX implementation on the same starts and, with `--native`, under MuJoCo's own
physics (`task.simulator=native`: the C library with its default solver settings), the
reference both MJX implementations approximate; `--set` changes a key of the task's
config (its solver iterations, say) for all of them.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import dataclasses
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import tasks
from tasks import physics
from tasks.base import finite_step, has_hook
from train.cli import add_task_arguments, entry_parser, experiment_task_settings
from train.record import code_revision, write_record


class Episodes(NamedTuple):
    """What became of a batch of episodes: each solved (success before its end), each gone
    non-finite (an observation or reward not finite before its end: its physics or
    controllers blew up, a failure to report rather than count silently), and each run
    out of the physics' contact room before its end (`tasks.physics`)."""

    solved: jax.Array
    nonfinite: jax.Array
    overflowed: jax.Array


def episode_outcomes(env, act, keys: jax.Array, config_ids: jax.Array) -> Episodes:
    """The `Episodes` of a batch (one reset key and configuration id each), with
    `act(states, key) -> states` stepping the whole batch once a policy step; an episode
    counts until its first `done`."""
    states = jax.vmap(env.reset_to)(keys, config_ids)

    def step(carry, key):
        states, alive, outcomes = carry
        states = act(states, key)
        now = Episodes(states.metrics["success"] > 0, ~finite_step(states),
                       states.metrics["overflow"] > 0)
        outcomes = jax.tree.map(lambda seen, new: seen | (alive & new), outcomes, now)
        return (states, alive & (states.done == 0), outcomes), None

    none = jnp.zeros(len(config_ids), bool)
    (_, _, outcomes), _ = jax.lax.scan(step, (states, ~none, Episodes(none, none, none)),
                                       jax.random.split(jax.random.PRNGKey(1),
                                                        env.episode_length))
    return outcomes


def scripted_act(env):
    """`episode_outcomes`' `act` for the task's scripted policy."""
    step = jax.vmap(lambda state: env.step_selection(state, env.scripted_policy(state)))
    return lambda states, key: step(states)


def start_keys(config_ids, starts: int, seed: int = 0) -> jax.Array:
    """The reset keys of `starts` starts on each configuration of `config_ids`, one row
    per configuration: every physics compared draws the same starts from them."""
    keys = jax.random.split(jax.random.PRNGKey(seed), len(config_ids) * starts)
    return keys.reshape(len(config_ids), starts, *keys.shape[1:])


MAX_BATCH = 2048  # episodes of one program call: larger ones hang XLA's CPU backend more
#                   often (jaxlib's batched LAPACK Cholesky deadlocks in its thread pool)


def evaluated_ids(env, split: str | None) -> np.ndarray:
    """The configuration ids `success_per_config` evaluates: those of `split`, or every
    configuration where None."""
    return (np.arange(len(env.config_names)) if split is None
            else np.asarray(env.split_ids(split)))


def episodes_per_call(num_configs: int, starts: int) -> int:
    """Episodes of one program call of `success_per_config`: every configuration's starts
    where they number MAX_BATCH or fewer, else one configuration's. Warp's contact room
    (`max_envs`) is sized for this batch."""
    return num_configs * starts if num_configs * starts <= MAX_BATCH else starts


def success_per_config(env, starts: int, seed: int = 0, split: str | None = "train"
                       ) -> dict[str, float]:
    """Success rate of the task's scripted policy on each configuration of `split` (every
    configuration where None); an episode that ran out of contact room or went non-finite
    raises instead of counting. The configurations' episodes run as one batch through one
    compiled program where they number MAX_BATCH or fewer, else one configuration a
    batch."""
    run = jax.jit(lambda k, c: episode_outcomes(env, scripted_act(env), k, c))
    config_ids = evaluated_ids(env, split)
    keys = start_keys(config_ids, starts, seed)
    together = episodes_per_call(len(config_ids), starts) == len(config_ids) * starts
    groups = ([np.arange(len(config_ids))] if together
              else [np.array([i]) for i in range(len(config_ids))])
    rates = {}
    for group in groups:
        solved, nonfinite, overflowed = run(keys[group].reshape(-1, *keys.shape[2:]),
                                            jnp.repeat(jnp.asarray(config_ids[group]), starts))
        if jnp.any(overflowed):
            raise RuntimeError(f"{int(overflowed.sum())} scripted episodes ran out of contact "
                               f"room under impl={env.impl}; raise contacts_per_world")
        if jnp.any(nonfinite):
            raise RuntimeError(f"{int(nonfinite.sum())} scripted episodes went non-finite "
                               f"under impl={env.impl} (physics or controllers blew up)")
        for config_id, rate in zip(config_ids[group], np.asarray(solved).reshape(-1, starts)):
            rates[env.config_names[config_id]] = float(rate.mean())
    return rates


def main(argv: list[str] | None = None) -> None:
    parser = entry_parser(__spec__.name, __doc__)
    add_task_arguments(parser, "override a key of the task's config (e.g. "
                       "solver_iterations=8) for every physics compared", default="blockfit")
    parser.add_argument("--split", default="train")
    parser.add_argument("--starts", type=int, default=64, help="starts per configuration")
    parser.add_argument("--impls", nargs="+", default=["jax"], choices=physics.IMPLS,
                        help="MJX implementations to compare, each on the same starts")
    parser.add_argument("--native", action="store_true",
                        help="also run the starts with MuJoCo's own physics "
                             "(task.simulator=native)")
    parser.add_argument("--out", type=Path, help="write the rates per impl as JSON here")
    args = parser.parse_args(argv)
    try:
        tasks.spec(args.task)
    except ValueError as error:
        parser.error(str(error))
    overrides = experiment_task_settings(parser, args.task, args.overrides)
    make = lambda impl="jax", max_envs=1: tasks.make(args.task, args.split, impl, max_envs,
                                                   **overrides)
    rates, jax_env = {}, make()
    if not has_hook(jax_env, "scripted_policy"):
        parser.error(f"task {args.task!r} has no scripted policy")
    batch = episodes_per_call(len(evaluated_ids(jax_env, args.split)), args.starts)
    runs = [(impl, lambda impl=impl: success_per_config(
        jax_env if impl == "jax" else make(impl, batch), args.starts, split=args.split))
        for impl in args.impls]
    if args.native:
        runs.append(("native", lambda: success_per_config(
            tasks.make(args.task, args.split, **{**overrides, "simulator": "native"}),
            args.starts, split=args.split)))
    for physics_name, run in runs:
        rates[physics_name] = run()
        for name, rate in rates[physics_name].items():
            print(f"{args.task} {args.split} config {name} {physics_name}: scripted success "
                  f"{rate:.3f}", flush=True)
        print(f"{args.task} {args.split} {physics_name}: mean scripted success "
              f"{np.mean(list(rates[physics_name].values())):.3f} over {args.starts} starts per "
              f"configuration", flush=True)
    if args.out:
        device = jax.devices()[0]
        write_record(args.out, {"task": args.task, "split": args.split,
                                "starts": args.starts, "device": device.device_kind,
                                "revision": code_revision(),
                                "configurations": tasks.configuration_digest(args.task),
                                "task_config": dataclasses.asdict(jax_env.settings),
                                "success": rates})


if __name__ == "__main__":
    main()
