"""The offline GPU machine's transport for the plan (`experiments.plan`): what a device
call carries there and returns here, sized by the limits in `experiments/device/limits.toml`.

On a GPU machine `experiments/device/next.sh` calls `run`: a start check, then
`experiments.plan.runner.run_plan` for the call's seconds, with a sweep's methods cut to those
whose learner checkpoints would travel in the next call (`within_carry`), and every unit's
results packed under `--out` as soon as it ends (`pack`), so a call cut off keeps what
finished. A method cut off keeps its learner checkpoint, without its envs, under
`<results>/resume/` (`keep_checkpoints`); the next call puts it back where its sweep
resumes (`restore_checkpoints`), and a warm machine lays what its earlier calls returned
into the next call's tree (`--earlier`). Back here, `unpack DIR` lays what a call returned
into the tree, ready to commit.
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import fnmatch
import json
import os
import shutil
import sys
import tarfile
import tempfile
import time
import tomllib
from pathlib import Path

from experiments import policies_beside
from experiments.plan import items as plan_items
from experiments.plan import runner
from experiments.plan.items import (PLAN_FILE, RESULTS_DIR, ROOT, RUNS_DIR, PlanError, Unit,
                                    abstract_reset, kept_checkpoints, resume_dir, sweep_configs,
                                    sweep_unit)
from train.cli import entry_parser
from train.record import RecordError

LIMITS = tomllib.loads((Path(__file__).resolve().parent / "limits.toml").read_text())
CALL_S = LIMITS["call_s"]  # a call's seconds for work and packing, where NEXT_S is unset
CARRY_MIB = LIMITS["carry_mib"]  # what a call may carry: the tree and its carried paths
WHEELS_MIB = LIMITS["wheels_mib"]  # .whl as experiments/device/wheels.sh builds it
RETURN_FILE_BYTES = LIMITS["return_file_bytes"]  # what a call returns of one file, at most


class TransportError(ValueError):
    """What a call returned is incomplete, said before anything lands in the tree."""


def resume_mib(config) -> float:
    """MiB of one method's resume checkpoint: every seed's network parameters and Adam's
    two moments of them, float32, from the network's shapes (`jax.eval_shape`: nothing
    compiles)."""
    import jax

    from train.agent import Agent

    env, state = abstract_reset(config.task, json.dumps(config.task_settings, sort_keys=True))
    params = jax.eval_shape(Agent(config, env).init, jax.random.PRNGKey(0), state)
    return 3 * 4 * sum(x.size for x in jax.tree.leaves(params)) * config.seeds / 2**20


def travelling_mib(root: Path = ROOT, leave_out: tuple[Path, ...] = ()) -> float:
    """MiB of what a device call sends of the tree at `root`: every file but git's, those
    under a folder that `.gitignore` or this clone's `.git/info/exclude` names (folder
    patterns, the only kind they hold) and those under `leave_out`. Where .git does not
    travel (a device machine) it counts the same files as here."""
    ignore_files = [root / ".gitignore", root / ".git" / "info" / "exclude"]
    patterns = [line.strip() for path in ignore_files if path.is_file()
                for line in path.read_text().splitlines()
                if line.strip() and not line.startswith("#")]
    anywhere = [p.strip("/") for p in patterns if not p.startswith("/")]
    anchored = [p.strip("/") for p in patterns if p.startswith("/")]  # paths from the root

    def ignored(folder: Path) -> bool:
        path = folder.relative_to(root).as_posix()
        return (any(fnmatch.fnmatch(folder.name, pattern) for pattern in anywhere)
                or any(fnmatch.fnmatch(path, pattern) for pattern in anchored))

    total = 0
    for folder, folders, files in os.walk(root):
        here = Path(folder)
        folders[:] = [name for name in folders if name != ".git" and here / name not in leave_out
                      and not ignored(here / name)]
        total += sum((here / name).lstat().st_size for name in files)
    return total / 2**20


def within_carry(unit: Unit, item: dict, results: Path, runs: Path) -> Unit | None:
    """Sweep `unit` less its methods past the first whose learner checkpoints, cut off,
    would not travel in the next call (`CARRY_MIB`) beside the tree and the wheels; None
    where the first's alone would not. A unit that never checkpoints carries nothing."""
    from experiments.tables.sweep import record_group

    if not item.get("checkpoint_every"):
        return unit
    configs = {config.method: config for config in sweep_configs(item)}
    batch = [configs[method] for method in unit.methods]
    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    kept = tuple(resume_dir(results, item["task"], group, config.method) for config in batch)
    room = CARRY_MIB - WHEELS_MIB - travelling_mib(leave_out=kept)
    fitting = []
    for config in batch:
        room -= resume_mib(config)
        if room < 0:
            break
        fitting.append(config)
    if not fitting:
        return None
    return unit if len(fitting) == len(batch) else sweep_unit(item, fitting, results, runs)


def keep_checkpoints(unit: Unit, item: dict, results: Path, runs: Path) -> None:
    """After a sweep unit: a method that left a learner checkpoint and no record keeps it
    under `<artifacts>/resume/`, without its envs (a call's carry holds the learner,
    `resume_mib`, and a resume without envs restarts them, on record); a method whose
    record landed drops its kept one."""
    from experiments.tables.sweep import record_group

    group = record_group(item.get("preset", "gpu"), item.get("variant"))
    for method in unit.methods:
        kept = resume_dir(results, item["task"], group, method)
        fresh = runs / item["task"] / group / method / "resume"
        if (results / item["task"] / group / f"{method}.json").exists():
            shutil.rmtree(kept, ignore_errors=True)
        elif (fresh / "state.json").exists():
            shutil.rmtree(kept, ignore_errors=True)
            shutil.copytree(fresh, kept, ignore=shutil.ignore_patterns("*.envs"))


def restore_checkpoints(results: Path, runs: Path) -> None:
    """Before a call's first unit: every kept checkpoint goes where its sweep resumes."""
    for (task, group, method), kept in kept_checkpoints(results):
        target = runs / task / group / method / "resume"
        if not target.exists():
            shutil.copytree(kept, target)


def pack(results: Path, since: float, out: Path, part_bytes: int = RETURN_FILE_BYTES
         ) -> list[Path]:
    """Every file under `results` and its kept policies (`policies_beside`) changed since
    `since` (epoch s), as `out/results.tar.gz`, and each kept checkpoint as its own
    archive, paths inside relative to the repository root; an archive over `part_bytes`
    (what one returned file may hold) is cut into parts `NAME.partK-of-N` that `unpack`
    joins."""
    root = results.resolve().parents[1]
    changed = [p for folder in (results, policies_beside(results)) for p in folder.rglob("*")
               if p.is_file() and p.stat().st_mtime >= since]
    written = []

    def archive(name: str, paths: list[Path]) -> None:
        if paths:
            path = out / name
            with tarfile.open(path, "w:gz") as tar:
                for p in paths:
                    tar.add(p.resolve(), arcname=str(p.resolve().relative_to(root)))
            written.extend(split_file(path, part_bytes))

    archive("results.tar.gz", changed)
    for names, kept in kept_checkpoints(results):
        files = [p for p in kept.rglob("*") if p.is_file()]
        if any(p.stat().st_mtime >= since for p in files):
            archive(f"resume_{'_'.join(names)}.tar.gz", files)
    return written


def split_file(path: Path, part_bytes: int) -> list[Path]:
    """`path` itself if it holds at most `part_bytes`; else its bytes in order as
    `path.part1-of-N` ... `path.partN-of-N` of at most `part_bytes` each, `path` removed."""
    size = path.stat().st_size
    if size <= part_bytes:
        return [path]
    count = -(-size // part_bytes)
    parts = [path.with_name(f"{path.name}.part{k}-of-{count}") for k in range(1, count + 1)]
    with path.open("rb") as source:
        for part in parts:
            part.write_bytes(source.read(part_bytes))
    path.unlink()
    return parts


def joined_archives(folder: Path, scratch: Path) -> list[Path]:
    """The archives in `folder` (a call's returned files), those that came in parts
    joined under `scratch`; a TransportError naming any part that did not come back."""
    archives = list(folder.glob("*.tar.gz"))
    for first in sorted(folder.glob("*.tar.gz.part1-of-*")):
        name, count = first.name.split(".part1-of-")
        parts = [folder / f"{name}.part{k}-of-{count}" for k in range(1, int(count) + 1)]
        missing = [part.name for part in parts if not part.exists()]
        if missing:
            raise TransportError(f"{name}: {', '.join(missing)} did not come back")
        joined = scratch / name
        with joined.open("wb") as out:
            for part in parts:
                out.write(part.read_bytes())
        archives.append(joined)
    return sorted(archives, key=lambda path: path.name)


def run_queue(items: list[dict], results: Path, runs: Path, seconds: float, out: Path,
              environment: dict | None = None, earlier: Path | None = None) -> str:
    """The device call's work: the start check, then `experiments.plan.runner.run_plan` for
    `seconds`, sweeps cut to what the next call carries (`within_carry`), each unit's
    results packed under `out` as it ends. With `earlier` (a folder on the machine that
    outlives a call), what earlier calls to this machine returned is laid into the tree
    first, as `unpack` lays it here, and this call's returns are kept there too: a unit
    one call finished is not run again by the next, whose tree is this machine's copy of
    the uncommitted one. Returns the call's summary line (also `out/summary.txt`)."""
    since = time.time() - 1
    out.mkdir(parents=True, exist_ok=True)
    log = (out / "next.log").open("a")
    say = lambda text: (print(text, flush=True), log.write(text + "\n"), log.flush())
    try:
        say(runner.checked_start(environment))
    except PlanError as error:
        say(str(error))
        summary = "start check failed; nothing ran"
        (out / "summary.txt").write_text(summary + "\n")
        return summary
    root = results.resolve().parents[1]
    if earlier is not None:
        for call in sorted(earlier.glob("call_*")):
            unpack(call, root)
        kept_here = earlier / f"call_{time.time_ns()}"
    restore_checkpoints(results, runs)

    def after_unit(unit: Unit, item: dict) -> None:
        if unit.methods:
            keep_checkpoints(unit, item, results, runs)
        returned = pack(results, since, out)
        if earlier is not None:
            shutil.rmtree(kept_here, ignore_errors=True)
            kept_here.mkdir(parents=True)
            for path in returned:
                shutil.copy2(path, kept_here / path.name)

    did = runner.run_plan(items, results, runs, seconds, say, _Relay(log), environment,
                        within_carry, after_unit)
    summary = runner.summary_line(did, items, results, runs)
    say(summary)
    (out / "summary.txt").write_text(summary + "\n")
    return summary


class _Relay:
    """A unit's output, to this process's stdout and the call's log."""

    def __init__(self, log):
        self.log = log

    def write(self, text: str) -> None:
        sys.stdout.write(text)
        self.log.write(text)

    def flush(self) -> None:
        sys.stdout.flush()
        self.log.flush()


def replaced_folder(path: Path) -> Path | None:
    """The folder that a returned file at `path` (relative to the tree) replaces whole: its
    method's resume checkpoint (`<artifacts>/resume/<task>/<group>/<method>`) or a kept
    policy's checkpoints (`<artifacts>/policies/<name>/checkpoints`); None for any other."""
    parts = path.parts
    if "resume" in parts[:-4]:
        return Path(*parts[:parts.index("resume") + 4])
    if "policies" in parts[:-3] and parts[parts.index("policies") + 2] == "checkpoints":
        return Path(*parts[:parts.index("policies") + 3])
    return None


def unpack(folder: Path, root: Path = ROOT) -> list[str]:
    """Lay a call's returned archives (those cut in parts joined) into the tree at `root`
    and drop the kept checkpoint of every method whose record came back; the names of
    what landed. A checkpoint that comes back (`replaced_folder`) replaces the one there
    whole: its files are named by their contents, so one laid over another would leave
    the old one's files beside it."""
    landed = []
    with tempfile.TemporaryDirectory() as scratch:
        for archive in joined_archives(Path(folder), Path(scratch)):
            with tarfile.open(archive) as tar:
                names = tar.getnames()
                for replaced in sorted({replaced_folder(Path(name)) for name in names} - {None}):
                    shutil.rmtree(root / replaced, ignore_errors=True)
                tar.extractall(root, filter="data")
                landed += names
    results = root / RESULTS_DIR.relative_to(ROOT)
    for (task, group, method), kept in kept_checkpoints(results):
        if (results / task / group / f"{method}.json").exists():
            shutil.rmtree(kept)
            landed.append(f"removed {kept.relative_to(root)} (its record landed)")
    return landed


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("action", choices=("run", "unpack"))
    parser.add_argument("folder", nargs="?", type=Path, help="unpack: a call's returned files")
    parser.add_argument("--queue", type=Path, default=PLAN_FILE, help="the plan file")
    parser.add_argument("--results", type=Path, default=RESULTS_DIR)
    parser.add_argument("--runs", type=Path, default=RUNS_DIR)
    parser.add_argument("--seconds", type=float, default=CALL_S,
                        help="run: the call's time for work and packing")
    parser.add_argument("--out", type=Path, default=Path(os.environ.get("OUT", "/tmp/out")))
    parser.add_argument("--earlier", type=Path,
                        default=os.environ.get("OBJCTRL_EARLIER_RETURNS") or None,
                        help="run: where this machine keeps what its calls returned")
    args = parser.parse_args(argv)
    environment = dict(os.environ)  # the units' own: this process keeps off the accelerator
    if args.action == "run":
        import jax

        jax.config.update("jax_platforms", "cpu")  # reading records needs no accelerator
    try:
        if args.action == "run":
            run_queue(plan_items.load_plan(args.queue), args.results, args.runs, args.seconds,
                      args.out, environment, args.earlier and Path(args.earlier))
        else:
            if args.folder is None:
                parser.error("unpack needs the folder a call's files came back to")
            print("\n".join(unpack(args.folder)))
    except (PlanError, RecordError, TransportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
