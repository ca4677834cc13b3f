#!/usr/bin/env bash
# On an offline GPU machine: `make sweep` for TASK and the comma-separated METHODS (GPU
# preset, 8 seeds), resuming from the records already committed under
# experiments/results/TASK/gpu/, for at most SWEEP_S seconds (default 480, so that a call
# of the device tool's 600 s ends here, not cut off). Then it packs every record of TASK
# and each new run's results.json + seed-0 checkpoint into $OUT/sweep_TASK.tar.gz (the
# methods finished before the limit; the next call resumes at the first unfinished one),
# and, for each method trained here, draws the selection picture of its seed 0 on the
# first train configuration into $OUT/pictures. A method that checkpoints
# (--checkpoint-every N among the extra arguments) and did not finish packs its last checkpoint (runs/sweep/TASK/gpu/
# METHOD/resume): carry runs/sweep/TASK/gpu in the next call and it goes on there. The log
# goes to $OUT/sweep_TASK.log as it is written. Warp's kernel cache comes back as
# $OUT/warp_kernels.tar.xz (setup.sh).
# VARIANT=NAME sweeps experiments.tables.sweep's variant NAME instead: records and checkpoints
# under gpu_NAME in place of gpu.
# Usage: OBJCTRL_REVISION=<commit> [SWEEP_S=480] [PICTURES=0] [VARIANT=t80]
#   bash experiments/device/sweep.sh blockfit 1-ctrlr,3-priority [--jobs 2]
#   (further arguments go to experiments.tables.sweep)
source "$(dirname "$0")/setup.sh"
set +e +o pipefail  # a sweep stopped at its limit still packs what it finished
task=$1 methods=$2 group=gpu${VARIANT:+_$VARIANT}
timeout "${SWEEP_S:-480}" python3 -m experiments.tables.sweep --task "$task" --methods "$methods" \
  --preset gpu ${VARIANT:+--variant "$VARIANT"} "${@:3}" 2>&1 | grep --line-buffered -v "import .*warp" \
  | tee "$OUT/sweep_${task}.log"
pack=(experiments/results/"$task"/"$group") trained=()
[ -d "${pack[0]}" ] || pack=()  # nothing finished yet
for method in ${methods//,/ }; do
  run=runs/sweep/$task/$group/$method
  [ -d "$run/resume" ] && pack+=("$run/resume")  # unfinished: its last checkpoint
  [ -f "$run/results.json" ] && [ -d "$run/checkpoints/seed_0" ] || continue
  pack+=("$run/results.json" "$run/checkpoints/seed_0") trained+=("$run")
done
[ ${#pack[@]} -eq 0 ] || tar -czf "$OUT/sweep_${task}.tar.gz" "${pack[@]}"
if [ -d "$HOME/.cache/warp" ]; then  # for setup.sh on the next machine
  tar -cJf "$OUT/warp_kernels.tar.xz" -C "$HOME/.cache" warp
fi
[ "${PICTURES:-1}" = 1 ] || trained=()  # PICTURES=0: no selection pictures (saves time)
for run in "${trained[@]}"; do
  python3 -m experiments.pictures.rollout --task "$task" --run "$run" --no-frames --out "$OUT/pictures" \
    2>&1 | grep -v "import .*warp"
done
ls -la "$OUT" "$OUT/pictures"
