"""python -m experiments.fingerprint [--out FILE]

Trains a few methods of each block task for two updates at a fixed small config (two
seeds, CPU-sized) and writes a SHA-256 of every output array (parameters, curves,
evaluation) with the readable curves: two revisions that give the same file compute
bit-identical runs. Used to show that a restructuring changed no number.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse
import hashlib
import json
import sys
from pathlib import Path

RUNS = {"blockfit": ("ee-space", "3-priority", "exp-single", "exp-features"),
        "blockpush": ("ee-space", "exp-multi")}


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
    leaves = jax.tree_util.tree_leaves_with_path(jax.device_get(output))
    digest = {jax.tree_util.keystr(path): hashlib.sha256(np.ascontiguousarray(leaf).tobytes()
                                                          ).hexdigest()[:16]
              for path, leaf in leaves}
    return {"sha256": digest,
            "success": np.asarray(output.curves["success"]).round(6).tolist(),
            "return": np.asarray(output.curves["return"]).round(6).tolist(),
            "eval_success": np.asarray(output.eval_success).round(6).tolist()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[2])
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    result = {f"{task}/{method}": fingerprint(task, method)
              for task, methods in RUNS.items() for method in methods}
    text = json.dumps(result, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
