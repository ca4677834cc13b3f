"""Units of work as jobs of submitit's executors (ours: the plan's units, a sweep's
methods): `local` runs them as processes of this machine, `slurm` as jobs of a cluster's
queue, one GPU each, so that a cluster's GPUs and hosts share the work."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

EXECUTORS = ("local", "slurm")


def submitit_executor(cluster: str, folder: Path, slurm: dict | None = None):
    """submitit's executor of `cluster` (EXECUTORS), its logs under `folder`; `slurm` its
    jobs' further parameters (partition, timeout_min, ...)."""
    import submitit

    slurm = dict(slurm or {})
    executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
    executor.update_parameters(timeout_min=int(slurm.pop("timeout_min", 24 * 60)),
                               gpus_per_node=1)  # local: each job sees the first GPU, if any
    if slurm:
        executor.update_parameters(**{f"slurm_{key}": value for key, value in slurm.items()})
    return executor


def run_commands(executor, commands: list[tuple[str, list[str]]], say: Callable,
                 parallel: int = 1, poll_s: float = 2.0,
                 ended: Callable | None = None) -> list[str]:
    """Each (label, command) as a job of `executor`, at most `parallel` at once, in order;
    `ended(label)` as each ends. One phrase a command: its label and how it ended."""
    from submitit.helpers import CommandFunction

    pending, running, did = list(commands), {}, []
    while pending or running:
        while pending and len(running) < parallel:
            label, command = pending.pop(0)
            running[label] = executor.submit(CommandFunction(list(command), verbose=False))
            say(f"{label} is job {running[label].job_id}")
        done = [label for label, job in running.items() if job.done()]
        if not done:
            time.sleep(poll_s)
        for label in done:
            job = running.pop(label)
            try:
                job.result()
                outcome = "finished"
            except Exception as error:  # the job's own failure, in one line
                outcome = f"failed ({str(error).strip().splitlines()[-1][:200]})"
            if ended is not None:
                ended(label)
            say(f"{label}: {outcome} (job {job.job_id})")
            did.append(f"{label} {outcome}")
    return did


def parse_slurm(pairs: list[str]) -> dict:
    """`--slurm KEY=VALUE` texts as a dict; a ValueError naming one without `=`."""
    bad = [pair for pair in pairs if "=" not in pair]
    if bad:
        raise ValueError(f"--slurm takes KEY=VALUE, not {', '.join(bad)}")
    return dict(pair.split("=", 1) for pair in pairs)
