#!/usr/bin/env bash
# The warp-lang wheel (about 150 MB, MJX's Warp implementation: tasks/physics.py) is over
# one call's transfer limit (64 MiB with the tree). Split it here with
#   ../shared/tools/split-for-transfer.sh warp_lang-1.18.0-py3-none-manylinux_2_28_x86_64.whl 31
# (five parts), then carry [".whl", ".part1"], [".part2", ".part3"], [".part4", ".part5"] in
# consecutive calls to the warm machine, each running this script first and then real work
# (setup.sh keeps the first call's wheels installed for the later ones): it keeps every
# carried piece in /tmp/warp_parts and, once the joined pieces match WARP_SHA256, leaves the
# wheel in /tmp/warp, which setup.sh installs.
set -euo pipefail
WARP_WHEEL=warp_lang-1.18.0-py3-none-manylinux_2_28_x86_64.whl
WARP_SHA256=090962bfae7dd22ade0d8e0258f41635e0e58980f15bcc9e7a7d312819dfe440
mkdir -p /tmp/warp_parts /tmp/warp
for part in .part*/piece; do
  [ -f "$part" ] && cp "$part" "/tmp/warp_parts/$(dirname "$part" | tr -d .)"
done
ls -la /tmp/warp_parts
cat $(ls /tmp/warp_parts/* | sort -V) > "/tmp/warp/$WARP_WHEEL.partial"
if [ "$(sha256sum "/tmp/warp/$WARP_WHEEL.partial" | cut -d' ' -f1)" = "$WARP_SHA256" ]; then
  mv "/tmp/warp/$WARP_WHEEL.partial" "/tmp/warp/$WARP_WHEEL"
  echo "warp-lang joined: /tmp/warp/$WARP_WHEEL"
else
  rm "/tmp/warp/$WARP_WHEEL.partial"
  echo "warp-lang not complete yet"
fi
