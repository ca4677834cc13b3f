"""The paper's reported success rates (Sharma, Liang et al., CoRL 2020), transcribed from
its LaTeX source: Table 1 (block tasks), Table 2 (Franka tasks, with its Real-World rows) and
the appendix tables of per-configuration test success (Block Fit, Block Push, Hex-Screw, Door-Opening). Values are (mean, sd) over 8 seeds;
a method the table leaves out is absent. `make report` sets ours beside these."""

from __future__ import annotations

METHOD_NAMES = {"ee-space": "EE-Space", "1-ctrlr": "1-Ctrlr", "3-priority": "3-Priority",
                "3-combo": "3-Combo", "exp-single": "3-Exp-Single", "exp-multi": "3-Exp-Multi",
                "exp-features": "3-Exp-Features"}
TASK_NAMES = {"blockfit": "Block Fit", "blockpush": "Block Push", "hexscrew": "Hex-Screw",
              "door": "Door-Open", "reach1d": "Reach1D (test task)"}

TABLE_METHODS = ("ee-space", "1-ctrlr", "3-priority", "3-combo", "exp-single", "exp-multi")


def _rows(rows: dict) -> dict:
    return {split: dict(zip(TABLE_METHODS, cells)) for split, cells in rows.items()}


# Table 1 (block tasks) and Table 2 (Franka tasks, simulation rows): split -> method -> (mean, sd).
PER_SPLIT = {
    "blockfit": _rows({
        "train": [(0.87, 0.213), (0.778, 0.38), (0.936, 0.032), (0.294, 0.18), (0.998, 0.002),
                  (1.00, 0.0)],
        "test-small": [(0.87, 0.10), (0.916, 0.14), (0.99, 0.001), (0.184, 0.12), (0.99, 0.001),
                       (0.99, 0.01)],
        "test-large": [(0.371, 0.246), (0.396, 0.423), (0.877, 0.141), (0.165, 0.23),
                       (0.974, 0.048), (0.953, 0.087)]}),
    "blockpush": _rows({
        "train": [(0.966, 0.046), (0.594, 0.087), (0.548, 0.129), (0.0, 0.0), (0.974, 0.025),
                  (0.978, 0.022)],
        "test-small": [(0.912, 0.045), (0.577, 0.193), (0.396, 0.041), (0.0, 0.0),
                       (0.945, 0.045), (0.960, 0.030)],
        "test-large": [(0.518, 0.185), (0.152, 0.137), (0.376, 0.032), (0.0, 0.0),
                       (0.751, 0.103), (0.788, 0.132)]}),
    "hexscrew": _rows({
        "train": [(0.002, 0.002), (0.183, 0.303), (0.960, 0.048), (0.774, 0.194), (0.984, 0.01),
                  (0.980, 0.016)],
        "test-small": [(0.00, 0.00), (0.13, 0.072), (0.62, 0.045), (0.429, 0.430),
                       (0.963, 0.01), (0.966, 0.015)],
        "test-large": [(0.00, 0.00), (0.026, 0.025), (0.633, 0.081), (0.34, 0.057),
                       (0.936, 0.028), (0.936, 0.035)]}),
    "door": _rows({
        "train": [(0.002, 0.006), (0.947, 0.021), (0.982, 0.007), (0.984, 0.013), (0.987, 0.009),
                  (0.984, 0.015)],
        "test-small": [(0.066, 0.063), (0.922, 0.043), (0.965, 0.046), (0.975, 0.011),
                       (0.997, 0.006), (0.992, 0.015)],
        "test-large": [(0.000, 0.001), (0.936, 0.032), (0.983, 0.006), (0.985, 0.007),
                       (0.996, 0.005), (0.994, 0.013)]}),
}

# Table 2's Real-World rows: the success of 10 trials on the real Franka, with Table 4's
# real-world impedance (EE-Space was not run). experiments.studies.transfer's proxy-real row
# sits
# beside them.
REAL_WORLD = {
    "hexscrew": {"1-ctrlr": 0.0, "3-priority": 0.5, "3-combo": 0.0, "exp-single": 0.9,
                 "exp-multi": 0.6},
    "door": {"1-ctrlr": 0.0, "3-priority": 1.0, "3-combo": 0.9, "exp-single": 1.0,
             "exp-multi": 1.0},
}
REAL_WORLD_TRIALS = 10

_APPENDIX_METHODS = ("ee-space", "1-ctrlr", "3-priority", "3-combo", "exp-features",
                     "exp-single", "exp-multi")


def _configs(rows: dict) -> dict:
    return {name: dict(zip(_APPENDIX_METHODS, cells)) for name, cells in rows.items()}


# Appendix tables of test success per configuration: config -> method -> (mean, sd). The
# paper's block layouts and door placements are unpublished (ours follow its description),
# so those rows are the paper's configurations, not ours of the same letter; Hex-Screw's
# sizes are the paper's own (`SAME_CONFIGURATIONS`).
PER_TEST_CONFIG = {
    "blockfit": _configs({
        "A": [(0.86, 0.07), (0.98, 0.01), (1.0, 0.0), (0.19, 0.12), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0)],
        "B": [(1.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.20, 0.14), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0)],
        "C": [(0.85, 0.27), (0.96, 0.03), (0.97, 0.03), (0.18, 0.08), (0.98, 0.01), (0.99, 0.01), (0.96, 0.01)],
        "D": [(0.89, 0.14), (0.71, 0.31), (1.0, 0.03), (0.165, 0.06), (1.0, 0.0), (1.0, 0.0), (1.0, 0.01)],
        "E": [(0.16, 0.23), (0.64, 0.16), (0.76, 0.16), (0.0375, 0.05), (0.97, 0.02), (0.99, 0.01), (0.99, 0.02)],
        "F": [(0.75, 0.39), (0.87, 0.16), (1.0, 0.0), (0.20, 0.14), (0.98, 0.01), (1.0, 0.0), (1.0, 0.0)],
        "G": [(0.17, 0.30), (0.08, 0.23), (0.75, 0.45), (0.02, 0.03), (0.89, 0.13), (0.82, 0.23), (0.90, 0.15)],
        "H": [(0.50, 0.53), (0.0, 0.0), (1.0, 0.0), (0.27, 0.18), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0)]}),
    "blockpush": _configs({
        "A": [(0.94, 0.06), (0.62, 0.47), (0.43, 0.47), (0.0, 0.0), (0.97, 0.02), (0.98, 0.01), (0.99, 0.00)],
        "B": [(0.27, 0.28), (0.27, 0.30), (0.38, 0.43), (0.0, 0.0), (0.50, 0.27), (0.72, 0.18), (0.65, 0.30)],
        "C": [(0.86, 0.23), (0.30, 0.40), (0.43, 0.37), (0.0, 0.0), (0.91, 0.10), (0.97, 0.01), (0.97, 0.04)],
        "D": [(0.70, 0.28), (0.07, 0.13), (0.42, 0.46), (0.0, 0.0), (0.89, 0.06), (0.93, 0.07), (0.88, 0.12)],
        "E": [(0.48, 0.31), (0.01, 0.01), (0.36, 0.39), (0.0, 0.0), (0.79, 0.17), (0.69, 0.23), (0.67, 0.17)],
        "F": [(0.96, 0.03), (0.73, 0.41), (0.38, 0.42), (0.0, 0.0), (0.88, 0.11), (0.95, 0.06), (0.96, 0.03)],
        "G": [(0.89, 0.10), (0.67, 0.49), (0.35, 0.39), (0.0, 0.0), (0.97, 0.03), (0.92, 0.06), (0.89, 0.07)],
        "H": [(0.61, 0.26), (0.27, 0.41), (0.34, 0.38), (0.0, 0.0), (0.79, 0.11), (0.78, 0.10), (0.88, 0.07)]}),
    "hexscrew": _configs({  # tab:franka_hex_screw_result, keyed by our size names
        "x0.7": [(0.0, 0.0), (0.05, 0.14), (0.69, 0.44), (0.45, 0.43), (0.95, 0.04), (0.97, 0.02), (0.96, 0.035)],
        "x0.8": [(0.0, 0.0), (0.11, 0.17), (0.66, 0.49), (0.43, 0.43), (0.97, 0.05), (0.96, 0.03), (0.98, 0.01)],
        "x1.1": [(0.0, 0.0), (0.21, 0.37), (0.63, 0.49), (0.43, 0.36), (0.96, 0.03), (0.98, 0.03), (0.97, 0.03)],
        "x1.2": [(0.0, 0.0), (0.07, 0.15), (0.57, 0.42), (0.44, 0.42), (0.97, 0.04), (0.95, 0.03), (0.95, 0.04)],
        "x1.4": [(0.0, 0.0), (0.0, 0.0), (0.67, 0.48), (0.34, 0.36), (0.92, 0.03), (0.94, 0.04), (0.95, 0.03)],
        "x1.5": [(0.0, 0.0), (0.03, 0.14), (0.54, 0.46), (0.24, 0.36), (0.92, 0.04), (0.90, 0.05), (0.92, 0.03)]}),
    "door": _configs({  # tab:door_open_gen_result; A and B make Table 2's test-small, C its test-large
        "A": [(0.13, 0.13), (0.87, 0.06), (0.93, 0.08), (0.97, 0.01), (0.99, 0.01), (0.99, 0.01), (0.99, 0.01)],
        "B": [(0.00, 0.00), (0.96, 0.02), (0.99, 0.01), (0.99, 0.01), (0.99, 0.01), (0.99, 0.01), (0.99, 0.02)],
        "C": [(0.00, 0.00), (0.93, 0.03), (0.99, 0.01), (0.99, 0.01), (1.00, 0.00), (0.99, 0.01), (0.99, 0.01)]}),
}

SAME_CONFIGURATIONS = ("hexscrew",)  # tasks whose configuration names are the paper's


# The paper's claims about Tables 1 and 2 (section 5, "Block Tasks" and "Franka Tasks"), as
# comparisons of mean success that `experiments.tables.report.claim_lines` checks on ours:
# ("above", split, a, b): a's success above b's; ("drops_more", a, b, from, to): a loses more
# than b from split `from` to split `to`; ("lowest", split, a): a below every other method of
# the paper's tables; each by CLAIM_MARGIN at least (ours: the paper's gaps are 0.3 to 0.6).
# ("fails", a) / ("learns", a): a's train success below FAILS_BELOW / at least LEARNS_FROM
# (ours: the paper says "does not make progress" and "able to learn").
CLAIM_MARGIN, FAILS_BELOW, LEARNS_FROM = 0.1, 0.2, 0.5
_BLOCK_CLAIMS = (
    ("3-Exp-Single above EE-Space on test-large (EE-Space performs poorly on large deviations)",
     ("above", "test-large", "exp-single", "ee-space")),
    ("EE-Space loses more than 3-Exp-Single from train to test-large",
     ("drops_more", "ee-space", "exp-single", "train", "test-large")),
    ("1-Ctrlr loses more than 3-Exp-Single from test-small to test-large",
     ("drops_more", "1-ctrlr", "exp-single", "test-small", "test-large")),
    ("3-Combo below every other method on train (its failure in Table 1)",
     ("lowest", "train", "3-combo")),
)
CLAIMS = {
    "blockfit": _BLOCK_CLAIMS + (
        ("3-Priority above EE-Space on test-large",
         ("above", "test-large", "3-priority", "ee-space")),),
    "blockpush": _BLOCK_CLAIMS + (
        ("3-Exp-Single above 1-Ctrlr on train (1-Ctrlr performs poorly on Block Push)",
         ("above", "train", "exp-single", "1-ctrlr")),
        ("3-Exp-Single above 3-Priority on train (3-Priority performs poorly on Block Push)",
         ("above", "train", "exp-single", "3-priority"))),
    "hexscrew": (("EE-Space does not make progress", ("fails", "ee-space")),
                 ("1-Ctrlr does not make progress on Hex-Screw", ("fails", "1-ctrlr")),
                 *((f"{METHOD_NAMES[m]} learns Hex-Screw", ("learns", m))
                   for m in ("3-priority", "3-combo", "exp-single", "exp-multi"))),
    "door": (("EE-Space does not make progress", ("fails", "ee-space")),
             ("1-Ctrlr makes progress on Door-Open", ("learns", "1-ctrlr")),
             *((f"{METHOD_NAMES[m]} learns Door-Open", ("learns", m))
               for m in ("3-priority", "3-combo", "exp-single", "exp-multi"))),
}
