"""`make report` (experiments/tables/report.py): ours beside the paper's numbers, missing cells
named, large differences flagged, curves drawn."""

import json

import numpy as np
import pytest

import tasks
from experiments.tables import paper, report
from tasks.base import SPLITS

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first


def record(task, method, per_split, seeds=3):
    """A sweep record holding only what the report reads."""
    steps = [100, 200, 300]
    return {"config": {"seeds": seeds, "num_envs": 4, "task": task, "method": method},
            "device": "cpu", "env_steps_per_seed": 300, "train_s": 1.0, "env_steps_per_s": 9.0,
            "revision": "abc123", "configurations": tasks.configuration_digest(task),
            "curves": {"env_steps": steps, "success": np.linspace(0, 1, 9).reshape(3, 3).tolist()},
            "final": {"per_split": {s: {"mean": m, "std": sd, "per_seed": [m] * seeds}
                                    for s, (m, sd) in per_split.items()},
                      "per_config": {"train/A": [1.0, 0.5, 0.0]}}}


def test_differs_uses_two_sds_of_the_difference():
    assert report.differs((0.9, 0.03), (0.371, 0.246))
    assert not report.differs((0.9, 0.1), (0.7, 0.1))  # 0.2 < 2 * 0.141
    assert report.differs((0.9, 0.06), (0.7, 0.05))  # 0.2 > 2 * 0.078
    assert not report.differs((1.0, 0.0), (0.99, 0.0))  # within the floor


def test_report_sets_ours_beside_the_papers_and_names_missing_cells(tmp_path):
    results = tmp_path / "results"
    for method, splits in {"ee-space": {"train": (0.88, 0.10), "test-small": (0.94, 0.07),
                                        "test-large": (0.913, 0.06)},
                           "exp-single": {"train": (0.98, 0.02), "test-small": (0.99, 0.03),
                                          "test-large": (0.95, 0.06)}}.items():
        path = results / "blockfit" / "gpu" / f"{method}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        made = record("blockfit", method, splits)
        if method == "exp-single":  # the other, an older record, kept no sampled success
            made["final_sampled"] = record("blockfit", method, {
                s: (m - 0.02, sd - 0.01) for s, (m, sd) in splits.items()})["final"]
        path.write_text(json.dumps(made))
    horizon = results / "blockfit" / "gpu_paper-horizon" / "ee-space.json"
    horizon.parent.mkdir()
    horizon.write_text(json.dumps(record("blockfit", "ee-space", {
        "train": (0.9, 0.1), "test-small": (0.8, 0.1), "test-large": (0.4, 0.2)})))
    randomised = results / "blockfit" / "cpu_budget-randomised" / "exp-single.json"
    randomised.parent.mkdir()
    randomised.write_text(json.dumps(record("blockfit", "exp-single", {
        "train": (0.85, 0.1), "test-small": (0.8, 0.1), "test-large": (0.75, 0.1)})))
    longer = results / "hexscrew" / "gpu_long" / "exp-single.json"  # a task's own, on a GPU
    longer.parent.mkdir(parents=True)
    longer.write_text(json.dumps(record("hexscrew", "exp-single", {
        "train": (0.6, 0.1), "test-small": (0.5, 0.1), "test-large": (0.4, 0.1)})))
    tuning = results / "train" / "blockpush_exp-multi_256envs.json"
    tuning.parent.mkdir(parents=True)
    tuning.write_text(json.dumps(record("blockpush", "exp-multi", {
        "train": (0.079, 0.034), "test-small": (0.062, 0.053), "test-large": (0.016, 0.021)})))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    studies = (tmp_path / "out" / "studies.md").read_text()
    assert "||" not in text + studies  # every table row well formed
    assert "| blockpush_exp-multi_256envs | cpu | 3 x 4 | 300 | 0.079 (0.034) |" in studies
    table_1 = text.split("## Table 1 (block tasks), the policy's mode", 1)[1].split("##", 1)[0]
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): line
            for line in table_1.splitlines() if line.startswith("| Block Fit |")}
    large = rows[("Block Fit", "test-large")]
    assert "0.913 (0.060) / 0.371 (0.246) **!**" in large  # EE-Space beats the paper's by far
    assert "0.950 (0.060) / 0.974 (0.048) |" in large  # within noise: not flagged
    assert "no result / 0.396 (0.423)" in large  # 1-Ctrlr not run
    assert "no result / not in the paper" in large  # 3-Exp-Features has no Table 1 column
    assert all("no result" in cell for cell in rows[("Block Fit", "train")].split("|")[4:7])
    assert table_1.count("| Block Push |") == 3 and "| Hex-Screw |" in text
    sampled = text.split("## Table 1 (block tasks), the policy's samples", 1)[1].split("##")[0]
    assert "| Block Fit | test-large | no result / 0.371 (0.246) |" in sampled  # not kept
    assert "0.930 (0.050) / 0.974 (0.048) |" in sampled  # 3-Exp-Single's sampled success
    assert "| Block Fit | num_steps=24, total_env_steps=1000000 | not tuned on any method |" in text
    assert "| train/A | 0.500 (0.408) | 0.500 (0.408) |" in text
    assert (tmp_path / "out" / "blockfit_curves.png").stat().st_size > 1000
    assert paper.PER_SPLIT["blockpush"]["test-large"]["exp-multi"] == (0.788, 0.132)
    variant = studies.split("## Variant `paper-horizon` (task.episode_length=120,", 1)[1]
    assert "| Block Fit | test-large | 0.400 (0.200) / 0.371 (0.246) |" in variant
    randomised = studies.split("## Variant `budget-randomised` (seeds=3,", 1)[1].split("\n## ")[0]
    assert "task.randomize=friction=0.5:2" in randomised  # the ranges, written out
    assert "0.750 (0.100) / 0.974 (0.048)" in randomised  # 3-Exp-Single's test-large
    assert text.count("| Block Fit | test-large |") == 2  # mode, samples
    assert studies.count("| Block Fit | test-large |") == 2  # both variants
    longer = studies.split("## Variant `long` (total_env_steps=12288000; preset `gpu`)", 1)[1]
    assert "| 0.400 (0.100) / 0.936 (0.028) **!** |" in longer  # its test-large, flagged
    assert "[studies.md](studies.md)" in text


def test_report_rewrites_only_the_readme_results_section(tmp_path):
    results = tmp_path / "results" / "blockfit" / "gpu"
    results.mkdir(parents=True)
    made = record("blockfit", "ee-space", {"train": (0.5, 0.1), "test-small": (0.5, 0.1),
                                           "test-large": (0.5, 0.1)})  # the mode's
    made["final_sampled"] = record("blockfit", "ee-space", {
        "train": (0.88, 0.10), "test-small": (0.94, 0.07), "test-large": (0.913, 0.06)})["final"]
    (results / "ee-space.json").write_text(json.dumps(made))
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{report.README_BEGIN}\nold table\n{report.README_END}\n\nrest\n")
    args = ["--results", str(tmp_path / "results"), "--out", str(tmp_path / "out")]
    assert report.main(args + ["--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# title\n\n") and text.endswith(f"{report.README_END}\n\nrest\n")
    assert "old table" not in text
    assert ("| Block Fit | EE-Space | 0.880 (0.100) / 0.870 (0.213) | 0.940 (0.070) / "
            in text), text
    assert "0.913 (0.060) / 0.371 (0.246) **!** | cpu, 3 x 300 |" in text
    assert "0.500 (0.100)" not in text  # the README shows the samples, not the mode
    readme.write_text("# no section\n")
    with pytest.raises(SystemExit, match="no <!-- results"):
        report.main(args + ["--readme", str(readme)])


def test_records_of_other_configurations_are_stale_and_kept_out_of_the_tables(tmp_path):
    """A record made on other wall layouts (its configuration digest differs from today's,
    or it kept none) is listed as stale, not tabled; random-selection records sit beside
    the paper's trained methods."""
    results = tmp_path / "results"
    for method, digest in (("ee-space", "another layout's"), ("exp-single", None)):
        path = results / "blockfit" / "gpu" / f"{method}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        made = record("blockfit", method, {s: (0.777, 0.01) for s in SPLITS})
        made["configurations"] = digest
        path.write_text(json.dumps(made))
    current = results / "blockfit" / "gpu" / "1-ctrlr.json"
    current.write_text(json.dumps(record("blockfit", "1-ctrlr", {s: (0.666, 0.01) for s in SPLITS})))
    for slots, success, start in ((3, 0.024, []), (1, 0.002, []),
                                  (3, 0.5, ["task.start_region=near"])):
        path = results / "random_selections" / f"blockfit_{slots}{''.join(start)}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({
            "config": {"task": "blockfit", "slots": slots, "envs": 1024, "seed": 0, "fixed": [],
                       "set": start},
            "configurations": tasks.configuration_digest("blockfit"), "success": success,
            "return_mean": 12.0}))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    tables, stale = text.split("## Stale records", 1)
    assert "0.777" not in tables and "0.666 (0.010)" in tables
    assert "`blockfit/gpu/ee-space.json`" in stale and "`blockfit/gpu/exp-single.json`" in stale
    assert "`blockfit/gpu/1-ctrlr.json`" not in stale
    assert ("| a random triple | the task's start | 0.024 | 12.0 | 1024 | 3-Combo 0.294 |"
            in tables)
    assert ("| one random controller | the task's start | 0.002 | 12.0 | 1024 | 1-Ctrlr 0.778 |"
            in tables)
    assert "| a random triple | task.start_region=near | 0.500 | 12.0 | 1024 |" in tables


def test_hexscrew_sizes_show_the_papers_cell_beside_ours(tmp_path):
    results = tmp_path / "results"
    path = results / "hexscrew" / "gpu" / "exp-single.json"
    path.parent.mkdir(parents=True)
    made = record("hexscrew", "exp-single", {"train": (0.9, 0.1), "test-small": (0.8, 0.1),
                                             "test-large": (0.7, 0.1)})
    made["final"]["per_config"] = {"test-large/x0.7": [1.0, 0.5], "train/x1": [1.0, 1.0]}
    path.write_text(json.dumps(made))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    assert "| test-large/x0.7 | 0.750 (0.250) / 0.97 (0.02) |" in text
    assert "| train/x1 | 1.000 (0.000) |" in text  # a train size has no paper cell
    assert "Paper test config" not in text


def test_a_claim_holds_only_by_its_margin_and_unmeasured_without_its_methods():
    """The paper's claims (`paper.CLAIMS`) hold on ours only where the comparison clears
    `paper.CLAIM_MARGIN`; a claim about a method without a record is not measured."""
    margin = paper.CLAIM_MARGIN
    ours = {"train": {"exp-single": 0.9, "3-combo": 0.2, "1-ctrlr": 0.9 - margin / 2},
            "test-small": {"exp-single": 0.9, "1-ctrlr": 0.9},
            "test-large": {"exp-single": 0.9, "ee-space": 0.9 - 2 * margin,
                           "1-ctrlr": 0.9 - 2 * margin, "3-priority": 0.9 - 3 * margin}}
    held = lambda comparison: report.claim_holds(comparison, ours)
    assert held(("above", "test-large", "exp-single", "ee-space"))[0]
    assert not held(("above", "train", "exp-single", "1-ctrlr"))[0]  # within the margin
    assert not held(("above", "test-large", "3-priority", "ee-space"))[0]
    assert held(("drops_more", "1-ctrlr", "exp-single", "test-small", "test-large"))[0]
    assert held(("lowest", "train", "3-combo"))[0]
    assert held(("above", "train", "exp-single", "exp-multi")) is None
    assert held(("fails", "3-combo")) == (False, "train 0.200")
    assert held(("learns", "exp-single"))[0]


def test_budget_records_get_their_own_tables_and_orderings(tmp_path):
    results = tmp_path / "results"
    for method, (train, large) in {"ee-space": (0.9, 0.3), "exp-single": (0.95, 0.9)}.items():
        path = results / "blockfit" / "cpu_budget" / f"{method}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        made = record("blockfit", method, {
            "train": (train, 0.05), "test-small": (train, 0.05), "test-large": (large, 0.1)})
        sampled = {"train": 0.5, "test-small": 0.5, "test-large": 0.2 if method == "ee-space" else 0.1}
        made["final_sampled"] = {"per_split": {s: {"mean": m, "std": 0.0, "per_seed": [m] * 3}
                                               for s, m in sampled.items()}, "per_config": {}}
        path.write_text(json.dumps(made))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "studies.md").read_text()
    section = text.split("## CPU budget: Block Fit", 1)[1]
    by_samples = section.split("Orderings (the policy's samples):", 1)[1]
    assert "- test-large: ours led by EE-Space (0.200)" in by_samples
    assert "seeds=3" in section.split("\n", 1)[0] and "2 of 7 methods" in section
    assert "- test-large: ours led by 3-Exp-Single (0.900), the paper's by 3-Exp-Single (0.974)" \
        in section
    assert "| EE-Space | 0.600 | 0.499 |" in section
    claims = section.split("The paper's claims (the policy's mode):", 1)[1]
    assert ("- 3-Exp-Single above EE-Space on test-large (EE-Space performs poorly on large "
            "deviations): holds (0.900 against 0.300)") in claims
    assert "- 3-Priority above EE-Space on test-large: not measured" in claims


def test_unseen_controller_records_get_a_table_beside_the_papers_sentence(tmp_path):
    """A record of experiments.studies.unseen_controllers under <results>/unseen/ whose run
    trained on today's configurations becomes a section: the run's settings, a row per bank
    in order of size (mode / samples; n/a where it was skipped), and the paper's sentence
    that the claim was not tested. One whose run trained on other layouts is stale."""
    results = tmp_path / "results"
    split = lambda m: {s: {"mean": m, "std": 0.0, "per_seed": [m, m]} for s in SPLITS}
    unseen = {"episodes": 4, "run": {
        "config": {"task": "blockfit", "seeds": 2, "hide_controllers": 0.3},
        "task_config": {"observe_walls": False}, "device": "NVIDIA H100", "revision": "abc",
        "configurations": tasks.configuration_digest("blockfit"), "final": {}}, "variants": {
            "with-1-duplicate": {"controllers": 27, "per_split": split(0.5)},
            "own": {"controllers": 26, "per_split": split(0.75),
                    "sampled": {"per_split": split(0.875)}},
            "distractor-wall": {"controllers": 31, "skipped": "its observation differs"}}}
    (results / "unseen").mkdir(parents=True)
    (results / "unseen" / "blockfit-unseen.json").write_text(json.dumps(unseen))
    old_layouts = {**unseen, "run": {**unseen["run"], "configurations": "other layouts"}}
    (results / "unseen" / "blockfit-old.json").write_text(json.dumps(old_layouts))
    (results / "train").mkdir()  # a stopped run's curves, no final evaluation: no row
    (results / "train" / "stopped.json").write_text(json.dumps({"about": "x", "curves": {}}))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    section = (tmp_path / "out" / "studies.md").read_text().split(
        "## Block Fit 3-Exp-Features on banks it never trained on", 1)[1]
    assert "hide_controllers=0.3, observe_walls=False" in section.split("\n", 1)[0]
    assert report.PAPER_ON_UNSEEN in section
    rows = [line for line in section.splitlines()
            if line.startswith("| ") and "bank" not in line and "---" not in line]
    assert [row.split(" | ")[0] for row in rows[:3]] == ["| own", "| with-1-duplicate",
                                                         "| distractor-wall"]
    assert "| own | 26 | 0.750 / 0.875 | 0.750 / 0.875 | 0.750 / 0.875 |" in section
    assert "| with-1-duplicate | 27 | 0.500 | 0.500 | 0.500 |" in section  # mode alone
    assert "n/a" in section
    assert "(blockfit-old;" not in (tmp_path / "out" / "studies.md").read_text()
    assert "- `unseen/blockfit-old.json`" in (tmp_path / "out" / "report.md").read_text()


def test_transfer_records_get_a_table_beside_the_papers_real_world_row(tmp_path):
    """Records of experiments.studies.transfer under <results>/transfer/<task>/ become one table
    per task: a row per shift (n/a where the task has nothing it changes), a column per
    record with its interval (two of one method apart by their file names and by whether
    its samples acted), proxy-real's
    first 10 trials beside the paper's Real-World row, each policy's task settings where
    they are not the defaults and the shifts it trained under, episodes gone non-finite
    where there are any, and the picture; a record with no row yet is left out."""
    results = tmp_path / "results"
    result = lambda p: {"success": p, "interval": [p - 0.05, p + 0.05], "first_trials": p,
                        "revision": "abc"}
    records = {
        "scripted": {"policy": "scripted", "device": "cpu", "episodes": 256, "run": None,
                     "skipped": {"torque limits x0.8": "nothing to change"},
                     "shifts": {"nominal": result(1.0), "proxy-real": result(0.9)}},
        "exp-single": {"policy": "exp-single", "device": "cpu", "episodes": 256,
                       "run": {"revision": "def"}, "skipped": {},
                       "task_config": {**tasks.task_settings("hexscrew"), "episode_length": 100},
                       "shifts": {"nominal": result(0.8), "proxy-real": result(0.4)}},
        "gpu_randomised_exp-single": {"policy": "exp-single", "device": "H100", "episodes": 256,
                                      "run": {"revision": "fed", "trained_under":
                                              {"randomize": "mass=0.8:1.2"}}, "skipped": {},
                                      "shifts": {"nominal": {**result(0.7), "nonfinite": 2}}},
        "samples_gpu_exp-single": {"policy": "exp-single", "actions": "samples",
                                   "device": "H100", "episodes": 256,
                                   "run": {"revision": "fed"}, "skipped": {},
                                   "shifts": {"nominal": result(0.9)}},
        "in-socket_ee-space": {"policy": "ee-space", "device": "cpu", "episodes": 32,
                               "run": {"revision": "123"}, "skipped": {}, "shifts": {}}}
    (results / "transfer" / "hexscrew").mkdir(parents=True)
    for name, record in records.items():
        (results / "transfer" / "hexscrew" / f"{name}.json").write_text(
            json.dumps({"task": "hexscrew", **record}))
    assert report.main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    section = (tmp_path / "out" / "studies.md").read_text().split(
        "## Hex-Screw: success under shifts it never trained on", 1)[1].split("\n## ", 1)[0]
    assert ("| shift | scripted | 3-Exp-Single | 3-Exp-Single (gpu_randomised) | "
            "3-Exp-Single (gpu, samples) |") in section
    assert ("| nominal | 1.000 [0.95, 1.05] | 0.800 [0.75, 0.85] | 0.700 [0.65, 0.75], "
            "2 non-finite | 0.900 [0.85, 0.95] |") in section
    assert "| torque limits x0.8 | n/a | - | - | - |" in section
    assert "| proxy-real, first 10 trials | 0.9 | 0.4 | - | - |" in section
    assert "| paper's Real-World (10 trials) | n/a | 0.9 | 0.9 | 0.9 |" in section
    assert "trained at def, episode_length=100" in section  # a setting off the default
    assert "code abc, episode_length" not in section.split("3-Exp-Single:")[0]
    assert "trained at fed, trained with randomize=mass=0.8:1.2" in section
    assert (tmp_path / "out" / "hexscrew_transfer.png").exists()


def test_speed_compares_warp_with_jax_only_where_one_card_measured_both(tmp_path):
    """The studies' speed section sets Warp's env rate against JAX's per card: a pair split
    over two cards (Door's here) is not compared; a CPU bench file is left out."""
    env = lambda task, impl, rate: {"name": f"{task}-env", "impl": impl, "batch": 4096,
                                    "env_steps_per_s": rate, "physics_steps_per_s": rate * 20,
                                    "step_compile_s": 1.0, "revision": "r"}
    cards = {"GPU_A": [env("hexscrew", "jax", 1.0), env("hexscrew", "warp", 3.8),
                       env("door", "warp", 5.0)],
             "GPU_B": [env("door", "jax", 1.0)], "cpu": [env("hexscrew", "jax", 0.1)]}
    (tmp_path / "bench").mkdir()
    for name, rows in cards.items():
        (tmp_path / "bench" / f"{name}.json").write_text(json.dumps(
            {"device": name, "platform": "cpu" if name == "cpu" else "gpu",
             "results": rows}))
    text = "\n".join(report.speed_tables(tmp_path))
    assert "- Hex-Screw: 3.8x on GPU_A" in text
    assert f"- {paper.TASK_NAMES['door']}: no card has measured both yet" in text
    assert "### GPU_A" in text and "### GPU_B" in text and "### cpu" not in text
