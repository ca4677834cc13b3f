"""Why `make bench` times chained rollouts: one batched `step_selection` from fresh resets
against the same compiled step from states a few random-selection steps on.

MJX's JAX constraint solver is a `while_loop` that stops once every env of the batch has
converged, so a step's cost depends on the contacts in its batch. Prints, per block task,
both times and the share of envs then touching something:
`python -m experiments.speed.solver_cost [--batch 64] [--steps 6]`.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()


import jax
import numpy as np

from experiments.speed.bench import reset_batch, time_call
import tasks
from train.cli import entry_parser


def fresh_against_rolled(task: str, batch: int, steps: int) -> dict:
    """Seconds of one batched step from reset states and from states `steps` random
    selections on (no resets), and the share of envs with constraint force by then."""
    env = tasks.make(task)
    fresh, _ = reset_batch(env, batch)
    step = jax.jit(jax.vmap(env.step_selection))
    orders = lambda seed: jax.random.randint(jax.random.PRNGKey(seed), (batch, 3), 0,
                                             env.num_controllers)
    rolled = fresh
    for t in range(steps):
        rolled = step(rolled, orders(t + 1))
    touching = np.abs(np.asarray(rolled.pipeline_state.qfrc_constraint)).sum(-1) > 1e-6
    return {"fresh_s": time_call(step, fresh, orders(0), repeats=5)[1],
            "rolled_s": time_call(step, rolled, orders(0), repeats=5)[1],
            "touching": float(touching.mean())}


def main(argv: list[str] | None = None) -> None:
    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--tasks", nargs="+", default=["blockfit", "blockpush"])
    args = parser.parse_args(argv)
    for task in args.tasks:
        r = fresh_against_rolled(task, args.batch, args.steps)
        print(f"{task} x{args.batch} on {jax.devices()[0].device_kind}: one step from fresh "
              f"resets {r['fresh_s'] * 1e3:.0f} ms, after {args.steps} random-selection steps "
              f"{r['rolled_s'] * 1e3:.0f} ms ({r['rolled_s'] / r['fresh_s']:.2f}x); envs "
              f"touching something by then {r['touching']:.2f}", flush=True)


if __name__ == "__main__":
    main()
