#!/usr/bin/env bash
# On an offline GPU machine: several tuning runs at once on the one GPU, each argument
# "NAME TASK METHOD SEEDS [--set key=value ...]", e.g.
#   bash experiments/device/parallel_runs.sh "a blockpush exp-multi 4 --set num_envs=256" ...
# They compile in parallel on the host's cores and share the GPU (each an equal part of
# experiments.tables.sweep.JAX_MEMORY_SHARE of its memory, the rest left to Warp). Copies
# each run's results.json (with "shared_gpu_with": the number of other runs, since its
# speed is a shared GPU's) and log to $OUT as NAME.json / NAME.log.
source "$(dirname "$0")/setup.sh"
count=$#
export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "from experiments.tables.sweep import JAX_MEMORY_SHARE as s; print(round(s / $count, 3))")
for spec in "$@"; do
  read -r name task method seeds sets <<<"$spec"
  python3 -m train --task "$task" --method "$method" --seeds "$seeds" --preset gpu \
    --out "/tmp/runs/$name" $sets >"$OUT/$name.log" 2>&1 &
done
wait
for spec in "$@"; do
  read -r name _ <<<"$spec"
  grep -v "import .*warp" "$OUT/$name.log" | tail -6
  if ! python3 - "$name" "$count" <<'PY'; then echo "$name: no results (see $name.log)"; fi
import json, os, sys
name, count = sys.argv[1], int(sys.argv[2])
record = json.load(open(f"/tmp/runs/{name}/results.json"))
record["shared_gpu_with"] = count - 1
json.dump(record, open(f"{os.environ['OUT']}/{name}.json", "w"), indent=1)
PY
done
