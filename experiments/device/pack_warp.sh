#!/usr/bin/env bash
# Packs warp-lang's wheel (about 150 MB; MJX's Warp implementation, tasks/physics.py) for
# the offline GPU machines, whose calls carry 64 MiB each, tree included: the package
# without its CPU compiler (bin/warp-clang.so; GPU kernels compile through NVRTC, inside
# warp.so), examples and tests, as one xz tarball of about 79 MB in parts of 31 MB, the
# first with the tarball's sha256. From the repository root:
#   bash experiments/device/pack_warp.sh warp_lang-1.18.0-py3-none-manylinux_2_28_x86_64.whl
# then carry the parts in consecutive calls to the warm machine as README.md says, each
# running warp_parts.sh before its own work (setup.sh keeps the first call's wheels
# installed; the call that completes the parts unpacks warp-lang and can use it at once).
set -euo pipefail
wheel=$(realpath "$1")
work=$(mktemp -d)
(cd "$work" && unzip -q "$wheel" -x 'warp/bin/warp-clang.so' 'warp/examples/*' 'warp/tests/*' \
  && tar -cf - warp warp_lang-*.dist-info | xz -T0 -9 > warp-lang-cuda-only.tar.xz)
rm -rf .part*
../shared/tools/split-for-transfer.sh "$work/warp-lang-cuda-only.tar.xz" 31
sha256sum "$work/warp-lang-cuda-only.tar.xz" | cut -d' ' -f1 > .part1/sha256
rm -rf "$work"
