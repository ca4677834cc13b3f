#!/usr/bin/env bash
# On an offline GPU machine: TASK's scripted policy on every split with STARTS (default 32)
# starts per configuration, under JAX and (where warp-lang is carried) Warp physics, then
# its bench rows (the env and raw mjx.step at 1024, 4096 and 16384 envs; no PPO, no peer),
# all into $OUT: scripted_TASK_SPLIT.json and bench/<device>.json (merge it here with
# `python -m experiments.speed.bench --merge FILE`). The device queue (next.sh) runs the same
# checks as its scripted and bench items.
# Usage: OBJCTRL_REVISION=<commit> [STARTS=32] bash experiments/device/task_checks.sh hexscrew
source "$(dirname "$0")/setup.sh"
task=$1 impls=(jax)
python3 -c "import warp" 2>/dev/null && impls+=(warp)  # both where warp-lang is carried
for split in train test-small test-large; do
  python3 -m experiments.probes.scripted --task "$task" --split "$split" --starts "${STARTS:-32}" \
    --impls "${impls[@]}" --out "$OUT/scripted_${task}_${split}.json" 2>&1 \
    | grep -v "import .*warp"
done
python3 -m experiments.speed.bench --tasks "$task" --no-train --no-peer --batches 1024 4096 16384 \
  --out "$OUT/bench" 2>&1 | grep -v "import .*warp"
