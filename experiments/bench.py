"""`make bench`: measured throughput of objctrl's programs on this machine's device.

Prints one line per measurement and writes them, with the device's name, to
experiments/results/bench/<device>.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import objctrl
from objctrl.compose import compose

RESULTS = Path(__file__).parent / "results" / "bench"


def time_call(fn, *args, repeats: int = 20) -> tuple[float, float]:
    """(compile seconds, median seconds per call) of a jitted function."""
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return compile_s, float(np.median(times))


def bench_compose(batch: int = 4096, n_controllers: int = 40) -> dict:
    """jit(vmap(compose)) over `batch` random banks of `n_controllers`: selections/s."""
    from tests.banks import random_batch  # the same random banks the tests check

    inputs = random_batch(np.random.default_rng(0), batch, n_controllers)
    inputs = jax.device_put(inputs)
    compile_s, seconds = time_call(jax.jit(jax.vmap(compose)), *inputs)
    return {"name": "compose", "batch": batch, "controllers": n_controllers,
            "compile_s": round(compile_s, 3), "selections_per_s": batch / seconds}


def bench_env(task: str, batch: int, repeats: int = 5) -> dict:
    """Batched `step_selection` with random selections: policy and physics steps/s."""
    from tasks import block

    env = block.make(task)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    configs = jnp.asarray(env.config_ids)[jnp.arange(batch) % len(env.config_ids)]
    reset = jax.jit(jax.vmap(env.reset_to))
    step = jax.jit(jax.vmap(env.step_selection))
    start = time.perf_counter()
    state = jax.block_until_ready(reset(keys, configs))
    reset_compile_s = time.perf_counter() - start
    orders = jax.random.randint(jax.random.PRNGKey(1), (batch, 3), 0, env.num_controllers)
    step_compile_s, seconds = time_call(step, state, orders, repeats=repeats)
    physics_per_step = env.config.control_steps * env.config.substeps
    return {"name": f"{task}-env", "batch": batch, "reset_compile_s": round(reset_compile_s, 2),
            "step_compile_s": round(step_compile_s, 2),
            "env_steps_per_s": batch / seconds,
            "physics_steps_per_s": batch * physics_per_step / seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--tasks", nargs="*", default=["blockfit", "blockpush"])
    args = parser.parse_args()
    objctrl.enable_compilation_cache()
    device = jax.devices()[0]
    batches = (1024, 4096, 16384) if device.platform == "gpu" else (1, 64, 1024)
    results = [bench_compose()]
    print(f"compose: {results[0]['selections_per_s']:.3g} composed selections/s "
          f"({results[0]['batch']} banks x {results[0]['controllers']} controllers, "
          f"compile {results[0]['compile_s']} s) on {device.device_kind}")
    for task in args.tasks:
        for batch in batches:
            r = bench_env(task, batch)
            results.append(r)
            print(f"{r['name']} x{batch}: {r['env_steps_per_s']:.3g} env steps/s, "
                  f"{r['physics_steps_per_s']:.3g} physics steps/s (compile reset "
                  f"{r['reset_compile_s']} s, step {r['step_compile_s']} s) on "
                  f"{device.device_kind}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    name = device.device_kind.replace(" ", "_")
    (args.out / f"{name}.json").write_text(json.dumps(
        {"device": device.device_kind, "platform": device.platform, "results": results},
        indent=1))


if __name__ == "__main__":
    main()
