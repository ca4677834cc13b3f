"""Experiments: benchmarks, sweeps, reports and their results.

Where outputs go: every entry point writes its records under `WORK_RESULTS`
(runs/results/, git-ignored) unless told otherwise, so a fresh sweep never stops on, or
overwrites, a committed record. `EVIDENCE` (experiments/results/) holds the committed
records that `make report` reads; it grows only on purpose (`--results
experiments/results`, or the GPU plan, whose items are the tables' evidence). What runs
leave besides records, kept policies and resume checkpoints, lies beside them, in the
artifacts folder (`artifacts_beside`: experiments/artifacts/ for the committed records),
the policies with a manifest (`experiments.plan.artifacts`).
"""

from pathlib import Path

EVIDENCE = Path(__file__).resolve().parent / "results"
WORK_RESULTS = Path("runs") / "results"


def artifacts_beside(results: Path) -> Path:
    """The artifacts folder of the records folder `results`: its sibling `artifacts/`,
    holding the kept policies (`policies/`) and resume checkpoints (`resume/`)."""
    return Path(results).parent / "artifacts"


def policies_beside(results: Path) -> Path:
    """Where the kept policies of the records folder `results` lie (with their manifest)."""
    return artifacts_beside(results) / "policies"


def checkpoints_beside(results: Path) -> Path:
    """Where the kept resume checkpoints of the records folder `results` lie, one folder
    `<task>/<group>/<method>` each."""
    return artifacts_beside(results) / "resume"

