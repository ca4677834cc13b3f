"""`python -m experiments.studies.transfer --task T [--run RUN] [--shifts NAME,...]
[--episodes N]
[--samples] [--record PATH]` (`make transfer TASK=T [RUN=DIR]`): how much of a policy's
success survives a world it never trained in. The task's scripted policy (the reference:
which shifts its controllers tolerate) or, with `--run`, every kept seed of a trained run,
or of a run cut off at its resume checkpoint (its mode, or with `--samples` actions drawn
from it; the seeds batched in one program; without the shifts it trained under, which its
record's `run` names) is evaluated on the test configurations under each of `SHIFTS`, the
named shifts of `tasks.shifts` (dynamics, sensing, timing) and of the settings
(`real-impedance`, Table 4's real-world column; `proxy-real`, one stated composite, beside
the paper's Real-World row; `native MuJoCo`, the C library's physics with its default
solver settings in place of MJX's, `tasks.native`; and, where a task's layouts can move,
every layout moved rigidly in the world, `layout moved 0.3 m along x` and the like: the
same task elsewhere, which a policy that reads the walls does not feel).

Every shift sees the same starts (keys from PRNGKey(0)), episode-major over the test
configurations, so the first 10 episodes are 10 trials spread over them, as the paper's
real-robot trials were. The shifts that are per-env values run in one compiled program;
the nominal row and each settings shift in its own, so the nominal row is the unshifted
task's evaluation bit for bit (the shifted program at nominal values agrees with it to
float rounding only: XLA rounds a model whose fields are values differently from one whose
fields are constants, and a contact-rich episode amplifies that). A shift the task's model
has nothing for (joint damping on the block, say) is skipped and said. Results go to
runs/results/transfer/<task>/<name>.json (or `--record`; `record_name`; the committed
records are experiments/results/transfer/) as each group is done; a shift already there
for the same policy and episodes is not evaluated again (each keeps the code revision
and device it was evaluated at).
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

from experiments import WORK_RESULTS
from experiments.probes.scripted import MAX_BATCH
from train.cli import add_task_arguments, entry_parser

RESULTS = WORK_RESULTS / "transfer"
# Table 4: real-world K_S, K_D and T over simulation's (600 / 1000, 2 sqrt(600) / 2 sqrt(1000),
# 30 / 10). Our control step keeps its simulated length, so a policy step lasts 3x longer.
REAL_TO_SIMULATION = {"stiffness": 0.6, "damping": math.sqrt(0.6), "control_steps": 3}
# One stated guess at a simulation-to-hardware gap (not a measured one): the real
# impedance, slightly heavier links, less friction, more joint damping, a stiffer door or
# screw, sensor noise and bias of a commercial F/T sensor, and a control step of latency.
PROXY_REAL = ("mass=1.1,friction=0.8,joint_damping=1.5,object_damping=1.25,"
              "position_noise=0.002,angle_noise=0.0175,force_noise=1,force_bias=2,latency=1")
def real_impedance(task: str, settings: dict) -> dict:
    """The settings keys that Table 4's real-world column changes for `task` with its
    `settings` (`REAL_TO_SIMULATION` times each key the task's settings have)."""
    import tasks

    full = tasks.task_settings(task, **settings)
    return {key: type(full[key])(full[key] * ratio) if key == "control_steps"
            else full[key] * ratio for key, ratio in REAL_TO_SIMULATION.items() if key in full}


def moved_layout(motion: str):
    """A settings shift (`SHIFTS`): every configuration's layout moved rigidly in the world
    by `motion` ("DX,DY,DEG", a block task's `layout_motion`), the same task elsewhere: a
    policy that reads the walls is unmoved by it, one that learnt world positions is not.
    Only for a task whose settings have `layout_motion` (`applicable_shifts`)."""
    def settings(task: str, current: dict) -> dict:
        return {"layout_motion": motion}
    settings.needs = "layout_motion"
    return settings


def native_simulator(task: str, settings: dict) -> dict:
    """MuJoCo's own physics with its default solver settings in place of MJX's
    (`tasks.native`)."""
    return {"simulator": "native"}


# name: (`tasks.shifts` text, None or the settings it changes: `f(task, settings)`)
SHIFTS = {
    "nominal": ("", None),  # the unshifted task, in its own program
    "friction x0.5": ("friction=0.5", None),
    "friction x2": ("friction=2", None),
    "mass x0.8": ("mass=0.8", None),
    "mass x1.2": ("mass=1.2", None),
    "joint damping x2": ("joint_damping=2", None),
    "armature x2": ("armature=2", None),
    "torque limits x0.8": ("torque_limit=0.8", None),
    "object damping x0.5": ("object_damping=0.5", None),
    "object damping x2": ("object_damping=2", None),
    "position noise 5 mm": ("position_noise=0.005", None),
    "angle noise 2 deg": ("angle_noise=0.0349", None),
    "force noise 2 N": ("force_noise=2", None),
    "force bias 5 N": ("force_bias=5", None),
    "latency 1 control step": ("latency=1", None),
    "real-impedance": ("", real_impedance),
    "proxy-real": (PROXY_REAL, real_impedance),
    "layout moved 0.3 m along x": ("", moved_layout("0.3,0,0")),
    "layout moved 0.3 m along y": ("", moved_layout("0,0.3,0")),
    "layout turned 30 deg": ("", moved_layout("0,0,30")),
    "native MuJoCo": ("", native_simulator),
}
TRIALS = 256  # default episodes a shift, spread over the test configurations
PAPER_TRIALS = 10
SAMPLES_PREFIX = "samples_"  # before a record's name where the policy's samples acted
SPLITS_EVALUATED = ("test-small", "test-large")


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (95% at z = 1.96) of a success rate of `successes` in `n`."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def test_layout(env, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(config ids, split names) of `episodes` episodes episode-major over the test
    configurations (every one once, then again...), cut at `episodes`."""
    ids = [(int(i), s) for s in SPLITS_EVALUATED for i in env.split_ids(s)]
    order = [ids[k % len(ids)] for k in range(episodes)]
    return np.array([i for i, _ in order]), np.array([s for _, s in order])


class WithShift:
    """`env` (its settings carrying shifts) whose resets give every env the shift values
    `values`; everything else is `env`'s."""

    def __init__(self, env, values: dict):
        self.env, self.values = env, values

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset_to(self, rng, config_id):
        return self.env.reset_shifted(rng, config_id, self.values)


def shift_values(text: str) -> dict:
    """One env's `info["shift"]` for the fixed shift `text`."""
    import jax.numpy as jnp

    from tasks import shifts

    values = shifts.nominal_values()
    values.update({name: jnp.float32(low) for name, (low, _) in shifts.parse(text).items()})
    return values


class TrainedSeeds(NamedTuple):
    """A trained run's kept seeds: its agent factory, and their params and observation
    statistics stacked on a leading seed axis (arguments of the compiled program, not
    constants in it); they act by the policy's mode (`deterministic`) or its samples."""

    make_agent: Callable
    params: Any
    stats: Any
    deterministic: bool = True


def evaluated_settings(task_settings: dict) -> dict:
    """A trained run's task settings as its policy is evaluated: without the shifts it
    trained under (`shift`, `randomize`), so that each row is its own shift alone."""
    return {key: value for key, value in task_settings.items()
            if key not in ("shift", "randomize")}


def kept_seeds(run_dir: Path) -> list[int]:
    """The seeds whose checkpoint the finished run `run_dir` holds."""
    return sorted(int(p.name.removeprefix("seed_"))
                  for p in (Path(run_dir) / "checkpoints").glob("seed_*"))


def trained_seeds(run_dir: Path, deterministic: bool = True) -> TrainedSeeds:
    """Every seed of the finished run `run_dir` whose checkpoint is there (a kept policy
    may hold fewer seeds than it trained), stacked; or, where `run_dir` is a resume
    checkpoint (`is_cut_off`), every seed of the learner where its run was cut off; acting
    by the mode (`deterministic`) or by samples."""
    import jax

    from experiments.pictures.rollout import resumed_learner
    from train.agent import Agent
    from train.record import load_config, load_learnt

    if is_cut_off(run_dir):
        config, *stacked = resumed_learner(run_dir)
    else:
        config = load_config(run_dir)
        learnt = [load_learnt(run_dir, seed) for seed in kept_seeds(run_dir)]
        stacked = jax.tree.map(lambda *leaves: jax.numpy.stack(leaves), *learnt)
    return TrainedSeeds(lambda env: Agent(config, env), *stacked, deterministic)


def is_cut_off(run_dir: Path) -> bool:
    """Whether `run_dir` is the resume checkpoint of a run cut off (`train.checkpoint`)."""
    return (Path(run_dir) / "state.json").exists()


def run_identity(run_dir: Path) -> dict:
    """What a record names its trained run by: the folder, and the finished run's
    revision, device and final success, or the cut-off run's revision and next update."""
    if is_cut_off(run_dir):
        state = json.loads((Path(run_dir) / "state.json").read_text())
        return {"dir": str(run_dir), "revision": state["revision"],
                "cut_off_at_update": state["next_update"]}
    record = json.loads((Path(run_dir) / "results.json").read_text())
    return {"dir": str(run_dir), **{k: record[k] for k in ("revision", "device", "final")}}


def seed_success(env, policy, arrays, keys, config_ids):
    """The (seeds, episodes) `experiments.probes.scripted.Episodes` of `policy` on `env`:
    "scripted" (the task's own rule, one row) or a `TrainedSeeds`' mode or samples, each
    seed of `arrays` ((params, stats), stacked)."""
    import jax

    from experiments.probes.scripted import episode_outcomes, scripted_act
    from train import ppo

    if policy == "scripted":
        episodes = episode_outcomes(env, scripted_act(env), keys, config_ids)
        return jax.tree.map(lambda x: x[None], episodes)
    agent = policy.make_agent(env)

    def one_seed(params, stats):
        act = lambda states, key: ppo.policy_step(agent, params, stats, states, key,
                                                  policy.deterministic)[0]
        return episode_outcomes(env, act, keys, config_ids)

    return jax.vmap(one_seed)(*arrays)


def shift_batches(task: str, settings: dict, texts: list[str], policy, episodes: int):
    """Yields (the first of `texts` it covers, its (B, seeds, episodes) `Episodes`) for each
    batch of `texts`, the fixed shifts `policy` ("scripted" or a `TrainedSeeds`) is
    evaluated under on `task` with `settings`: the shifts' values per env and the seeds in
    one compiled program, batches of at most MAX_BATCH episodes (XLA's CPU backend hangs
    more on larger ones), the last padded with nominal shifts so that every batch runs
    the one program; `[""]` alone: the task unshifted, in its own program."""
    import jax

    import tasks

    keys = jax.random.split(jax.random.PRNGKey(0), episodes)
    arrays = () if policy == "scripted" else (policy.params, policy.stats)
    if texts == [""]:  # the task as it is, no shift carried
        env = tasks.make(task, **settings)
        config_ids, _ = test_layout(env, episodes)
        run = jax.jit(lambda arrays: seed_success(env, policy, arrays, keys, config_ids))
        yield 0, jax.tree.map(lambda x: np.asarray(x)[None], run(arrays))
        return
    env = tasks.make(task, **{**settings, "per_env_shift": True})
    config_ids, _ = test_layout(env, episodes)

    @jax.jit
    def run(values, arrays):
        return jax.vmap(lambda v: seed_success(WithShift(env, v), policy, arrays, keys,
                                               config_ids))(values)

    seeds = 1 if policy == "scripted" else len(jax.tree.leaves(policy.params)[0])
    per_batch = max(1, min(len(texts), MAX_BATCH // (episodes * seeds)))
    padded = texts + [""] * (-len(texts) % per_batch)
    for first in range(0, len(texts), per_batch):
        values = jax.tree.map(lambda *v: jax.numpy.stack(v),
                              *[shift_values(t) for t in padded[first:first + per_batch]])
        yield first, jax.tree.map(lambda x: np.asarray(x)[:len(texts) - first],
                                  run(values, arrays))


def summary(solved: np.ndarray, splits: np.ndarray) -> dict:
    """Success per test split and pooled (over seeds too), with its Wilson interval, and
    of the first `PAPER_TRIALS` episodes; `solved` is (seeds, episodes)."""
    seeds = solved.mean(1)
    return {"success": float(solved.mean()), "per_seed": seeds.round(4).tolist(),
            "sd": float(seeds.std()), "episodes": int(solved.size),
            "interval": [round(v, 4) for v in wilson_interval(int(solved.sum()), solved.size)],
            "first_trials": float(solved[:, :PAPER_TRIALS].mean()),
            "per_split": {s: float(solved[:, splits == s].mean()) for s in SPLITS_EVALUATED
                          if np.any(splits == s)}}


def usable_shifts(task: str, settings: dict) -> set[str]:
    """The `tasks.shifts` names that `task`'s model with `settings` can feel (none for a
    task without a MuJoCo scene)."""
    import tasks
    from tasks import shifts

    env = tasks.make(task, **settings)
    if not hasattr(env, "scene_model"):
        return set()
    return shifts.applicable(env.scene_model, env.shift_targets)


def applicable_shifts(names: list[str], usable: set[str], settings: dict
                      ) -> tuple[list, dict]:
    """(the `names` whose shift a task that feels `usable`, with task settings `settings`
    (`tasks.task_settings`), can feel, {name: why not} of the others); a composite of
    several shifts is kept (`evaluate` drops its idle parts), and a settings shift that
    `needs` a setting the task lacks is not."""
    from tasks import shifts

    kept, skipped = [], {}
    for name in names:
        parts = shifts.parse(SHIFTS[name][0])
        idle = [s for s in parts if s not in usable]
        needs = getattr(SHIFTS[name][1], "needs", None)
        if needs and needs not in settings:
            skipped[name] = f"the task has no {needs} to change"
        elif idle and len(parts) == 1:
            skipped[name] = f"the task has nothing for {', '.join(idle)} to change"
        else:
            kept.append(name)
    return kept, skipped


def evaluate(task: str, settings: dict, names: list[str], usable: set[str], policy,
             episodes: int, saved: dict, write, log=print) -> dict:
    """Each of `names` for `policy` ("scripted" or a `TrainedSeeds`, every seed), into
    `saved["shifts"]` (those there are kept), `write(saved)` after each batch: the per-env
    shifts in one program, each settings shift in its own. A composite shift drops the
    parts outside `usable` (the shifts the task can feel). Each row keeps the code
    revision and device it was evaluated at."""
    import jax

    import tasks
    from train.record import code_revision

    todo = [n for n in names if n not in saved["shifts"]]
    per_env = [n for n in todo if SHIFTS[n][0] and SHIFTS[n][1] is None]
    groups = ([(per_env, {})] if per_env else []) + [
        ([n], SHIFTS[n][1](task, settings) if SHIFTS[n][1] else {})
        for n in todo if n not in per_env]
    _, splits = test_layout(tasks.make(task, **settings), episodes)
    for group, overrides in groups:
        start = time.perf_counter()
        texts = [",".join(e for e in SHIFTS[n][0].split(",")
                          if e and e.split("=")[0] in usable) for n in group]
        for first, batch in shift_batches(task, {**settings, **overrides}, texts, policy,
                                          episodes):
            if batch.overflowed.any():
                raise RuntimeError(f"{int(batch.overflowed.sum())} episodes of {task} under "
                                   f"{', '.join(group[first:])} ran out of contact room; "
                                   "raise contacts_per_world")
            for name, text, solved, nonfinite, _ in zip(group[first:], texts[first:], *batch):
                saved["shifts"][name] = {"shift": text, "settings": overrides,
                                         **summary(solved, splits),
                                         "nonfinite": int(nonfinite.sum()),
                                         "revision": code_revision(),
                                         "device": jax.devices()[0].device_kind}
                log(f"{name}: success {solved.mean():.3f} {saved['shifts'][name]['interval']}"
                    + (f", {int(nonfinite.sum())} episodes went non-finite"
                       if nonfinite.any() else ""))
            log(f"({first + len(batch.solved)} of {len(group)} shifts in "
                f"{time.perf_counter() - start:.0f} s)")
            write(saved)
    return saved


def record_name(task: str, run_dir: Path | None, policy: str, samples: bool = False) -> str:
    """A record's file name (without .json): "scripted", or the trained run's folder name
    less a leading "<task>_" (`policies/hexscrew_in-socket_exp-single`:
    "in-socket_exp-single"); for a run cut off, the name of the folder that holds its
    checkpoint and the update it reached (`runs/hexscrew_curriculum_exp-single/resume`:
    "curriculum_exp-single_update135"); "samples_" before it where the policy's samples
    act."""
    if run_dir is None:
        return policy
    if is_cut_off(run_dir):
        update = run_identity(run_dir)["cut_off_at_update"]
        name = f"{Path(run_dir).resolve().parent.name.removeprefix(f'{task}_')}_update{update}"
    else:
        name = Path(run_dir).name.removeprefix(f"{task}_")
    return SAMPLES_PREFIX + name if samples else name


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    add_task_arguments(parser, "a key of the scripted policy's task config")
    parser.add_argument("--run", type=Path,
                        help="a trained run's DIR, or a resume checkpoint of one cut off "
                             "(default: the scripted policy)")
    parser.add_argument("--shifts", help=f"comma-separated (default all): {', '.join(SHIFTS)}")
    parser.add_argument("--episodes", type=int, default=TRIALS,
                        help=f"a shift, over the test configurations (default {TRIALS})")
    parser.add_argument("--samples", action="store_true",
                        help="with --run: act by actions drawn from the policy, not its mode")
    parser.add_argument("--record", type=Path,
                        help=f"default {RESULTS}/TASK/NAME.json: NAME "
                             "scripted, or the run's folder name less TASK_ (samples_ "
                             "before it with --samples)")
    args = parser.parse_args(argv)

    import jax

    import tasks
    from experiments.pictures.rollout import resumed_config
    from tasks.base import has_hook
    from train.cli import experiment_task_settings
    from train.integrity import CheckpointError
    from train.record import load_config, write_record

    try:
        tasks.spec(args.task)
    except ValueError as error:
        parser.error(str(error))
    names = args.shifts.split(",") if args.shifts else list(SHIFTS)
    unknown = [n for n in names if n not in SHIFTS]
    if unknown:
        parser.error(f"unknown shift {', '.join(unknown)}; known: {', '.join(SHIFTS)}")
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    if args.samples and args.run is None:
        parser.error("--samples needs --run: the scripted policy has no samples")
    if args.run is None:
        settings = experiment_task_settings(parser, args.task, args.overrides)
        if not has_hook(tasks.make(args.task, **settings), "scripted_policy"):
            parser.error(f"task {args.task} has no scripted policy")
        label, policy, run = "scripted", "scripted", None
    else:
        if is_cut_off(args.run):
            try:
                config = resumed_config(args.run)
            except CheckpointError as error:
                print(f"error: {error}", file=sys.stderr)
                return 2
        elif not (args.run / "results.json").exists():
            parser.error(f"--run {args.run}: neither a finished run (results.json) nor a "
                         f"resume checkpoint (state.json)")
        else:
            config = load_config(args.run)
            if not kept_seeds(args.run):
                parser.error(f"--run {args.run}: no seed's checkpoint under checkpoints/")
        if config.task != args.task:
            parser.error(f"--run is a {config.task} run, --task {args.task}")
        settings, label = evaluated_settings(config.task_settings), config.method
        try:
            policy = trained_seeds(args.run, deterministic=not args.samples)
        except CheckpointError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        run = run_identity(args.run)
        trained_under = {k: v for k, v in config.task_settings.items() if k not in settings}
        if trained_under:  # the shifts it trained under, which its rows leave out
            run["trained_under"] = trained_under
    usable = usable_shifts(args.task, settings)
    _, skipped = applicable_shifts(list(SHIFTS), usable,  # the record names every one
                                   tasks.task_settings(args.task, **settings))
    kept = [n for n in names if n not in skipped]
    for name in names:
        if name in skipped:
            print(f"{name}: n/a, {skipped[name]}")
    name = record_name(args.task, args.run, label, args.samples)
    path = args.record or RESULTS / args.task / f"{name}.json"
    saved = json.loads(path.read_text()) if path.exists() else {}
    identity = {"task": args.task, "policy": label, "run": run, "episodes": args.episodes,
                "actions": "samples" if args.samples else "mode",
                "task_config": tasks.task_settings(args.task, **settings),
                "configurations": tasks.configuration_digest(args.task)}
    if saved:  # a task setting newer than the record counts as recorded at its default,
        #        and a record from before `actions` as the mode's
        saved["task_config"] = {**tasks.task_settings(args.task), **saved.get("task_config", {})}
        saved.setdefault("actions", "mode")
    if any(saved.get(k) != v for k, v in identity.items()):
        saved = {**identity, "device": jax.devices()[0].device_kind, "shifts": {}}
    saved["skipped"] = skipped
    path.parent.mkdir(parents=True, exist_ok=True)
    evaluate(args.task, settings, kept, usable, policy, args.episodes, saved,
             lambda s: write_record(path, s))
    write_record(path, saved)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
