"""`python -m experiments.plan [status|check|run]`: the plan's runner
(`experiments.plan.runner`)."""

from tasks.runtime import prepare_process

prepare_process()  # XLA flags and a quiet MJX before either starts

import sys  # noqa: E402

from experiments.plan.runner import main  # noqa: E402

sys.exit(main())
