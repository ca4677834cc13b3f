#!/usr/bin/env bash
# On a machine of 2 or more GPUs (issue: several GPUs): the same 8-seed Block Fit
# 3-Exp-Single run (GPU preset, the sweep's config) on one GPU and on two, each record and
# log copied to $OUT, then the speed-up (train seconds on one / on two) to $OUT/speedup.json.
# Usage: OBJCTRL_REVISION=<commit> bash experiments/device/multi_gpu_speedup.sh
source "$(dirname "$0")/setup.sh"
for gpus in 0 0,1; do
  name=blockfit_exp-single_gpus_${gpus/,/-}
  CUDA_VISIBLE_DEVICES=$gpus python3 -m train --task blockfit --method exp-single --seeds 8 \
    --preset gpu --out "/tmp/runs/$name" 2>&1 | grep --line-buffered -v "import .*warp" \
    | tee "$OUT/$name.log"
  cp "/tmp/runs/$name/results.json" "$OUT/$name.json"
done
python3 - <<'PY'
import json, os
out = os.environ["OUT"]
one, two = (json.load(open(f"{out}/blockfit_exp-single_gpus_{n}.json")) for n in ("0", "0-1"))
record = {"device": one["device"], "train_s": {"1": one["train_s"], "2": two["train_s"]},
          "env_steps_per_s": {"1": one["env_steps_per_s"], "2": two["env_steps_per_s"]},
          "speedup": one["train_s"] / two["train_s"], "num_devices": [one["num_devices"], two["num_devices"]]}
json.dump(record, open(f"{out}/speedup.json", "w"), indent=1)
print(record)
PY
