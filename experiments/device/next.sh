#!/usr/bin/env bash
# On a GPU machine of the device tool (carry: [".whl"]): one step of the plan of
# experiments/plan/plan.toml. A start check says in one line whether the project runs
# here; then the first unfinished units of work that fit NEXT_S seconds (default
# limits.toml's call_s, for a call of at most 600 s) run in plan order, each
# packed into $OUT as soon as it ends: results.tar.gz (records, scripted and bench files)
# and resume_*.tar.gz (the learner checkpoint of a method cut off), next.log (everything
# printed) and summary.txt (one line: what ran, what is next). Back here: `python -m
# experiments.device.transport unpack DIR`, commit, `make report`.
# Usage: OBJCTRL_REVISION=<commit> [NEXT_S=540] bash experiments/device/next.sh
source "$(dirname "$0")/setup.sh"
set +e +o pipefail  # what finished is packed whatever fails later
python3 -m experiments.device.transport run ${NEXT_S:+--seconds "$NEXT_S"} --out "$OUT" 2>&1 \
  | grep --line-buffered -v "import .*warp"
ls -la "$OUT"
