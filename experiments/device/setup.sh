# Sourced on an offline GPU machine (the device tool, with `carry: [".whl"]`): installs the
# carried wheels of ../shared/tools/offline-wheelhouse.sh into /tmp/site and points Python
# at them and at this tree, with warp-lang once warp_parts.sh has joined it in /tmp/warp.
# /tmp/site outlives a call while the machine stays warm: a later call need not carry .whl
# again (so it can carry warp-lang's parts instead) and installs warp-lang only once.
# OBJCTRL_REVISION names the code where .git does not travel. It sets -euo pipefail in
# the shell that sources it: a failing command, a `timeout` that fires included, ends the
# call there (`set +e +o pipefail` after sourcing to go on past one).
set -euo pipefail
shopt -s nullglob
wheels=(.whl/*.whl /tmp/warp/*.whl)  # what this call carried, and warp-lang once joined
shopt -u nullglob
if [ ${#wheels[@]} -gt 0 ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site "${wheels[@]}"
  mkdir -p /tmp/warp/installed && mv /tmp/warp/*.whl /tmp/warp/installed/ 2>/dev/null || true
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 OBJCTRL_CACHE_DIR=/tmp/jaxcache
export OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
