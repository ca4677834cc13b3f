"""`python -m experiments.probes.selection_sequences [--starts 8] [--steps 260] [--set
key=value]`:
how far fixed controller sequences turn Hex-Screw's screw from the key seated in the
socket (the declared in-socket start of `experiments.probes.key_slip`), under the task's
execution. One controller a step, 1-Ctrlr's action space: force-down and rotate-cw
alternating, and two force-down steps before each rotate-cw; beside them the held triple
(force-down, keep-vertical, rotate-cw) that the scripted policy turns with. Per sequence
and size: the screw's turn after `--steps` policy steps (the target is -70 deg) and how
many starts reached the target. `--set compose_every=10` runs the original experiments'
window (a composed delta held for ten control steps) instead of ours.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import jax
import jax.numpy as jnp
import numpy as np

from experiments.probes.key_slip import fixed_selections, seated_command_line
from objctrl.actions import single_controller


def sequences(env) -> dict[str, jax.Array]:
    """Each sequence's selections (period, N_c), repeated for the episode."""
    i = env.controller_index
    press, turn = single_controller(i("force-down")), single_controller(i("rotate-cw"))
    return {"force-down, rotate-cw": jnp.stack([press, turn]),
            "force-down x2, rotate-cw": jnp.stack([press, press, turn]),
            "held (force-down, keep-vertical, rotate-cw)": jnp.array(
                [[i("force-down"), i("keep-vertical"), i("rotate-cw")]])}


def screw_turns(env, sequence: jax.Array, starts: int, steps: int, key: jax.Array,
                config_ids=None) -> tuple[np.ndarray, np.ndarray]:
    """(turn (configurations, starts) in deg after `steps` policy steps of `sequence`,
    whether each start succeeded at some step) on `config_ids` (default every
    configuration), all in one program (`fixed_selections`)."""
    turn, success = fixed_selections(
        env, sequence, starts, steps, key, lambda start, state: (
            state.metrics["screw_angle"] - start.metrics["screw_angle"],
            state.metrics["success"]), config_ids)
    return (np.degrees(np.asarray(turn)[:, -1]).reshape(-1, starts),
            np.asarray(success).max(axis=1).reshape(-1, starts) > 0)


def main(argv: list[str] | None = None) -> int:
    args, env = seated_command_line(__spec__.name, __doc__, 8, 260, argv)
    print(f"hexscrew from the seated key, {args.steps} policy steps, {args.starts} starts a "
          f"size, compose_every={env.settings.compose_every}: the screw's turn (deg; target "
          f"{env.settings.screw_target_deg:g}), solved starts")
    for name, sequence in sequences(env).items():
        turn, solved = screw_turns(env, sequence, args.starts, args.steps,
                                   jax.random.PRNGKey(args.seed))
        print(f"  {name}: solved {int(solved.sum())} of {solved.size}")
        for config, row in zip(env.config_names, turn):
            print(f"    {config}: mean {row.mean():.1f}, least {row.max():.1f}, "
                  f"most {row.min():.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
