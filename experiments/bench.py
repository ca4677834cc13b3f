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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    objctrl.enable_compilation_cache()
    device = jax.devices()[0]
    results = [bench_compose()]
    for r in results:
        print(f"{r['name']}: {r['selections_per_s']:.3g} composed selections/s "
              f"({r['batch']} banks x {r['controllers']} controllers, "
              f"compile {r['compile_s']} s) on {device.device_kind}")
    args.out.mkdir(parents=True, exist_ok=True)
    name = device.device_kind.replace(" ", "_")
    (args.out / f"{name}.json").write_text(json.dumps(
        {"device": device.device_kind, "platform": device.platform, "results": results},
        indent=1))


if __name__ == "__main__":
    main()
