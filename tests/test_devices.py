"""Seeds spread over several devices (train/run.py: `shard_map` over a seed mesh) give the
single-device numbers. Run in a subprocess with 4 forced host devices, since the device
count is fixed when JAX starts."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = """
import json, jax, numpy as np
from train.config import make_config
from train.envs import make_env
from train.run import compile_train
config = make_config("reach1d", "exp-single", "cpu", seeds=4, num_envs=8, num_steps=10,
                     num_minibatches=2, total_env_steps=400, eval_episodes=4)
env, report = make_env("reach1d"), {}
for name, devices in (("one", jax.devices()[:1]), ("four", jax.devices())):
    compiled, keys, mesh = compile_train(config, env, None, devices)
    out = jax.device_get(compiled(keys))
    report[name] = {"devices": int(mesh.devices.size),
                    "curves": {k: np.asarray(v).tolist() for k, v in out.curves.items()},
                    "eval_success": np.asarray(out.eval_success).tolist(),
                    "params": [np.asarray(p).tolist() for p in jax.tree.leaves(out.params)]}
print(json.dumps(report))
"""


def test_seeds_on_four_devices_match_one_device():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    one, four = report["one"], report["four"]
    assert (one["devices"], four["devices"]) == (1, 4)
    assert one["eval_success"] == four["eval_success"]
    for name in ("success", "return", "episodes", "env_steps"):
        assert one["curves"][name] == four["curves"][name], name
    # Parameters agree to float32 rounding: XLA vectorises a batch of 4 seeds and of 1 seed
    # differently, so the last bits of a matmul may differ.
    for a, b in zip(one["params"], four["params"]):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
