"""python -m experiments.tables.report [--preset gpu|cpu] [--results DIR] [--out DIR]
[--readme FILE]

Renders, from whatever sweep records exist (`experiments/tables/sweep.py`), the paper's Table 1
(block tasks) and Table 2 (Franka tasks) with the paper's numbers and ours side by side,
our per-configuration success beside the paper's appendix tables, and training curves
like the paper's Figure 4 (train success vs env steps, mean and range over seeds, one line
per method). Writes DIR/report.md and DIR/<task>_curves.png (default experiments/report),
and DIR/studies.md: the variants, CPU budgets, unseen banks, transfer, tuning runs.
A cell without a record says so; a cell where ours and the paper's differ by more than two
standard deviations of the difference is flagged. With `--readme`, the section of FILE
between README_BEGIN and README_END becomes one table of every recorded method, ours beside
the paper's (`make report` passes the project's README).
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import math
import sys
from pathlib import Path

import numpy as np

from experiments.tables import paper
from tasks import spec as task_spec
from tasks import task_settings
from tasks.base import SPLITS
from experiments import EVIDENCE
from experiments.tables.sweep import VARIANTS, record_group, variant_settings
from train.cli import entry_parser
from train.config import METHODS, of_todays_configurations
from train.record import RecordError, read_record

REPORT_DIR = Path(__file__).resolve().parents[1] / "report"
STUDIES_FILE = "studies.md"  # beside report.md: everything past the paper's tables
TABLES = {"Table 1 (block tasks)": ("blockfit", "blockpush"),
          "Table 2 (Franka tasks, simulation)": ("hexscrew", "door")}
NO_RESULT = "no result"
README_BEGIN = "<!-- results: written by make report -->"
README_END = "<!-- end of results -->"
SD_FLOOR = 0.01  # below this, a difference is not called significant (both sds near 0)


def load_records(results_dir: Path, group: str) -> dict:
    """{task: {method: record}} of every record under results_dir/<task>/<group>/ (a
    preset, or a sweep variant's preset_variant) made on its task's configurations as they
    are now; those made on others are `stale_records`."""
    records = {}
    for path in sorted(Path(results_dir).glob(f"*/{group}/*.json")):
        record = read_record(path)
        if of_todays_configurations(record):
            records.setdefault(path.parent.parent.name, {})[path.stem] = record
    return records


def stale_records(results_dir: Path) -> list[str]:
    """The sweep, transfer and unseen-bank records under `results_dir` made on other
    configurations of their task than today's (`of_todays_configurations`: other wall
    layouts or starts; an unseen-bank record by its run's), left out of every table, as
    paths relative to `results_dir`."""
    stale = []
    for path in sorted(Path(results_dir).glob("*/*/*.json")):
        record = read_record(path)
        kind = "curves" in record or ("shifts" in record and "task" in record)
        if kind and not of_todays_configurations(record):
            stale.append(str(path.relative_to(results_dir)))
    for path in sorted(Path(results_dir).glob("unseen/*.json")):
        if not of_todays_configurations(read_record(path)["run"]):
            stale.append(str(path.relative_to(results_dir)))
    return stale


def differs(ours: tuple[float, float], theirs: tuple[float, float]) -> bool:
    """Whether two mean (sd) results over seeds differ by more than two standard deviations
    of their difference, sqrt(sd_ours^2 + sd_paper^2), floored at SD_FLOOR."""
    spread = max(math.hypot(ours[1], theirs[1]), SD_FLOOR)
    return abs(ours[0] - theirs[0]) > 2 * spread


def cell(ours: tuple[float, float] | None, theirs: tuple[float, float] | None) -> str:
    """'ours (sd) / paper (sd)', flagged '**!**' where they differ (see `differs`)."""
    text = lambda r: f"{r[0]:.3f} ({r[1]:.3f})"
    mine = NO_RESULT if ours is None else text(ours)
    if theirs is None:
        return f"{mine} / not in the paper"
    flag = " **!**" if ours is not None and differs(ours, theirs) else ""
    return f"{mine} / {text(theirs)}{flag}"


# The paper's evaluation first: it trained with stable-baselines, whose `predict` samples
# actions unless told otherwise, and it never mentions deterministic actions.
EVALUATIONS = {"final_sampled": "the policy's samples", "final": "the policy's mode"}


def split_result(record: dict, split: str, evaluation: str = "final"
                 ) -> tuple[float, float] | None:
    """(mean, sd) over seeds of `split`'s success under `evaluation` (a key of
    EVALUATIONS); None for a record made before it kept that evaluation."""
    if evaluation not in record:
        return None
    summary = record[evaluation]["per_split"][split]
    return summary["mean"], summary["std"]


def split_table(records: dict, tasks: tuple[str, ...], evaluation: str = "final") -> list[str]:
    """Markdown rows of one of the paper's per-split tables, ours (under `evaluation`) /
    paper in each cell."""
    lines = ["| Task | Split | " + " | ".join(paper.METHOD_NAMES[m] for m in METHODS) + " |",
             "| --- | --- |" + " --- |" * len(METHODS)]
    for task in tasks:
        for split in SPLITS:
            cells = []
            for method in METHODS:
                record = records.get(task, {}).get(method)
                theirs = paper.PER_SPLIT.get(task, {}).get(split, {}).get(method)
                cells.append(cell(None if record is None
                                  else split_result(record, split, evaluation), theirs))
            lines.append(f"| {paper.TASK_NAMES[task]} | {split} | " + " | ".join(cells) + " |")
    return lines


def config_table(task: str, methods: dict) -> list[str]:
    """Markdown rows of our success per configuration, mean (sd) over seeds; where the
    task's configurations are the paper's own, its cell beside ours (ours / the paper's)."""
    names = list(next(iter(methods.values()))["final"]["per_config"])
    shown = [m for m in METHODS if m in methods]
    theirs = paper.PER_TEST_CONFIG.get(task, {}) if task in paper.SAME_CONFIGURATIONS else {}
    lines = ["| Configuration | " + " | ".join(paper.METHOD_NAMES[m] for m in shown) + " |",
             "| --- |" + " --- |" * len(shown)]
    for name in names:
        config = name.split("/", 1)[1]
        cells = []
        for method in shown:
            value = np.asarray(methods[method]["final"]["per_config"][name])
            cell = f"{value.mean():.3f} ({value.std():.3f})"
            if method in theirs.get(config, {}):
                cell += " / {:.2f} ({:.2f})".format(*theirs[config][method])
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def paper_config_table(task: str) -> list[str]:
    rows = paper.PER_TEST_CONFIG[task]
    shown = [m for m in METHODS if m in next(iter(rows.values()))]
    lines = ["| Paper test config | " + " | ".join(paper.METHOD_NAMES[m] for m in shown) + " |",
             "| --- |" + " --- |" * len(shown)]
    for name, cells in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{cells[m][0]:.3f} ({cells[m][1]:.3f})"
                                                  for m in shown) + " |")
    return lines


def plot_curves(task: str, methods: dict, path: Path) -> None:
    """Train success vs env steps per seed: mean line and min-max band per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 4))
    for method in (m for m in METHODS if m in methods):
        curves = methods[method]["curves"]
        steps, success = np.asarray(curves["env_steps"]), np.asarray(curves["success"])
        line, = axes.plot(steps, success.mean(0), label=paper.METHOD_NAMES[method])
        axes.fill_between(steps, success.min(0), success.max(0), color=line.get_color(),
                          alpha=0.2)
    axes.set(xlabel="env steps per seed", ylabel="train success (rollouts)", ylim=(0, 1.02),
             title=f"{paper.TASK_NAMES[task]}: mean and range over seeds")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def runs_table(records: dict) -> list[str]:
    """Where each record came from: device, seeds, budget, speed, code revision, and the
    settings a reader asks first: where the caps applied (objctrl.compose's cap_stage)
    and how GAE treated time limits."""
    lines = ["| Task | Method | Device | Seeds x envs | Env steps per seed | Train s | "
             "Env steps/s | Revision | Cap stage | Time limit |", "|" + " --- |" * 10]
    for task, methods in records.items():
        for method in (m for m in METHODS if m in methods):
            r, c = methods[method], methods[method]["config"]
            lines.append(f"| {task} | {method} | {r['device']} | {c['seeds']} x "
                         f"{c['num_envs']} | {r['env_steps_per_seed']:,} | {r['train_s']:.0f} | "
                         f"{r['env_steps_per_s']:,.0f} | {r.get('revision', 'not recorded')[:12]} | "
                         f"{r.get('task_config', {}).get('cap_stage', 'error (before the setting)')} | "
                         f"{c.get('time_limit', 'terminal')} |")
    return lines


def single_runs_table(results_dir: Path) -> list[str]:
    """Markdown rows of the single runs outside the sweep (results_dir/train/*.json:
    tuning runs with other sizes than the preset's), success per split; a stopped run's
    curves kept there (no final evaluation) get no row."""
    lines = ["| Run | Device | Seeds x envs | Env steps per seed | " + " | ".join(SPLITS)
             + " |", "|" + " --- |" * (4 + len(SPLITS))]
    for path in sorted((Path(results_dir) / "train").glob("*.json")):
        r = read_record(path)
        if "final" not in r:
            continue
        c = r["config"]
        cells = [f"{split_result(r, split)[0]:.3f} ({split_result(r, split)[1]:.3f})"
                 for split in SPLITS]
        lines.append(f"| {path.stem} | {r['device']} | {c['seeds']} x {c['num_envs']} | "
                     f"{r['env_steps_per_seed']:,} | " + " | ".join(cells) + " |")
    return lines if len(lines) > 2 else []


def variant_tables(results_dir: Path, preset: str) -> list[str]:
    """A section per sweep variant (experiments.tables.sweep.VARIANTS) and preset (`preset`,
    then the CPU's) with records: what it changes, then each task's per-split table, ours
    / the paper's Table 1 (its T = 10)."""
    lines = []
    for variant in VARIANTS:
        if variant == "budget":
            continue  # its own section: `budget_tables`
        for on in dict.fromkeys((preset, "cpu")):
            records = load_records(results_dir, record_group(on, variant))
            if not records:
                continue
            texts = {task: ", ".join(f"{k}={v}"
                                     for k, v in variant_settings(task, variant).items())
                     for task in records}
            changes = (next(iter(texts.values())) if len(set(texts.values())) == 1 else
                       "; ".join(f"{paper.TASK_NAMES.get(task, task)}: {text}"
                                 for task, text in texts.items()))
            lines += [f"## Variant `{variant}` ({changes}; preset `{on}`)", "",
                      *split_table(records, tuple(records)), "", *runs_table(records), ""]
    return lines


def leader(results: dict[str, float]) -> str:
    """'Method (value)' of the highest of `results` (method -> success)."""
    best = max(results, key=results.get)
    return f"{paper.METHOD_NAMES[best]} ({results[best]:.3f})"


def orderings(task: str, methods: dict, evaluation: str = "final") -> list[str]:
    """The paper's orderings against ours (`evaluation`, a key of EVALUATIONS): which
    method leads each split, and each method's drop in success from train to test-large,
    ours beside the paper's."""
    ours = {split: {m: r[evaluation]["per_split"][split]["mean"] for m, r in methods.items()}
            for split in SPLITS}
    theirs = {split: {m: cell[0] for m, cell in paper.PER_SPLIT.get(task, {}).get(split, {}).items()
                      if m in methods} for split in SPLITS}
    lines = [f"- {split}: ours led by {leader(ours[split])}"
             + (f", the paper's by {leader(theirs[split])}" if theirs[split] else "")
             for split in SPLITS]
    lines += ["", "| Method | drop train to test-large, ours | the paper's |", "| --- | --- | --- |"]
    for method in (m for m in METHODS if m in methods):
        drop = ours["train"][method] - ours["test-large"][method]
        paper_drop = (f"{theirs['train'][method] - theirs['test-large'][method]:.3f}"
                      if method in theirs["train"] else "not in the paper")
        lines.append(f"| {paper.METHOD_NAMES[method]} | {drop:.3f} | {paper_drop} |")
    return lines


def claim_holds(comparison: tuple, ours: dict) -> tuple[bool, str] | None:
    """(whether it holds, the values it compared) of one of the paper's claims
    (`paper.CLAIMS`' comparisons, by `paper.CLAIM_MARGIN`) on `ours` (split -> method ->
    success), or None where ours lacks a method it compares."""
    kind, *args = comparison
    value = lambda split, method: ours[split].get(method)
    if kind == "above":
        split, a, b = args
        if value(split, a) is None or value(split, b) is None:
            return None
        return (value(split, a) > value(split, b) + paper.CLAIM_MARGIN,
                f"{value(split, a):.3f} against {value(split, b):.3f}")
    if kind == "drops_more":
        a, b, start, end = args
        if None in (value(start, a), value(end, a), value(start, b), value(end, b)):
            return None
        drop_a, drop_b = (value(start, m) - value(end, m) for m in (a, b))
        return (drop_a > drop_b + paper.CLAIM_MARGIN,
                f"drops {drop_a:.3f} against {drop_b:.3f}")
    if kind == "lowest":
        split, a = args
        others = [v for m, v in ours[split].items() if m != a and m in paper.TABLE_METHODS]
        if value(split, a) is None or not others:
            return None
        return (value(split, a) < min(others) - paper.CLAIM_MARGIN,
                f"{value(split, a):.3f} against {min(others):.3f}")
    (a,) = args
    if value("train", a) is None:
        return None
    if kind == "fails":
        return value("train", a) < paper.FAILS_BELOW, f"train {value('train', a):.3f}"
    return value("train", a) >= paper.LEARNS_FROM, f"train {value('train', a):.3f}"


def claim_lines(task: str, methods: dict, evaluation: str = "final") -> list[str]:
    """Which of the paper's claims about `task` (`paper.CLAIMS`, section 5) hold on our
    records `methods` under `evaluation` (a record without it counts as none), a line
    each."""
    ours = {split: {m: r[evaluation]["per_split"][split]["mean"] for m, r in methods.items()
                    if evaluation in r} for split in SPLITS}
    lines = []
    for text, comparison in paper.CLAIMS.get(task, ()):
        held = claim_holds(comparison, ours)
        lines.append(f"- {text}: " + ("not measured (a method has no record)" if held is None
                                      else ("holds" if held[0] else "does not hold")
                                      + f" ({held[1]})"))
    return lines


def budget_tables(results_dir: Path) -> list[str]:
    """A section per task with `budget` variant records (`<task>/cpu_budget/`): its
    settings, both evaluations' per-split tables beside the paper's, and the orderings."""
    group = record_group("cpu", "budget")
    lines = []
    for task, methods in load_records(results_dir, group).items():
        first = next(iter(methods.values()))
        settings = ", ".join(f"{k}={v}" for k, v in variant_settings(task, "budget").items())
        lines += [f"## CPU budget: {paper.TASK_NAMES.get(task, task)} ({group}; {settings}; "
                  f"{first['device']}; {len(methods)} of {len(METHODS)} methods)", "",
                  "A reduced budget, far below the paper's: the question is whether its "
                  "orderings hold, not its numbers.", ""]
        for evaluation, name in EVALUATIONS.items():
            lines += [f"Success of {name}:", "", *split_table({task: methods}, (task,), evaluation),
                      ""]
        for evaluation, name in EVALUATIONS.items():  # at a small budget they can differ
            if all(evaluation in record for record in methods.values()):
                lines += [f"Orderings ({name}):", "", *orderings(task, methods, evaluation), "",
                          f"The paper's claims ({name}):", "",
                          *claim_lines(task, methods, evaluation), ""]
    return lines


PAPER_ON_UNSEEN = ("while 3-Exp-Features policies are invariant to the number of controllers "
                   "in the scene, we did not explicitly test for this capability")  # app. C.3


def unseen_tables(results_dir: Path) -> list[str]:
    """A section per record of experiments.studies.unseen_controllers under `<results>/unseen/`
    whose run trained on today's configurations: the run's settings, then its success on
    each bank against the bank's size, beside the paper's sentence that the claim was not
    tested."""
    from experiments.studies.unseen_controllers import table

    lines = []
    for path in sorted((results_dir / "unseen").glob("*.json")):
        record = read_record(path)
        if not of_todays_configurations(record["run"]):
            continue  # in stale_records
        config, task_config = record["run"]["config"], record["run"]["task_config"]
        settings = (f"seeds={config['seeds']}, "
                    f"hide_controllers={config.get('hide_controllers', 0.0)}, "
                    f"observe_walls={task_config.get('observe_walls')}, "
                    f"{record['episodes']} episodes a configuration")
        lines += [f"## {paper.TASK_NAMES.get(config['task'], config['task'])} 3-Exp-Features on "
                  f"banks it never trained on ({path.stem}; {settings}; "
                  f"{record['run']['device']}, {record['run']['revision']})", "",
                  f"The paper (appendix C.3): \"{PAPER_ON_UNSEEN}\".", "",
                  table(record["variants"], None, "exp-features", ""), ""]
    return lines


def transfer_tables(results_dir: Path, out_dir: Path) -> list[str]:
    """A section per task with records of experiments.studies.transfer under
    `<results>/transfer/<task>/`: each policy's success on the test configurations under
    every shift, with its 95% interval (and the episodes that went non-finite, if any),
    the proxy-real row's first 10 trials beside the paper's Real-World row, and one
    picture (success per shift, one marker per policy)."""
    from experiments.studies.transfer import PAPER_TRIALS, SHIFTS

    lines = []
    for task_dir in sorted(p for p in (results_dir / "transfer").glob("*") if p.is_dir()):
        task = task_dir.name
        records = {p.stem: record for p in sorted(task_dir.glob("*.json"))  # none: no row yet
                   if (record := read_record(p))["shifts"]
                   and of_todays_configurations(record)}
        if not records:
            continue
        order = ["scripted", *METHODS]
        rank = lambda n: (order.index(records[n]["policy"]) if records[n]["policy"] in order
                          else len(order), n)
        policies = sorted(records, key=rank)
        names = lambda n: policy_label(n, records[n])
        header = ["shift", *(names(p) for p in policies)]
        rows = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
        for shift in SHIFTS:
            cells = []
            for policy in policies:
                result = records[policy]["shifts"].get(shift)
                skipped = records[policy].get("skipped", {}).get(shift)
                cells.append("n/a" if skipped else "-" if result is None else
                             f"{result['success']:.3f} [{result['interval'][0]:.2f}, "
                             f"{result['interval'][1]:.2f}]"
                             + (f", {result['nonfinite']} non-finite"
                                if result.get("nonfinite") else ""))
            rows.append(f"| {shift} | " + " | ".join(cells) + " |")
        first = [records[p]["shifts"].get("proxy-real", {}).get("first_trials") for p in policies]
        rows.append(f"| proxy-real, first {PAPER_TRIALS} trials | " + " | ".join(
            "-" if v is None else f"{v:.1f}" for v in first) + " |")
        if task in paper.REAL_WORLD:
            real = [records[n]["policy"] for n in policies]
            rows.append(f"| paper's Real-World ({paper.REAL_WORLD_TRIALS} trials) | " + " | ".join(
                "n/a" if p == "scripted" else f"{paper.REAL_WORLD[task][p]:.1f}"
                if p in paper.REAL_WORLD[task] else "not run" for p in real) + " |")
        made = {p: ", ".join(sorted({v.get("device", r["device"]) for v in r["shifts"].values()}))
                   + f", {r['episodes']} episodes a shift, code "
                   + ", ".join(sorted({v["revision"] for v in r["shifts"].values()}))
                   + (f", trained at {r['run']['revision']}" if r.get("run") else "")
                   + "".join(f", {k}={v}" for k, v in changed_settings(task, r).items())
                   + "".join(f", trained with {k}={v}"
                             for k, v in (r.get("run") or {}).get("trained_under", {}).items())
                for p, r in records.items()}
        plot_transfer(task, records, policies, out_dir / f"{task}_transfer.png")
        lines += [f"## {paper.TASK_NAMES.get(task, task)}: success under shifts it never trained "
                  f"on (test configurations)", "",
                  "Success of the policy's mode (the scripted policy: the task's own rule, "
                  "which reads the true state, so the observation-noise rows cannot touch "
                  "it; a samples column: actions drawn from the policy) over the test "
                  "configurations, [95% Wilson interval]; n/a: the task has nothing "
                  "the shift changes. " + "; ".join(f"{names(p)}: {m}" for p, m in made.items())
                  + ".", "", *rows, "", f"![{task} transfer]({task}_transfer.png)", ""]
    return lines


def policy_label(name: str, record: dict) -> str:
    """A transfer record's column: the method's paper name, with what its file name adds
    (`gpu_randomised_exp-single`: "3-Exp-Single (gpu_randomised)") and "samples" where the
    policy's samples acted (`samples_cpu_curriculum_exp-single`: "3-Exp-Single
    (cpu_curriculum, samples)")."""
    from experiments.studies.transfer import SAMPLES_PREFIX

    policy = record["policy"]
    extra = name.removeprefix(SAMPLES_PREFIX).removesuffix(policy).strip("_")
    notes = [n for n in (extra, "samples" if record.get("actions") == "samples" else "") if n]
    return paper.METHOD_NAMES.get(policy, policy) + (f" ({', '.join(notes)})" if notes else "")


def changed_settings(task: str, record: dict) -> dict:
    """The task settings of a transfer `record` that differ from the task's defaults (a
    policy trained on a declared easier variant, say)."""
    defaults = task_settings(task)
    return {k: v for k, v in record.get("task_config", {}).items() if defaults.get(k) != v}


def plot_transfer(task: str, records: dict, policies: list, path: Path) -> None:
    """Success under each shift (x), one marker per record (`policies`: their names, in
    order) with its 95% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments.studies.transfer import SHIFTS

    shifts = [s for s in SHIFTS if any(s in records[p]["shifts"] for p in policies)]
    figure, axes = plt.subplots(figsize=(9, 4))
    for k, policy in enumerate(policies):
        x = [i + 0.8 * (k + 0.5) / len(policies) - 0.4 for i, s in enumerate(shifts)
             if s in records[policy]["shifts"]]
        results = [records[policy]["shifts"][s] for s in shifts if s in records[policy]["shifts"]]
        y = np.array([r["success"] for r in results])
        low, high = np.array([r["interval"] for r in results]).T
        axes.errorbar(x, y, yerr=[y - low, high - y], fmt="o", ms=4, capsize=2,
                      label=policy_label(policy, records[policy]))
    axes.set_xticks(range(len(shifts)), shifts, rotation=60, ha="right", fontsize=7)
    axes.set(ylabel="test success", ylim=(-0.02, 1.02),
             title=f"{paper.TASK_NAMES.get(task, task)}: success under each shift")
    axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def random_selection_tables(results_dir: Path) -> list[str]:
    """Each task's random-selection baselines (`experiments.probes.random_selections --record`,
    records under results_dir/random_selections/ made on today's configurations): the
    success of uniformly random triples and of random single controllers on the train
    configurations, from the task's start and from any other a record's `--set` keys
    name, beside the paper's trained 3-Combo and 1-Ctrlr, which a learnt selection must
    beat."""
    rows = {}
    for path in sorted((Path(results_dir) / "random_selections").glob("*.json")):
        record = read_record(path)
        if of_todays_configurations(record) and not record["config"]["fixed"]:
            start = ", ".join(record["config"].get("set", ())) or "the task's start"
            rows.setdefault(record["config"]["task"], []).append((start, record))
    lines = []
    for task, records in rows.items():
        trained = paper.PER_SPLIT.get(task, {}).get("train", {})
        lines += [f"## {paper.TASK_NAMES.get(task, task)}: what random selections reach "
                  "(train configurations)", "",
                  "| Selection a step | From | Success | Return | Episodes | "
                  "The paper's trained method |", "| --- | --- | --- | --- | --- | --- |"]
        for start, record in sorted(records, key=lambda r: (r[0] != "the task's start", r[0],
                                                            -r[1]["config"]["slots"])):
            slots = record["config"]["slots"]
            beside = "3-combo" if slots == 3 else "1-ctrlr"
            paper_cell = (f"{paper.METHOD_NAMES[beside]} {trained[beside][0]:.3f}"
                          if slots in (1, 3) and beside in trained else "not in the paper")
            what = {3: "a random triple", 1: "one random controller"}.get(
                slots, f"{slots} random controllers")
            lines.append(f"| {what} | {start} | {record['success']:.3f} | "
                         f"{record['return_mean']:.1f} | {record['config']['envs']} | "
                         f"{paper_cell} |")
        lines.append("")
    return lines


def presets_table() -> list[str]:
    """Each paper task's GPU preset (its own sizes over the generic ones) and how it was
    chosen (tasks.TaskSpec.gpu_preset_tuning)."""
    lines = ["| Task | GPU preset | How it was chosen |", "| --- | --- | --- |"]
    for task in (t for names in TABLES.values() for t in names):
        spec = task_spec(task)
        sizes = ", ".join(f"{k}={v}" for k, v in spec.gpu_preset.items()) or "generic"
        lines.append(f"| {paper.TASK_NAMES.get(task, task)} | {sizes} | "
                     f"{spec.gpu_preset_tuning} |")
    return lines


def render(records: dict, preset: str, out_dir: Path, results_dir: Path = EVIDENCE) -> str:
    """The report's first page (report.md): the paper's Tables 1 and 2 beside ours, the
    presets, each task's per-configuration table and curves, the runs, what random
    selections reach and the stale records; writes each task's curves PNG into `out_dir`. The studies follow in
    `render_studies`'s page."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [f"# objctrl results beside the paper's (preset `{preset}`)", "",
             "Each cell: ours, mean (sd) over seeds of the success of the policy's samples "
             "(actions drawn from it, as the paper's stable-baselines policies act by "
             "default), then the paper's. `**!**`: the two differ by more than two standard "
             f"deviations of their difference (floored at {SD_FLOOR}). `{NO_RESULT}`: not run "
             "yet. Each table is repeated for the policy's mode (its deterministic action) "
             "on the same starts. Generated by `make report` from the sweep records made on "
             "today's configurations. The studies (the paper's other settings, CPU budgets, "
             "unseen controllers, transfer, tuning runs) are in "
             f"[{STUDIES_FILE}]({STUDIES_FILE}).", ""]
    for title, tasks in TABLES.items():
        for evaluation, name in EVALUATIONS.items():
            lines += [f"## {title}, {name}", "", *split_table(records, tasks, evaluation), ""]
            for task in (task for task in tasks if task in records):
                lines += [f"The paper's claims on {paper.TASK_NAMES[task]} ({name}):", "",
                          *claim_lines(task, records[task], evaluation), ""]
    lines += ["## GPU presets", "", "Every method of a task trains with the same preset.", "",
              *presets_table(), ""]
    for task, methods in records.items():
        lines += [f"## {paper.TASK_NAMES.get(task, task)}: success per configuration (ours)", "",
                  *config_table(task, methods), ""]
        if task in paper.PER_TEST_CONFIG and task not in paper.SAME_CONFIGURATIONS:
            lines += ["The paper's appendix table of test configurations (its configurations "
                      "are unpublished; ours follow its description, so letters do not name "
                      "the same ones):", "", *paper_config_table(task), ""]
        plot_curves(task, methods, out_dir / f"{task}_curves.png")
        lines += [f"![{task} training curves]({task}_curves.png)", ""]
    lines += ["## Runs", "", *runs_table(records), ""]
    lines += random_selection_tables(results_dir)  # the floor beneath Table 1's methods
    stale = stale_records(results_dir)
    if stale:
        lines += ["## Stale records", "", "Made on other configurations of their task than "
                  "today's (other wall layouts or starts); left out of every table above:", "",
                  *(f"- `{path}`" for path in stale), ""]
    return "\n".join(lines)


SPEED_ENVS = 4096  # the batch at which the report sets Warp's env against JAX's


def env_rates(record: dict, envs: int) -> dict[tuple[str, str], float]:
    """A bench record's env steps/s at `envs` envs by (task, impl)."""
    return {(r["name"].removesuffix("-env"), r.get("impl", "jax")): r["env_steps_per_s"]
            for r in record["results"] if r["name"].endswith("-env") and r.get("batch") == envs}


def speed_tables(results_dir: Path) -> list[str]:
    """`make bench`'s GPU records: each task's Warp env steps/s against JAX's at
    SPEED_ENVS envs where one card measured both (rates from different cards are not
    compared), then each card's own tables."""
    from experiments.speed.bench import markdown

    records = [read_record(path) for path in sorted((results_dir / "bench").glob("*.json"))]
    records = [record for record in records if record.get("platform") == "gpu"]
    if not records:
        return []
    rates = {record["device"]: env_rates(record, SPEED_ENVS) for record in records}
    lines = ["## Speed (`make bench`, GPU)", "",
             f"Warp's env steps/s against JAX's at {SPEED_ENVS} envs, each pair from one card:",
             ""]
    for task in sorted({task for by_key in rates.values() for task, _ in by_key}):
        pairs = [f"{by_key[task, 'warp'] / by_key[task, 'jax']:.1f}x on {device}"
                 for device, by_key in rates.items()
                 if (task, "warp") in by_key and (task, "jax") in by_key]
        lines.append(f"- {paper.TASK_NAMES.get(task, task)}: "
                     f"{'; '.join(pairs) or 'no card has measured both yet'}")
    for record in records:
        lines += ["", f"### {record['device']}", "", *markdown(record).splitlines()[2:]]
    return lines + [""]


def render_studies(results_dir: Path, preset: str, out_dir: Path) -> str:
    """The studies' page (studies.md), beyond the paper's tables: the generalisation
    variants, the CPU-budget comparisons and their orderings, 3-Exp-Features
    on unseen banks, transfer under shifts, the GPU bench and the single tuning runs."""
    lines = [f"# objctrl studies (preset `{preset}`)", "",
             "What the records show beyond the paper's tables (those are in "
             "[report.md](report.md)). Generated by `make report`.", ""]
    lines += variant_tables(results_dir, preset)
    lines += budget_tables(results_dir)
    lines += unseen_tables(results_dir)
    lines += transfer_tables(results_dir, out_dir)
    lines += speed_tables(results_dir)
    single = single_runs_table(results_dir)
    if single:
        lines += ["## Single runs outside the sweep (tuning)", "", *single, ""]
    return "\n".join(lines)


def readme_table(records: dict, preset: str) -> list[str]:
    """One Markdown table of every recorded (task, method): success of the policy's
    samples per split, ours (sd) / the paper's, with each record's device, seeds and env
    steps per seed."""
    lines = [f"| Task | Method | {' | '.join(SPLITS)} | device, seeds x env steps |",
             "| --- | --- |" + " --- |" * (len(SPLITS) + 1)]
    for task, methods in records.items():
        for method in (m for m in METHODS if m in methods):
            record = methods[method]
            cells = [cell(split_result(record, split, "final_sampled"),
                          paper.PER_SPLIT.get(task, {}).get(split, {}).get(method))
                     for split in SPLITS]
            run = (f"{record.get('device', '?')}, {record['config'].get('seeds', '?')} x "
                   f"{record.get('env_steps_per_seed', 0):,}")
            lines.append(f"| {paper.TASK_NAMES.get(task, task)} | "
                         f"{paper.METHOD_NAMES[method]} | {' | '.join(cells)} | {run} |")
    if len(lines) == 2:
        lines.append(f"| no record of preset {preset} yet |" + " |" * (len(SPLITS) + 2))
    return lines


def update_readme(path: Path, table: list[str]) -> None:
    """Replace what lies between README_BEGIN and README_END in `path` with `table`."""
    text = path.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise SystemExit(f"{path} has no {README_BEGIN} ... {README_END} section")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    path.write_text(head + README_BEGIN + "\n" + "\n".join(table) + "\n" + README_END + tail)


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    parser.add_argument("--preset", default="gpu")
    parser.add_argument("--results", type=Path, default=EVIDENCE)
    parser.add_argument("--out", type=Path, default=REPORT_DIR)
    parser.add_argument("--readme", type=Path, help="a file whose results section to rewrite")
    args = parser.parse_args(argv)
    try:
        records = load_records(args.results, args.preset)
        text = render(records, args.preset, args.out, args.results)
        studies = render_studies(args.results, args.preset, args.out)
    except RecordError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text(text)
    (args.out / STUDIES_FILE).write_text(studies)
    if args.readme:
        update_readme(args.readme, readme_table(records, args.preset))
    count = sum(len(m) for m in records.values())
    print(f"{args.out / 'report.md'}: {count} records of preset {args.preset} "
          f"({', '.join(sorted(records)) or 'none'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
