"""`make bench`: measured throughput of objctrl's programs on this machine's device.

Per block task, MJX implementation (JAX, and Warp where an NVIDIA GPU and warp-lang are
present: `tasks.physics`) and batch size (up to 65536 envs on a GPU, to show where it saturates):
the ceiling (raw batched `mjx.step` of the task's scene), the env (controller composition,
impedance control and physics, random selections) as a ratio of that ceiling, both timed as
chained rollouts from reset states (MJX's JAX solver stops iterating once every env of the
batch has converged, so a fresh start's light contacts would flatter them), and
PPO training (3-Exp-Single, EE-Space; `training_rate`, which leaves out what a run pays
once) as a ratio of the env alone at 4096 envs on a GPU (64 on CPU), with the share of its
time spent acting (policy and env); compile times
throughout, and the device's peak memory. On a GPU (or with --peer), Brax's own PPO and
ours train Block Fit EE-Space with the same sizes, side by side (`--peer-sides` runs one
side, the other kept from an earlier run). Prints one line per
measurement and merges them, with the device's name and the code revision, into
runs/results/bench/<device>.json and its Markdown table <device>.md (`--out DIR`; the
committed rows are experiments/results/bench/): a bench split over several calls
(`--tasks`, `--impls`, `--batches`, `--no-train`) fills one table, each ratio taken
within one call.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse
import json
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from experiments import WORK_RESULTS
from objctrl.compose import compose
import tasks
from tasks import physics
from train.cli import entry_parser
from train.compilation_cache import enable_compilation_cache
from train.record import code_revision, write_record

RESULTS = WORK_RESULTS / "bench"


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
    from experiments.speed.banks import random_batch  # the same random banks the tests check

    inputs = random_batch(np.random.default_rng(0), batch, n_controllers)
    inputs = jax.device_put(inputs)
    compile_s, seconds = time_call(jax.jit(jax.vmap(compose)), *inputs)
    return {"name": "compose", "batch": batch, "controllers": n_controllers,
            "compile_s": round(compile_s, 3), "selections_per_s": batch / seconds}


def reset_batch(env, batch: int):
    """(states, compile seconds): `batch` envs cycling through the train configurations."""
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    train_ids = env.split_ids("train")
    configs = jnp.asarray(train_ids)[jnp.arange(batch) % len(train_ids)]
    start = time.perf_counter()
    states = jax.block_until_ready(jax.jit(jax.vmap(env.reset_to))(keys, configs))
    return states, time.perf_counter() - start


ROLLOUT_STEPS = 16  # env steps per timed rollout: past a Block Fit episode (12), so resets count


def bench_ceiling(task: str, batch: int, impl: str, repeats: int = 5) -> dict:
    """Raw batched `mjx.step` of the task's scene under MJX implementation `impl`: each
    env's walls placed, a fresh random force on the robot's joints every env step's worth
    of physics steps, chained over `ROLLOUT_STEPS` such steps from the reset states (so
    contacts and the solver's iterations are a rollout's, not a fresh start's): physics
    steps/s, the ceiling for `bench_env`."""
    from mujoco import mjx

    from train.envs import first_env

    env = tasks.make(task, impl=impl, max_envs=batch)
    states, _ = reset_batch(env, batch)
    physics_per_step = env.physics_steps_per_step
    torques = jax.eval_shape(lambda d: env.robot_torques(d, jnp.zeros(6)),
                             first_env(env, states).pipeline_state).shape

    def physics(config_id, data, force):
        model = env.model_for(config_id)
        data = env.apply_torques(data, force)
        return jax.lax.fori_loop(0, physics_per_step, lambda _, d: mjx.step(model, d), data)

    def rollout(config_ids, data, key):
        def step(data, key):
            forces = jax.random.uniform(key, (batch, *torques), minval=-100, maxval=100)
            return jax.vmap(physics)(config_ids, data, forces), None
        return jax.lax.scan(step, data, jax.random.split(key, ROLLOUT_STEPS))[0]

    compile_s, seconds = time_call(jax.jit(rollout), states.info["config"],
                                   states.pipeline_state, jax.random.PRNGKey(1), repeats=repeats)
    return {"name": f"{task}-ceiling", "impl": impl, "batch": batch,
            "compile_s": round(compile_s, 2),
            "physics_steps_per_s": batch * physics_per_step * ROLLOUT_STEPS / seconds}


def bench_env(task: str, batch: int, impl: str, repeats: int = 5) -> dict:
    """The env alone as PPO's rollout runs it: `ROLLOUT_STEPS` batched `step_selection`s
    with random selections, finished episodes reset (`train.envs.reset_done`), under MJX
    implementation `impl`: policy and physics steps/s."""
    from train.envs import reset_done

    env = tasks.make(task, impl=impl, max_envs=batch)
    state, reset_compile_s = reset_batch(env, batch)

    def rollout(states, key):
        def step(states, key):
            order_key, reset_key = jax.random.split(key)
            orders = jax.random.randint(order_key, (batch, 3), 0, env.num_controllers)
            return reset_done(env, jax.vmap(env.step_selection)(states, orders), reset_key), None
        return jax.lax.scan(step, states, jax.random.split(key, ROLLOUT_STEPS))[0]

    step_compile_s, seconds = time_call(jax.jit(rollout), state, jax.random.PRNGKey(1),
                                        repeats=repeats)
    row = {"name": f"{task}-env", "impl": impl, "batch": batch,
           "reset_compile_s": round(reset_compile_s, 2),
           "step_compile_s": round(step_compile_s, 2),
           "env_steps_per_s": batch * ROLLOUT_STEPS / seconds}
    if hasattr(env, "physics_steps_per_step"):  # a task with simulated physics
        row["physics_steps_per_s"] = row["env_steps_per_s"] * env.physics_steps_per_step
    return row


class TrainTiming(NamedTuple):
    output: Any  # the timed run's TrainOutput
    compile_s: float
    first_s: float  # the first run
    run_s: float  # the second, timed run


def time_train(config, env) -> TrainTiming:
    """The timings of `config`'s whole training program. The timed run is the second: the
    first also pays what happens once per process on a program's first launch (MuJoCo
    Warp loads its kernels for every new batch shape then)."""
    from train.run import compile_train

    compiled, keys, _, compiling = compile_train(config, env)
    compile_s = compiling["s"]
    start = time.perf_counter()
    jax.block_until_ready(compiled(keys))
    first_s = time.perf_counter() - start
    start = time.perf_counter()
    output = jax.block_until_ready(compiled(keys))
    return TrainTiming(output, compile_s, first_s, time.perf_counter() - start)


class TrainingRate(NamedTuple):
    timing: TrainTiming  # of the run of `updates` updates
    half_run_s: float  # the timed run of half as many
    env_steps_per_s: float  # training's alone


def training_rate(config_for: Callable, updates: int, env) -> TrainingRate:
    """Env steps per second of PPO's training alone: the extra env steps of a run of
    `updates` updates (`config_for(updates)`) over a run of half as many, over the extra
    seconds (`time_train`'s timed runs). What every run pays once, its resets and its final
    evaluation of every configuration, cancels: a short bench run would otherwise spread
    that evaluation (an episode of sequential steps, latency-bound) over a few updates."""
    full, half = config_for(updates), config_for(updates // 2)
    half_run_s = time_train(half, env).run_s
    timing = time_train(full, env)
    extra_steps = (full.num_updates - half.num_updates) * full.env_steps_per_update
    return TrainingRate(timing, half_run_s, extra_steps / (timing.run_s - half_run_s))


def bench_train(task: str, method: str, num_envs: int, preset: str, impl: str,
                updates: int = 4) -> dict:
    """PPO training (rollout, GAE, 4 epochs of minibatch gradients) of one seed with
    `num_envs` envs: env steps/s of `training_rate` over runs of `updates` and half as many
    updates, the timed and first runs' seconds of the longer, and its compile time."""
    from train.config import make_config
    from train.envs import make_train_env

    sizes = make_config(task, method, preset)
    config_for = lambda n: make_config(task, method, preset, seeds=1, num_envs=num_envs,
                                       num_minibatches=32, eval_episodes=1, impl=impl,
                                       total_env_steps=n * num_envs * sizes.num_steps)
    env = make_train_env(config_for(updates))
    rate = training_rate(config_for, updates, env)
    return {"name": f"{task}-ppo-{method}", "impl": impl, "batch": num_envs,
            "updates": updates, "compile_s": round(rate.timing.compile_s, 2),
            "first_run_s": round(rate.timing.first_s, 2), "run_s": round(rate.timing.run_s, 2),
            "half_run_s": round(rate.half_run_s, 2), "env_steps_per_s": rate.env_steps_per_s}


def bench_rollout(task: str, method: str, num_envs: int, preset: str, impl: str) -> dict:
    """The acting half of a PPO update alone: `num_steps` policy steps (network, action
    adapter, env, resets of finished episodes) of `num_envs` envs with fresh parameters, as
    one scan: env steps/s. Set beside `bench_train`, it splits PPO's time into acting and
    learning."""
    from train.agent import Agent
    from train.config import make_config
    from train.envs import first_env, make_train_env, reset_done
    from train.ppo import init_stats, policy_step

    config = make_config(task, method, preset, seeds=1, num_envs=num_envs, num_minibatches=32,
                         impl=impl)
    env = make_train_env(config)
    agent = Agent(config, env)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    params = agent.init(jax.random.PRNGKey(1), first_env(env, states))
    stats = init_stats(env.observation_size)

    def rollout(states, key):
        def step(states, key):
            policy_key, reset_key = jax.random.split(key)
            states = policy_step(agent, params, stats, states, policy_key, False)[0]
            return reset_done(env, states, reset_key), None
        return jax.lax.scan(step, states, jax.random.split(key, config.num_steps))[0]

    compile_s, seconds = time_call(jax.jit(rollout), states, jax.random.PRNGKey(2), repeats=3)
    return {"name": f"{task}-rollout-{method}", "impl": impl, "batch": num_envs,
            "compile_s": round(compile_s, 2),
            "env_steps_per_s": num_envs * config.num_steps / seconds}


def first_reaching(curve, threshold: float):
    """(env steps, seconds) of the first (env steps, success, seconds) point of `curve`
    with success >= threshold; None where it never gets there."""
    return next(((steps, seconds) for steps, success, seconds in curve
                 if success >= threshold), None)


PEER_SIDES = ("ours", "brax")
PEER_ROW = "-peer-ee-space"  # a peer row's name: the task, then this


def bench_peer(task: str, preset: str, total_env_steps: int, sides=PEER_SIDES,
               threshold: float = 0.9) -> dict:
    """Our PPO and Brax's (`experiments/speed/brax_peer.py`) or one of them (`sides`), each a
    side of the row with its code revision, EE-Space, one seed, the same sizes
    (the preset's envs, unroll length, minibatches): env steps/s of training, env steps
    and seconds to `threshold` train-rollout success, and the final deterministic success
    on train. Ours is also evaluated once more on one new set of starts both ways, its
    mode and its samples (`same_starts`): how much less a wide Gaussian's mean solves than
    what it samples. Brax's rate is that of its compiled training epochs, which leave its
    evaluations out; ours is likewise training's alone (`training_rate` over runs of
    `total_env_steps` and half as many), which leaves out the final evaluation inside our
    program (`with_evaluation_env_steps_per_s` keeps it).
    Our seconds to `threshold` count training from its start; Brax's count from its
    start, its compiling and evaluations included. Both run MJX's JAX physics, the
    implementation Brax's training loop (its pmap and tree reshapes of env states) was
    written for. A side measured later joins the row (`merge_rows`), so the two may run
    in separate jobs."""
    from experiments.speed.brax_peer import train_brax_ppo
    from train.config import make_config

    revision = code_revision()
    sizes = make_config(task, "ee-space", preset)  # Brax's minibatches are whole envs:
    minibatches = max(m for m in range(1, sizes.num_minibatches + 1) if sizes.num_envs % m == 0)
    config_for = lambda n: make_config(task, "ee-space", preset, seeds=1, impl="jax",
                                       num_minibatches=minibatches,
                                       total_env_steps=n * sizes.env_steps_per_update)
    config = config_for(total_env_steps // sizes.env_steps_per_update)
    row = {"name": f"{task}{PEER_ROW}", "impl": config.impl, "batch": config.num_envs,
           "env_steps": config.num_updates * config.env_steps_per_update,
           "threshold": threshold}
    if "ours" in sides:
        row["ours"] = {**bench_peer_ours(config_for, config, threshold), "revision": revision}
    if "brax" in sides:
        peer = train_brax_ppo(config)
        row["brax"] = {"env_steps_per_s": peer["env_steps_per_s"],
                       "to_threshold": first_reaching(peer["train_curve"], threshold),
                       "final_success": peer["final_success"],
                       "eval_curve": peer["eval_curve"],
                       "device_put_replicated_shim": peer["device_put_replicated_shim"],
                       "revision": revision}
    return row


def bench_peer_ours(config_for, config, threshold: float) -> dict:
    """`bench_peer`'s side for our PPO: training's rate, the train curve's first point at
    `threshold`, the final train success, and the mode and samples on one new set of
    starts."""
    from train.agent import Agent
    from train.envs import make_train_env
    from tasks.base import evaluation_ids
    from train.ppo import evaluate

    env = make_train_env(config)
    measured = training_rate(config_for, config.num_updates, env)
    output, rate = jax.device_get(measured.timing.output), measured.env_steps_per_s
    steps = np.asarray(output.curves["env_steps"][0])
    ours_curve = list(zip(steps.tolist(), np.asarray(output.curves["success"][0]).tolist(),
                          (steps / rate).tolist()))
    train = np.isin(evaluation_ids(env), env.split_ids("train"))
    agent, (params, stats) = Agent(config, env), jax.tree.map(
        lambda x: x[0], (output.params, output.obs_stats))
    same_starts = jax.jit(lambda key: {  # one key: the same starts for both
        way: evaluate(agent, params, stats, key, config.eval_episodes, way == "mode")[0]
        for way in ("mode", "samples")})(jax.random.PRNGKey(config.seed))
    return {"env_steps_per_s": rate,
            "with_evaluation_env_steps_per_s": int(steps[-1]) / measured.timing.run_s,
            "compile_s": round(measured.timing.compile_s, 2),
            "to_threshold": first_reaching(ours_curve, threshold),
            "final_success": float(np.asarray(output.eval_success)[0][train].mean()),
            "same_starts": {way: float(np.asarray(success)[train].mean())
                            for way, success in same_starts.items()}}


def row_key(row: dict) -> tuple:
    return row["name"], row.get("impl", "jax"), row.get("batch")


def is_peer(row: dict) -> bool:
    """Whether `row` is `bench_peer`'s (our PPO beside Brax's)."""
    return row["name"].endswith(PEER_ROW)


def with_earlier_sides(row: dict, earlier: dict | None) -> dict:
    """A peer row (`bench_peer`) with the sides of its `earlier` copy that it did not
    measure; any other row as it is."""
    if not is_peer(row) or earlier is None:
        return row
    return {**{who: earlier[who] for who in PEER_SIDES if who in earlier}, **row}


def merge_rows(earlier: list, new: list) -> list:
    """`earlier` rows not measured again in `new`, then `new` (a peer row keeping the
    earlier row's side it did not measure)."""
    earlier_by_key = {row_key(r): r for r in earlier}
    new = [with_earlier_sides(r, earlier_by_key.get(row_key(r))) for r in new]
    measured = {row_key(r) for r in new}
    return [r for r in earlier if row_key(r) not in measured] + new


def merge_files(paths: list[Path], out: Path) -> list[Path]:
    """Merge bench files returned from device machines into `out`'s file of each one's
    device, in the order given. A returned file holds the rows of the tree it ran in (the
    committed file, as it was before this merge) as well as its own: only its rows that
    file lacks count as measured. Returns the files written."""
    before, merged = {}, {}
    for path in paths:
        record = json.loads(path.read_text())
        target = out / f"{record['device'].replace(' ', '_')}.json"
        if target not in before:
            before[target] = (json.loads(target.read_text())["results"]
                              if target.exists() else [])
            merged[target] = {**record, "results": before[target]}
        measured = [r for r in record["results"] if r not in before[target]]
        finished = sorted({*merged[target].get("finished", []), *record.get("finished", [])})
        merged[target] = {**merged[target], "peak_bytes_in_use": record.get("peak_bytes_in_use"),
                          "finished": finished,
                          "results": merge_rows(merged[target]["results"], measured)}
    for target, record in merged.items():
        write_record(target, record)
        target.with_suffix(".md").write_text(markdown(record))
    return list(merged)


def markdown(record: dict) -> str:
    """The bench record as Markdown tables: env against the ceiling, PPO against the env,
    our PPO against Brax's; every row names the code revision that measured it."""
    rows = record["results"]
    by_key = {row_key(r): r for r in rows}
    fmt = lambda x: f"{x:.3g}" if isinstance(x, (int, float)) else "-"
    gib = lambda x: f"{x / 2**30:.2f}" if isinstance(x, (int, float)) else "-"
    lines = [f"# make bench on {record['device']}", ""]
    for r in (r for r in rows if r["name"] == "compose"):
        lines += [f"compose: {fmt(r['selections_per_s'])} composed selections/s ({r['batch']} "
                  f"banks x {r['controllers']} controllers; {r.get('revision', '-')})", ""]
    lines += ["| task | impl | envs | raw mjx.step physics steps/s | env steps/s | env physics "
              "steps/s | env / ceiling | compile step s | peak GiB | revision |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted((r for r in rows if r["name"].endswith("-env")), key=row_key):
        task, impl = r["name"][:-4], r.get("impl", "jax")
        ceiling = by_key.get((f"{task}-ceiling", impl, r["batch"]), {})
        lines.append(f"| {task} | {impl} | {r['batch']} | "
                     f"{fmt(ceiling.get('physics_steps_per_s'))} | {fmt(r['env_steps_per_s'])} | "
                     f"{fmt(r['physics_steps_per_s'])} | {fmt(r.get('ceiling_ratio'))} | "
                     f"{r['step_compile_s']} | {gib(r.get('peak_bytes_in_use'))} | "
                     f"{r.get('revision', '-')} |")
    lines += ["", "| PPO program | impl | envs | env steps/s | PPO / env alone | acting share "
              "| compile s | run s: first / timed / half the updates | revision |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted((r for r in rows if "-ppo-" in r["name"]), key=row_key):
        runs = " / ".join(str(r.get(k, "-")) for k in ("first_run_s", "run_s", "half_run_s"))
        lines.append(f"| {r['name']} | {r.get('impl', 'jax')} | {r['batch']} | "
                     f"{fmt(r['env_steps_per_s'])} | {fmt(r.get('env_ratio'))} | "
                     f"{fmt(r.get('acting_share'))} | {r['compile_s']} | {runs} | "
                     f"{r.get('revision', '-')} |")
    lines += ["", "A row with a half run's seconds rates training alone (`training_rate`); a "
              "row without rates its whole timed run, the final evaluation included; a row "
              "without a first run's seconds timed its first run."]
    for r in filter(is_peer, rows):
        lines += ["", f"{r['name']}, {r['batch']} envs, {r['env_steps']:,} env steps, one seed:",
                  "", f"| PPO | env steps/s | env steps, seconds to {r['threshold']} train success "
                  "| final train success |", "| --- | --- | --- | --- |"]
        for who in PEER_SIDES:
            if who not in r:
                lines.append(f"| {who} | not measured yet | - | - |")
                continue
            reached = r[who]["to_threshold"]
            reached = f"{reached[0]:,}, {reached[1]:.0f} s" if reached else "not reached"
            lines.append(f"| {who} | {fmt(r[who]['env_steps_per_s'])} | {reached} | "
                         f"{r[who]['final_success']:.3f} |")
        if "same_starts" in r.get("ours", {}):
            same = r["ours"]["same_starts"]
            lines += ["", "Our final policy once more, both ways on one new set of train "
                      f"starts: its mode {same['mode']:.3f}, its samples {same['samples']:.3f}."]
    memory = record.get("peak_bytes_in_use")
    if memory:
        lines += ["", f"Peak device memory of the last run: {memory / 2**30:.2f} GiB."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--tasks", nargs="*", default=["blockfit", "blockpush"])
    parser.add_argument("--batches", nargs="*", type=int,
                        help="env batch sizes (default: 1024 4096 16384 65536 on a GPU, "
                             "else 1 64 1024)")
    parser.add_argument("--train", action=argparse.BooleanOptionalAction, default=True,
                        help="end-to-end PPO at the second batch size")
    parser.add_argument("--peer", action=argparse.BooleanOptionalAction, default=None,
                        help="train Brax's PPO beside ours on --peer-task (default: on a GPU)")
    parser.add_argument("--peer-task", default="blockfit", help="the peer's task (EE-Space)")
    parser.add_argument("--peer-sides", nargs="+", choices=PEER_SIDES, default=list(PEER_SIDES),
                        help="which PPO the peer row measures this run (the other side, "
                             "measured in another run, stays in the file)")
    parser.add_argument("--impls", nargs="*", choices=physics.IMPLS,
                        help="MJX implementations, side by side (default: jax, and warp "
                             "where it is the default: an NVIDIA GPU with warp-lang)")
    parser.add_argument("--tag", help="a name every row of this run carries (the device "
                        "plan's item id: experiments/plan/)")
    parser.add_argument("--merge", nargs="+", type=Path, metavar="FILE",
                        help="merge these bench files, returned from device machines, into "
                             "--out's file of their device (in this order), and stop")
    args = parser.parse_args(argv)
    if args.merge:
        for path in merge_files(args.merge, args.out):
            print(f"merged into {path} and {path.with_suffix('.md')}")
        return
    impls = args.impls or sorted({"jax", physics.default_impl()})
    enable_compilation_cache()
    device = jax.devices()[0]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{device.device_kind.replace(' ', '_')}.json"
    earlier = json.loads(path.read_text()) if path.exists() else {}
    revision = code_revision()

    def save(results: list, complete: bool = False) -> None:
        """Merge this run's rows over the file's (a row per task, impl, batch and program)
        and rewrite it and its Markdown table after every measurement, so a bench cut off,
        or split over several calls, keeps every row it measured; once `complete`, the
        run's tag joins the file's `finished` tags."""
        memory = (device.memory_stats() or {}).get("peak_bytes_in_use")
        tag = {"queue_item": args.tag} if args.tag else {}
        rows = merge_rows(earlier.get("results", []),
                          [{**r, "revision": revision, **tag} for r in results])
        finished = sorted({*earlier.get("finished", []), *([args.tag] if complete and args.tag
                                                           else [])})
        record = {"device": device.device_kind, "platform": device.platform,
                  "peak_bytes_in_use": memory, "finished": finished, "results": rows}
        write_record(path, record)
        path.with_suffix(".md").write_text(markdown(record))

    batches = args.batches or ((1024, 4096, 16384, 65536) if device.platform == "gpu"
                               else (1, 64, 1024))
    preset = "gpu" if device.platform == "gpu" else "cpu"
    results = [bench_compose()]
    print(f"compose: {results[0]['selections_per_s']:.3g} composed selections/s "
          f"({results[0]['batch']} banks x {results[0]['controllers']} controllers, "
          f"compile {results[0]['compile_s']} s) on {device.device_kind}")
    train_batch = batches[min(1, len(batches) - 1)]  # 4096 on a GPU: the PPO-vs-env target
    for task, impl in ((task, impl) for task in args.tasks for impl in impls):
        env_rate = {}
        for batch in batches:
            ceiling, r = bench_ceiling(task, batch, impl), bench_env(task, batch, impl)
            # The process's peak so far: batches run in ascending order, so on a GPU this
            # is the largest batch's own peak (None on a CPU, which keeps no such count).
            r["peak_bytes_in_use"] = (device.memory_stats() or {}).get("peak_bytes_in_use")
            env_rate[batch] = r["env_steps_per_s"]
            r["ceiling_ratio"] = r["physics_steps_per_s"] / ceiling["physics_steps_per_s"]
            results += [ceiling, r]
            save(results)
            print(f"{r['name']} impl={impl} x{batch}: {r['env_steps_per_s']:.3g} env steps/s, "
                  f"{r['physics_steps_per_s']:.3g} physics steps/s = {r['ceiling_ratio']:.2f} "
                  f"of raw mjx.step's {ceiling['physics_steps_per_s']:.3g} (compile reset "
                  f"{r['reset_compile_s']} s, step {r['step_compile_s']} s) on "
                  f"{device.device_kind}", flush=True)
        for method in ("exp-single", "ee-space") if args.train else ():
            t = bench_train(task, method, train_batch, preset, impl)
            acting = bench_rollout(task, method, train_batch, preset, impl)
            t["env_ratio"] = t["env_steps_per_s"] / env_rate[train_batch]
            t["acting_share"] = t["env_steps_per_s"] / acting["env_steps_per_s"]
            results += [acting, t]
            save(results)
            print(f"{t['name']} impl={impl} x{train_batch}: {t['env_steps_per_s']:.3g} env steps/s = "
                  f"{t['env_ratio']:.2f} of the env alone; acting alone runs "
                  f"{acting['env_steps_per_s']:.3g}, so acting takes {t['acting_share']:.0%} of "
                  f"PPO's time (compile {t['compile_s']} s)", flush=True)
    if args.peer if args.peer is not None else device.platform == "gpu":
        peer = bench_peer(args.peer_task, preset, 1_000_000 if preset == "gpu" else 20_000,
                          args.peer_sides)
        results.append(peer)
        for who in args.peer_sides:
            r = peer[who]
            print(f"{args.peer_task} EE-Space, {who}: {r['env_steps_per_s']:.3g} env steps/s, "
                  f"{peer['threshold']} train success at (env steps, s) {r['to_threshold']}, "
                  f"final success {r['final_success']:.3f}", flush=True)
        if "ours" in peer:
            print(f"{args.peer_task} EE-Space, ours once more on the same new starts: mode "
                  "{mode:.3f}, samples {samples:.3f}".format(**peer["ours"]["same_starts"]),
                  flush=True)
        if peer.get("brax", {}).get("device_put_replicated_shim"):
            print("brax ran with the jax.device_put_replicated shim "
                  "(experiments/speed/brax_peer.py)")
    save(results, complete=True)
    memory = (device.memory_stats() or {}).get("peak_bytes_in_use")
    if memory is not None:
        print(f"peak device memory {memory / 2**30:.2f} GiB", flush=True)


if __name__ == "__main__":
    main()
