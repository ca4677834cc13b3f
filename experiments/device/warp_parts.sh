#!/usr/bin/env bash
# On an offline GPU machine, first in each call that carries a part of warp-lang packed by
# pack_warp.sh: keeps every carried part in /tmp/warp_parts and, once the joined parts
# match the sha256 that came with the first, leaves the tarball in /tmp/warp, which
# setup.sh unpacks into /tmp/site.
set -euo pipefail
mkdir -p /tmp/warp_parts /tmp/warp
for part in .part*; do
  [ -f "$part/piece" ] && cp "$part/piece" "/tmp/warp_parts/${part#.}"
  [ -f "$part/sha256" ] && cp "$part/sha256" /tmp/warp_parts/sha256
done
ls -la /tmp/warp_parts
tarball=/tmp/warp/warp-lang-cuda-only.tar.xz
cat $(ls /tmp/warp_parts/part* | sort -V) > "$tarball.partial"
if [ "$(sha256sum "$tarball.partial" | cut -d' ' -f1)" = "$(cat /tmp/warp_parts/sha256)" ]; then
  mv "$tarball.partial" "$tarball"
  echo "warp-lang joined: $tarball"
else
  rm "$tarball.partial"
  echo "warp-lang not complete yet"
fi
