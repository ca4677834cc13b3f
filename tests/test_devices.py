"""Several devices (train/run.py: `shard_map` over a seeds x envs mesh): whole seeds per
device give the single-device numbers; one seed's envs split over 4 devices keep one set
of parameters, count every env's observations and still learn, in segments as in one
piece. Run in a subprocess with 4 forced host devices, since the device count is fixed
when JAX starts."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = """
import json, jax, numpy as np
from train.config import make_config
from train.envs import make_env
from train.run import compile_train, train_mesh
config = make_config("reach1d", "exp-single", "cpu", seeds=4, num_envs=8, num_steps=10,
                     num_minibatches=2, total_env_steps=400, eval_episodes=4)
env, report = make_env("reach1d"), {}
for name, devices in (("one", jax.devices()[:1]), ("four", jax.devices())):
    compiled, keys, mesh, _ = compile_train(config, env, None, train_mesh(config, devices))
    out = jax.device_get(compiled(keys))
    report[name] = {"devices": int(mesh.devices.size),
                    "curves": {k: np.asarray(v).tolist() for k, v in out.curves.items()},
                    "eval_success": np.asarray(out.eval_success).tolist(),
                    "params": [np.asarray(p).tolist() for p in jax.tree.leaves(out.params)]}

# One seed, its 32 envs split over the 4 devices.
from jax.sharding import PartitionSpec
from train import ppo
config = make_config("reach1d", "ee-space", "cpu", seeds=1, num_envs=32, total_env_steps=32_000)
compiled, keys, mesh, _ = compile_train(config, env)
out = jax.device_get(compiled(keys))
copies = jax.jit(jax.shard_map(jax.vmap(ppo.make_train(config, env, env_shards=4)), mesh=mesh,
                               in_specs=PartitionSpec("seeds"),
                               out_specs=PartitionSpec(("seeds", ppo.ENV_AXIS)),
                               check_vma=False))(keys)
report["split"] = {"mesh": dict(mesh.shape), "eval_success": np.asarray(out.eval_success).tolist(),
                   "first_success": float(np.asarray(out.curves["success"])[0, 0]),
                   "obs_count": float(out.obs_stats.count[0]),
                   "observed": config.num_updates * config.num_envs * config.num_steps,
                   "copies_equal": all(bool((np.asarray(leaf) == np.asarray(leaf)[:1]).all())
                                       for leaf in jax.tree.leaves(copies.params)),
                   "copies": int(jax.tree.leaves(copies.params)[0].shape[0])}

# The same seed's envs split over the 4 devices, trained in segments that end mid-episode
# (their envs carried across) and in one piece.
from train import run as train_run
config = make_config("reach1d", "ee-space", "cpu", seeds=1, num_envs=32, num_steps=7,
                     num_minibatches=2, total_env_steps=896, eval_episodes=4)
pieces = train_run.run(config, checkpoint_every=2)
whole = train_run.run(config)
report["segments"] = {"mesh": dict(train_mesh(config).shape),
                      "curves_equal": pieces["curves"] == whole["curves"],
                      "final_equal": pieces["final"] == whole["final"],
                      "env_restarts": pieces["env_restarts"]}
print(json.dumps(report))
"""


@pytest.fixture(scope="module")
def report():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_seeds_on_four_devices_match_one_device(report):
    one, four = report["one"], report["four"]
    assert (one["devices"], four["devices"]) == (1, 4)
    assert one["eval_success"] == four["eval_success"]
    for name in ("success", "return", "episodes", "env_steps"):
        assert one["curves"][name] == four["curves"][name], name
    # Parameters agree to float32 rounding: XLA vectorises a batch of 4 seeds and of 1 seed
    # differently, so the last bits of a matmul may differ.
    for a, b in zip(one["params"], four["params"]):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)


def test_one_seed_split_over_four_devices_learns_with_one_set_of_parameters(report):
    split = report["split"]
    assert split["mesh"] == {"seeds": 1, "envs": 4}
    assert split["copies"] == 4 and split["copies_equal"]
    assert split["obs_count"] == pytest.approx(split["observed"], abs=1e-3)
    assert split["first_success"] < 0.5  # as tests/test_ppo.py's single-device reach1d run
    assert np.min(split["eval_success"]) >= 0.95, split["eval_success"]


def test_two_hosts_train_as_one_and_match_a_single_host_run(tmp_path):
    """Two processes joined by jax.distributed (2 CPU devices each, `--distributed`) train
    4 seeds over the 4 devices; the first host writes the run, with the curves and success
    of a one-process run."""
    with socket.socket() as probe:
        probe.bind(("localhost", 0))
        port = probe.getsockname()[1]
    args = ["-m", "train", "--task", "reach1d", "--method", "exp-single", "--seeds", "4",
            "--preset", "cpu", "--set", "total_env_steps=1600"]
    hosts = [subprocess.Popen(
        [sys.executable, *args, "--distributed", "--out", str(tmp_path / "two")], cwd=ROOT,
        env={**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
             "JAX_COORDINATOR_ADDRESS": f"localhost:{port}", "JAX_NUM_PROCESSES": "2",
             "JAX_PROCESS_ID": str(index)},
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for index in range(2)]
    logs = [host.communicate(timeout=900)[0] for host in hosts]
    assert [host.returncode for host in hosts] == [0, 0], logs[0][-2000:] + logs[1][-2000:]
    single = subprocess.run([sys.executable, *args, "--out", str(tmp_path / "one")], cwd=ROOT,
                            capture_output=True, text=True, timeout=900)
    assert single.returncode == 0, single.stderr[-2000:]
    two, one = (json.loads((tmp_path / name / "results.json").read_text())
                for name in ("two", "one"))
    assert (two["num_devices"], one["num_devices"]) == (4, 1)
    assert two["final"] == one["final"]
    for name in ("success", "return", "episodes", "env_steps"):
        assert two["curves"][name] == one["curves"][name], name
    assert "update 2/2" in logs[0] and "update 2/2" in logs[1]  # each host reports progress


def test_a_seed_split_over_four_devices_trains_in_segments_as_in_one_piece(report):
    """Each device's share of the envs carries across the segments' boundaries (mid-episode
    here): the run in segments is the run in one piece."""
    segments = report["segments"]
    assert segments["mesh"] == {"seeds": 1, "envs": 4}
    assert segments["curves_equal"] and segments["final_equal"]
    assert segments["env_restarts"] == []
