"""`python -m experiments.probes.key_slip [--starts 4] [--steps 15] [--set key=value]`:
whether a
held screw holds Hex-Screw's key. From the declared start inside the socket, above the
lock's depth (the screw held), the key is turned (no-vertical-move, keep-vertical,
rotate-cw) for `--steps` policy steps; per size, the largest turn of the key relative to
the screw, against the turn the socket's clearance allows
(`tasks.franka.hexscrew.key_free_play_deg`). Beyond it the key presses into the walls by
the contacts' give; past 30 deg (half the hexagon's period) its corners have been ground
through them.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import tasks
from tasks.franka.hexscrew import key_free_play_deg
from train.cli import entry_parser, experiment_task_settings

IN_SOCKET = {"start_above_socket": -0.006, "start_joint_noise": 0.005}


def fixed_selections(env, sequence: jax.Array, starts: int, steps: int, key: jax.Array,
                     observe, config_ids=None):
    """`observe(start, state)` after each of `steps` policy steps of `sequence` (period x
    N_c selections, repeated), from `starts` resets of each of `config_ids` (default every
    configuration), all in one program: leaves of (configurations x starts, steps, ...)."""
    ids = np.arange(len(env.config_names)) if config_ids is None else np.asarray(config_ids)
    configs = jnp.repeat(jnp.asarray(ids), starts)

    def run(key, config_id):
        start = env.reset_to(key, config_id)

        def step(state, k):
            state = env.step_selection(state, sequence[k % sequence.shape[0]])
            return state, observe(start, state)
        return jax.lax.scan(step, start, jnp.arange(steps))[1]

    return jax.jit(jax.vmap(run))(jax.random.split(key, len(configs)), configs)


def key_turn_in_socket(env, starts: int, steps: int, key: jax.Array) -> np.ndarray:
    """(configurations, starts): the largest |key yaw - screw angle| (deg) over `steps`
    policy steps of a held turn from each start, every configuration in one program."""
    i = env.controller_index
    order = jnp.array([[i("no-vertical-move"), i("keep-vertical"), i("rotate-cw")]])
    slip = fixed_selections(env, order, starts, steps, key, lambda _, state: env.key_yaw(
        state.pipeline_state) - env.screw_angle(state.pipeline_state))
    return np.degrees(np.abs(np.asarray(slip)).max(axis=1)).reshape(-1, starts)


def seated_command_line(module: str, doc: str, starts: int, steps: int,
                        argv: list[str] | None) -> tuple[argparse.Namespace, object]:
    """(arguments, env) of a command that runs Hex-Screw from the in-socket start
    (`IN_SOCKET`): `--starts`, `--steps`, `--seed` and `--set` keys of its config, each
    checked before anything compiles."""
    parser = entry_parser(module, doc)
    parser.add_argument("--starts", type=int, default=starts)
    parser.add_argument("--steps", type=int, default=steps)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="a key of Hex-Screw's config")
    args = parser.parse_args(argv)
    settings = experiment_task_settings(parser, "hexscrew", args.overrides, IN_SOCKET)
    return args, tasks.make("hexscrew", **settings)


def main(argv: list[str] | None = None) -> int:
    args, env = seated_command_line(__spec__.name, __doc__, 4, 15, argv)
    turns = key_turn_in_socket(env, args.starts, args.steps, jax.random.PRNGKey(args.seed))
    play = key_free_play_deg(env.settings.socket_clearance)
    print(f"hexscrew: the key's largest turn in a held socket, {args.steps} policy steps of "
          f"(no-vertical-move, keep-vertical, rotate-cw); the clearance allows {play:.1f} deg")
    for name, row in zip(env.config_names, turns):
        print(f"  {name}: {' '.join(f'{t:.1f}' for t in row)} deg"
              f"{'  (through the walls)' if row.max() > 30.0 else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
