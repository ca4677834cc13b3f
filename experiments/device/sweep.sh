#!/usr/bin/env bash
# On an offline GPU machine: `make sweep` for TASK and the comma-separated METHODS (GPU
# preset, 8 seeds), resuming from the records already committed under
# experiments/results/TASK/gpu/, then copies every record of TASK and the log to $OUT.
# Usage: OBJCTRL_REVISION=<commit> bash experiments/device/sweep.sh blockfit 1-ctrlr,3-priority
source "$(dirname "$0")/setup.sh"
task=$1 methods=$2
python3 -m experiments.sweep --task "$task" --methods "$methods" --preset gpu "${@:3}" 2>&1 \
  | grep --line-buffered -v "import .*warp" | tee "$OUT/sweep_${task}.log"
cp experiments/results/"$task"/gpu/*.json "$OUT/"
