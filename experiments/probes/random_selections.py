"""`python -m experiments.probes.random_selections --task hexscrew [--envs 32] [--set key=value]
[--fix SLOT=CONTROLLER] [--slots N]`: what uniformly random controller selections reach in
one episode, the exploration a selection policy starts from and the floor a trained one
must beat: the share of episodes that succeed, their mean return (the rewards up to each
episode's end), and each of the task's metrics at the start and at its best (lowest and
highest) over the episode, as means over the envs (train configurations in turn).
`--fix 0=NAME` holds priority slot 0 (the highest) at controller NAME at every step, the
other slots random: what a policy that has learnt that much of a selection reaches.
`--slots 1` draws one controller a step and leaves the other slots null: random single
controllers, 1-Ctrlr's action space (3, the default: random triples). `--record PATH`
writes the figures as JSON (with the `--set` keys, the task's config, configuration digest
and code revision), which `make report` sets beside the paper's trained methods.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import tasks
from objctrl.compose import NUM_SLOTS
from train.cli import add_task_arguments, entry_parser, experiment_task_settings
from train.record import code_revision, write_record


def random_episode(env, envs: int, key: jax.Array, fixed: dict[int, int] | None = None,
                   slots: int = NUM_SLOTS) -> tuple[dict, dict, np.ndarray]:
    """(metrics after reset, metrics after every policy step, stacked, each episode's
    return) of `envs` episodes of uniformly random selections on the train
    configurations, one jitted scan: the first `slots` priority slots draw a controller
    each, the others hold the null controller (index 0); `fixed` maps priority slots to
    the controller index each holds throughout. An episode's return sums its rewards up to
    the step that ends it (success or failure; the steps after it are not part of the
    episode)."""
    reset_key, order_key = jax.random.split(key)
    ids = jnp.asarray(env.split_ids("train"))[jnp.arange(envs) % len(env.split_ids("train"))]
    orders = jax.random.randint(order_key, (env.episode_length, envs, NUM_SLOTS), 0,
                                env.num_controllers)
    orders = orders.at[:, :, slots:].set(0)
    for slot, index in (fixed or {}).items():
        orders = orders.at[:, :, slot].set(index)
    step = jax.vmap(env.step_selection)

    def episode(states, orders):
        def body(carry, order):  # the return as train.ppo.evaluate sums it
            states, alive, total = carry
            states = step(states, order)
            total = total + jnp.where(alive, states.reward, 0.0)
            return (states, alive & (states.done == 0), total), states.metrics
        start = (states, jnp.ones(envs, bool), jnp.zeros(envs))
        (_, _, total), metrics = jax.lax.scan(body, start, orders)
        return states.metrics, metrics, total

    states = jax.vmap(env.reset_to)(jax.random.split(reset_key, envs), ids)
    return jax.device_get(jax.jit(episode)(states, orders))


def fixed_slots(pairs: list[str], names: tuple[str, ...]) -> dict[int, int] | str:
    """{slot: controller index} of `--fix SLOT=NAME` pairs, or what is wrong with one."""
    fixed = {}
    for pair in pairs:
        slot, _, name = pair.partition("=")
        if slot not in [str(k) for k in range(NUM_SLOTS)] or name not in names:
            return (f"--fix {pair!r}: expected SLOT=CONTROLLER, SLOT 0 to {NUM_SLOTS - 1}, "
                    f"CONTROLLER one of {', '.join(names)}")
        fixed[int(slot)] = names.index(name)
    return fixed


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    add_task_arguments(parser, "a key of the task's config")
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fix", action="append", default=[], metavar="SLOT=CONTROLLER",
                        help="hold priority slot SLOT (0 = highest) at CONTROLLER")
    parser.add_argument("--slots", type=int, default=NUM_SLOTS, choices=range(1, NUM_SLOTS + 1),
                        help="priority slots that draw a controller (the rest null)")
    parser.add_argument("--record", type=Path, help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    settings = experiment_task_settings(parser, args.task, args.overrides)
    env = tasks.make(args.task, **settings)
    if not env.num_controllers:
        parser.error(f"task {args.task!r} has no controllers to select")
    fixed = fixed_slots(args.fix, env.controller_names)
    if isinstance(fixed, str):
        parser.error(fixed)
    began = time.perf_counter()
    start, steps, returns = random_episode(env, args.envs, jax.random.PRNGKey(args.seed), fixed,
                                           args.slots)
    success = float(np.mean(steps["success"].max(0) > 0))
    print(f"{args.task}: {args.envs} episodes of {env.episode_length} random selections "
          f"of {args.slots} controller{'s' if args.slots > 1 else ''} a step "
          f"({time.perf_counter() - began:.0f} s): success in {success:.3f} of them, return "
          f"{np.mean(returns):.4g} (sd {np.std(returns):.3g})")
    if args.record:
        write_record(args.record, {
            "config": {"task": args.task, "slots": args.slots, "envs": args.envs,
                       "seed": args.seed, "fixed": args.fix, "set": args.overrides},
            "task_config": tasks.task_settings(args.task, **settings),
            "configurations": tasks.configuration_digest(args.task),
            "revision": code_revision(), "success": success,
            "return_mean": float(np.mean(returns)), "return_sd": float(np.std(returns))})
        print(f"wrote {args.record}")
    for name in sorted(steps):
        if name in ("success", "overflow"):
            continue
        print(f"  {name}: start {np.mean(start[name]):.4g}, lowest {np.mean(steps[name].min(0)):.4g}"
              f", highest {np.mean(steps[name].max(0)):.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
