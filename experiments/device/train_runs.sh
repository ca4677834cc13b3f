#!/usr/bin/env bash
# On an offline GPU machine: single training runs outside the sweep (tuning), each
# TASK:METHOD with 8 seeds on the GPU preset plus $EXTRA, e.g.
#   EXTRA="--set num_envs=256" bash experiments/device/train_runs.sh blockpush:exp-multi
# Copies each run's results.json and log to $OUT as TASK_METHOD.json / .log.
source "$(dirname "$0")/setup.sh"
for run in "$@"; do
  task=${run%%:*} method=${run#*:}
  python3 -m train --task "$task" --method "$method" --seeds 8 --preset gpu \
    --out "/tmp/runs/$task/$method" ${EXTRA:-} 2>&1 | grep --line-buffered -v "import .*warp" \
    | tee "$OUT/${task}_${method}.log"
  cp "/tmp/runs/$task/$method/results.json" "$OUT/${task}_${method}.json"
done
