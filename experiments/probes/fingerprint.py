"""python -m experiments.probes.fingerprint [--programs] [--out FILE]

Trains a few methods of each block task for two updates at a fixed small config (two
seeds, CPU-sized), and runs a short episode of every built-in task's scripted policy and
of EE-Space actions, and writes a SHA-256 of every output array (parameters, curves,
evaluation; the rollouts' states) with the readable curves: two revisions that give the
same file compute bit-identical runs. Used to show that a restructuring changed no number.
With `--programs`, it hashes the programs instead (the jaxprs of every task's reset, step
and step_selection and of those training runs; traced, nothing compiled or run: a minute
or two): two revisions that give the same file trace the same programs.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import hashlib
import json
import sys
from pathlib import Path

RUNS = {"blockfit": ("ee-space", "3-priority", "exp-single", "exp-features"),
        "blockpush": ("ee-space", "exp-multi")}
ROLLOUTS = ("blockfit", "blockpush", "door", "hexscrew")  # tasks with a scripted policy
ROLLOUT_STEPS = 3  # policy steps of each kind


def fingerprint(task: str, method: str) -> dict:
    import jax
    import numpy as np

    from train import ppo
    from train.config import make_config
    from train.envs import make_env

    config = make_config(task, method, "cpu", seeds=2, num_envs=4, num_steps=4,
                         num_minibatches=2, total_env_steps=32, eval_episodes=1)
    output = jax.jit(jax.vmap(ppo.make_train(config, make_env(task))))(
        jax.random.split(jax.random.PRNGKey(0), 2))
    return {"sha256": hashes(output),
            "success": np.asarray(output.curves["success"]).round(6).tolist(),
            "return": np.asarray(output.curves["return"]).round(6).tolist(),
            "eval_success": np.asarray(output.eval_success).round(6).tolist()}


def hashes(tree) -> dict:
    """SHA-256 (16 hex digits) of every array of `tree`, by its path."""
    import jax
    import numpy as np

    leaves = jax.tree_util.tree_leaves_with_path(jax.device_get(tree))
    return {jax.tree_util.keystr(path): hashlib.sha256(np.ascontiguousarray(leaf).tobytes()
                                                       ).hexdigest()[:16]
            for path, leaf in leaves}


def rollout_fingerprint(task: str) -> dict:
    """Hashes of the states of two envs (the first train and the first test-large
    configuration) after a reset, `ROLLOUT_STEPS` scripted selections and as many fixed
    EE-Space actions: resets, control loop, metrics, reward, observation and time limit."""
    import jax
    import jax.numpy as jnp

    import tasks
    from tasks.base import SPLITS

    env = tasks.make(task)
    ids = jnp.array([env.split_ids(SPLITS[0])[0], env.split_ids(SPLITS[-1])[0]])
    actions = jnp.linspace(-1.0, 1.0, ROLLOUT_STEPS * env.action_size).reshape(
        ROLLOUT_STEPS, 1, env.action_size) * jnp.array([[1.0], [-0.5]])

    def run(keys):
        state = jax.vmap(env.reset_to)(keys, ids)
        states = [state]
        for _ in range(ROLLOUT_STEPS):
            state = jax.vmap(env.step_selection)(state, jax.vmap(env.scripted_policy)(state))
            states.append(state)
        for action in actions:
            state = jax.vmap(env.step)(state, action)
            states.append(state)
        return [(s.obs, s.reward, s.done, s.metrics, s.info, s.pipeline_state.qpos,
                 s.pipeline_state.qvel) for s in states]

    return {"sha256": hashes(jax.jit(run)(jax.random.split(jax.random.PRNGKey(0), 2)))}


def program_fingerprints() -> dict:
    """SHA-256 (16 hex digits) of the jaxpr text of every `ROLLOUTS` task's reset, step and
    step_selection, and of each `RUNS` training program at `fingerprint`'s config."""
    import jax
    import jax.numpy as jnp

    import tasks
    from train import ppo
    from train.config import make_config
    from train.envs import make_env

    digest = lambda f, *args: hashlib.sha256(str(jax.make_jaxpr(f)(*args)).encode()
                                             ).hexdigest()[:16]
    key, result = jax.random.PRNGKey(0), {}
    for task in ROLLOUTS:
        env = tasks.make(task)
        state = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(env.reset, key))
        result[f"{task}/programs"] = {
            "reset": digest(env.reset, key),
            "step": digest(env.step, state, jnp.zeros(env.action_size)),
            "step_selection": digest(env.step_selection, state, jnp.zeros(3, jnp.int32))}
    for task, methods in RUNS.items():
        for method in methods:
            config = make_config(task, method, "cpu", seeds=2, num_envs=4, num_steps=4,
                                 num_minibatches=2, total_env_steps=32, eval_episodes=1)
            result[f"{task}/{method}/program"] = digest(
                jax.vmap(ppo.make_train(config, make_env(task))), jax.random.split(key, 2))
    return result


def main(argv: list[str] | None = None) -> int:
    from train.cli import entry_parser

    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("--programs", action="store_true",
                        help="hash the traced programs instead of running them")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.programs:
        result = program_fingerprints()
    else:
        result = {f"{task}/{method}": fingerprint(task, method)
                  for task, methods in RUNS.items() for method in methods}
        result.update({f"{task}/rollout": rollout_fingerprint(task) for task in ROLLOUTS})
    text = json.dumps(result, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
