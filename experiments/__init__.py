"""Experiments: benchmarks, sweeps, reports and their results.

Where outputs go: every entry point writes its records under `WORK_RESULTS`
(runs/results/, git-ignored) unless told otherwise, so a fresh sweep never stops on, or
overwrites, a committed record. `EVIDENCE` (experiments/results/) holds the committed
records that `make report` reads; it grows only on purpose (`--results
experiments/results`, or the GPU plan, whose items are the tables' evidence).
"""

from pathlib import Path

EVIDENCE = Path(__file__).resolve().parent / "results"
WORK_RESULTS = Path("runs") / "results"
