"""The GPU work of the paper's tables as one ordered plan (`experiments/plan/plan.toml`), and
its runner.

`python -m experiments.plan` prints every item of the plan as done, partial (how far) or
waiting, read from the records alone; `python -m experiments.plan run` runs what is left
on this machine, in plan order, one unit of work at a time, and with `--until SECONDS`
starts only units that fit those seconds (a checkpointed sweep starts where its first
checkpoint fits, and the next run goes on from that checkpoint): the same plan runs on a
workstation or in a time-limited job. With `--executor slurm` (or `local`) each unit that
can start is a job of submitit's executor, `--parallel` at once: a cluster's GPUs and
hosts share the plan. The same runner
works through `experiments/plan/cpu_plan.toml` (`--plan`), the CPU-budget sweeps. A transport
that moves the work between machines wraps `run_plan` (its `fits` and `after_unit`).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from experiments.executors import EXECUTORS, parse_slurm, submitit_executor
from experiments.plan.items import (PLAN_FILE, RESULTS_DIR, RUNS_DIR, PlanError, Unit,
                                    has_warp, item_state, keep_policy, load_plan, next_unit,
                                    plan_lines, policy_dir)
from train.cli import entry_parser
from train.record import RecordError

END_MARGIN_S = 30  # seconds a run keeps at its end for what follows its last unit


def start_check() -> str:
    """One line saying whether this machine runs the project: JAX's device, one jitted
    program on it, the XLA flags in force and a task built; raises if any of it fails."""
    began = time.perf_counter()
    import jax
    import jax.numpy as jnp
    import mujoco

    import tasks

    device = jax.devices()[0]
    value = float(jax.jit(lambda x: (x @ x).sum())(jnp.ones((64, 64))))
    if value != 64 ** 3:
        raise RuntimeError(f"a 64 x 64 matrix product summed to {value}, not {64 ** 3}")
    env = tasks.make("blockfit")
    return (f"start check ok in {time.perf_counter() - began:.1f} s: {device.device_kind} "
            f"({device.platform}), jax {jax.__version__}, mujoco {mujoco.__version__}, "
            f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, warp "
            f"{'present' if has_warp() else 'absent'}, blockfit with {env.num_controllers} "
            f"controllers")


def run_unit(unit: Unit, seconds: float, log, environment: dict | None = None) -> int:
    """Run `unit`'s command under `environment` for at most `seconds` (then SIGTERM to its
    whole process group, and SIGKILL 20 s later; no limit where `seconds` is infinite),
    its output to `log`; its exit status (124 when cut off)."""
    process = subprocess.Popen(unit.command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True, env=environment)
    deadline = time.monotonic() + seconds

    def stop():
        for sig, wait in ((signal.SIGTERM, 20), (signal.SIGKILL, 10)):
            try:
                os.killpg(process.pid, sig)
                process.wait(wait)
                return
            except (ProcessLookupError, subprocess.TimeoutExpired):
                continue

    timer = threading.Timer(max(seconds, 1), stop) if math.isfinite(seconds) else None
    if timer is not None:
        timer.start()
    try:
        for line in process.stdout:
            log.write(line)
            log.flush()
        process.wait()
    finally:
        if timer is not None:
            timer.cancel()
    return 124 if time.monotonic() >= deadline and process.returncode else process.returncode


def keep_policies(unit: Unit, item: dict, results: Path, runs: Path) -> None:
    """After a sweep unit: each method whose record landed keeps its policy if the item's
    `keep_policies` names it."""
    from experiments.tables.sweep import record_group

    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    for method in set(unit.methods) & set(item.get("keep_policies", [])):
        run_dir = runs / item["task"] / group / method
        if ((results / item["task"] / group / f"{method}.json").exists()
                and (run_dir / "results.json").exists()):
            keep_policy(run_dir, policy_dir(results, item["task"], group, method))


def run_plan(items: list[dict], results: Path, runs: Path, seconds: float, say: Callable,
             log, environment: dict | None = None, fits: Callable | None = None,
             after_unit: Callable | None = None) -> list[str]:
    """Units in plan order while they fit `seconds` (less `END_MARGIN_S`), each in a
    process of its own under `environment` (this one's by default, so that this process
    never holds the accelerator), its output to `log`; `say` reports each start and end.
    After each: the sweep's kept policies, then `after_unit(unit, item)` (a transport's
    packing). With `fits`, as `next_unit`. What ran, one phrase a unit."""
    began, did, tried = time.monotonic(), [], set()
    while True:
        left = seconds - (time.monotonic() - began) - END_MARGIN_S
        unit = next_unit(items, results, runs, left, tried, fits) if left > 10 else None
        if unit is None:
            return did
        tried.add(unit.label)
        say(f"plan: {unit.item}: {unit.label} (about {unit.seconds:.0f} s, {left:.0f} s left)")
        unit_began = time.monotonic()
        code = run_unit(unit, left, log, environment)
        item = next(i for i in items if i["id"] == unit.item)
        if unit.methods:
            keep_policies(unit, item, results, runs)
        outcome = {0: "finished", 124: "cut off at the run's limit"}.get(code, f"failed ({code})")
        say(f"plan: {unit.label}: {outcome} in {time.monotonic() - unit_began:.0f} s")
        did.append(f"{unit.label} {outcome}")
        if after_unit is not None:
            after_unit(unit, item)


def run_plan_with(executor, items: list[dict], results: Path, runs: Path, say: Callable,
                  parallel: int = 1) -> list[str]:
    """Every unit of the plan that can start, each a job of `executor` (submitit's,
    `experiments.executors`), at most `parallel` at once; once they end (a sweep's kept
    policies kept), the units their results let start (a transfer item's, once its policy
    is kept), until none is left. What ran, one phrase a unit."""
    from experiments.executors import run_commands

    did, tried = [], set()
    while True:
        units = {unit.label: unit for item in items
                 for unit in item_state(item, results, runs).units if unit.label not in tried}
        if not units:
            return did
        tried |= set(units)

        def ended(label: str) -> None:
            unit = units[label]
            if unit.methods:
                keep_policies(unit, next(i for i in items if i["id"] == unit.item),
                              results, runs)

        did += run_commands(executor, [(label, unit.command) for label, unit in units.items()],
                            lambda text: say(f"plan: {text}"), parallel, ended=ended)


def summary_line(did: list[str], items: list[dict], results: Path, runs: Path) -> str:
    """A run's last line: what ran (`run_plan`'s phrases), and the first item not done, as
    `plan_lines` gives it, or that the plan is done."""
    pending = [line for line in plan_lines(items, results, runs) if ": done (" not in line]
    return (f"did: {'; '.join(did) or 'nothing that fitted'}. next: "
            f"{pending[0] if pending else 'the plan is done'}")


def checked_start(environment: dict | None = None) -> str:
    """`start_check`'s line from a process of its own (so that this one never holds the
    accelerator); a PlanError with its error where it fails."""
    check = subprocess.run([sys.executable, "-m", "experiments.plan", "check"],
                           capture_output=True, text=True, env=environment)
    lines = check.stdout.strip().splitlines()
    if check.returncode or not lines:
        raise PlanError(f"start check FAILED (exit {check.returncode}): "
                        f"{check.stderr.strip()[-2000:]}")
    return lines[-1]


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser("experiments.plan", __doc__)
    parser.add_argument("action", nargs="?", default="status", choices=("status", "check", "run"))
    parser.add_argument("--plan", type=Path, default=PLAN_FILE)
    parser.add_argument("--results", type=Path, default=RESULTS_DIR)
    parser.add_argument("--runs", type=Path, default=RUNS_DIR)
    parser.add_argument("--until", type=float, default=float("inf"), metavar="SECONDS",
                        help="run: start only units that fit this many seconds from now")
    parser.add_argument("--executor", choices=EXECUTORS,
                        help="run: every unit that can start as a job of submitit's executor "
                             "(local processes, or the SLURM queue: one GPU a job)")
    parser.add_argument("--parallel", type=int, default=1,
                        help="run --executor: jobs at once")
    parser.add_argument("--slurm", action="append", default=[], metavar="KEY=VALUE",
                        help="run --executor slurm: a parameter of the jobs (partition=gpu, "
                             "timeout_min=600, ...)")
    args = parser.parse_args(argv)
    if args.executor and args.until != float("inf"):
        parser.error("--until paces units on this machine; jobs of --executor have their "
                     "own time limits (--slurm timeout_min=...)")
    if args.parallel < 1:
        parser.error(f"--parallel must be at least 1, not {args.parallel}")
    try:
        slurm = parse_slurm(args.slurm)
    except ValueError as error:
        parser.error(str(error))
    if args.action == "check":
        print(start_check())
        return 0
    import jax

    jax.config.update("jax_platforms", "cpu")  # reading records needs no accelerator
    try:
        items = load_plan(args.plan)
        if args.action == "status":
            print("\n".join(plan_lines(items, args.results, args.runs)))
            return 0
        say = lambda text: print(text, flush=True)
        if args.executor:
            executor = submitit_executor(args.executor, args.runs.parent / "submitit", slurm)
            did = run_plan_with(executor, items, args.results, args.runs, say, args.parallel)
        else:
            say(checked_start())
            did = run_plan(items, args.results, args.runs, args.until, say, sys.stdout)
        say(summary_line(did, items, args.results, args.runs))
    except (PlanError, RecordError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
