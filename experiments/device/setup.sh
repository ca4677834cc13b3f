# Sourced on an offline GPU machine (the device tool, with `carry: [".whl"]`): installs the
# carried wheels of ../shared/tools/offline-wheelhouse.sh into /tmp/site and points Python
# at them and at this tree, with warp-lang once warp_parts.sh has joined it in /tmp/warp.
# /tmp/site outlives a call while the machine stays warm: a later call need not carry .whl
# again (so it can carry a part of warp-lang instead), and warp-lang is unpacked once.
# OBJCTRL_REVISION names the code where .git does not travel. It sets -euo pipefail in
# the shell that sources it: a failing command, a `timeout` that fires included, ends the
# call there (`set +e +o pipefail` after sourcing to go on past one).
set -euo pipefail
shopt -s nullglob
wheels=(.whl/*.whl)  # what this call carried; a warm machine keeps an earlier call's
shopt -u nullglob
if [ ${#wheels[@]} -gt 0 ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site "${wheels[@]}"
fi
# Warp's kernel cache from an earlier machine (`sweep.sh` returns it as
# $OUT/warp_kernels.tar.xz; keep it in .warp_kernels/ and carry that with the second part):
# its CUDA kernels load instead of compiling again (95 s of a first Block Push call).
if [ -f .warp_kernels/warp_kernels.tar.xz ] && [ ! -d "$HOME/.cache/warp" ]; then
  mkdir -p "$HOME/.cache" && tar -xJf .warp_kernels/warp_kernels.tar.xz -C "$HOME/.cache"
fi
if [ -f /tmp/warp/warp-lang-cuda-only.tar.xz ]; then  # joined by warp_parts.sh
  mkdir -p /tmp/site && tar -xJf /tmp/warp/warp-lang-cuda-only.tar.xz -C /tmp/site
  mv /tmp/warp/warp-lang-cuda-only.tar.xz /tmp/warp/installed.tar.xz
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 OBJCTRL_CACHE_DIR=/tmp/jaxcache
# what earlier calls to this warm machine returned, laid into the next call's tree
export OBJCTRL_EARLIER_RETURNS=/tmp/returned
export OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
