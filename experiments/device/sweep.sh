#!/usr/bin/env bash
# On an offline GPU machine: `make sweep` for TASK and the comma-separated METHODS (GPU
# preset, 8 seeds), resuming from the records already committed under
# experiments/results/TASK/gpu/; then, for each method trained here, the selection picture
# of its seed 0 on the first train configuration. Packs every record of TASK, the
# pictures and each new run's results.json + seed-0 checkpoint into $OUT/sweep_TASK.tar.gz;
# the log goes to $OUT/sweep_TASK.log as it is written, so a call cut off keeps it. Warp's
# kernel cache comes back as $OUT/warp_kernels.tar.xz (setup.sh).
# Usage: OBJCTRL_REVISION=<commit> bash experiments/device/sweep.sh blockfit 1-ctrlr,3-priority
source "$(dirname "$0")/setup.sh"
task=$1 methods=$2
python3 -m experiments.sweep --task "$task" --methods "$methods" --preset gpu "${@:3}" 2>&1 \
  | grep --line-buffered -v "import .*warp" | tee "$OUT/sweep_${task}.log"
pack=(experiments/results/"$task"/gpu)  # paths in this tree; then the pictures in /tmp
for method in ${methods//,/ }; do
  run=runs/sweep/$task/gpu/$method
  [ -d "$run/checkpoints/seed_0" ] || continue
  python3 -m experiments.rollout --task "$task" --run "$run" --no-frames --out /tmp/pictures \
    2>&1 | grep -v "import .*warp"
  pack+=("$run/results.json" "$run/checkpoints/seed_0")
done
if [ -d /tmp/pictures ]; then pack+=(-C /tmp pictures); fi
tar -czf "$OUT/sweep_${task}.tar.gz" "${pack[@]}"
if [ -d "$HOME/.cache/warp" ]; then  # for setup.sh on the next machine
  tar -cJf "$OUT/warp_kernels.tar.xz" -C "$HOME/.cache" warp
fi
ls -la "$OUT"
