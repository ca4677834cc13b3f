#!/usr/bin/env bash
# Here, before a device call (not on the GPU machine): builds .whl, the wheels a call
# carries, with ../shared/tools/offline-wheelhouse.sh, and keeps only what the project
# imports there (MuJoCo, MJX, Brax, trimesh, jaxopt, ml-collections, tensorboardX) at one
# MuJoCo version (MUJOCO, 4.1.0 by default: every GPU record's so far). The viewer's
# wheels (mujoco-studio, its wasm, PyOpenGL, glfw, websockets) are never
# imported by a run, nor is MJX's test_data (its tests' meshes, 6.5 of its wheel's 7.4 MB),
# so the MJX wheel is repacked without it: 21 MB together, they would leave a resume
# checkpoint (13 MB for 8 seeds) no room under a call's 64 MiB. Prints what a call would
# carry: the tracked and untracked files git does not ignore, and .whl.
# Usage, from the project root: bash experiments/device/wheels.sh
set -euo pipefail
version=${MUJOCO:-4.1.0}
rm -rf .whl
bash ../shared/tools/offline-wheelhouse.sh .whl "mujoco==$version" "mujoco-core==$version" \
  "mujoco-studio==$version" "mujoco-studio-wasm==$version" "mujoco-mjx==$version" > /dev/null
keep=("brax-" "jaxopt-" "ml_collections-" "tensorboardx-" "trimesh-" "mujoco-$version-"
      "mujoco_core-$version-" "mujoco_mjx-$version-")
for wheel in .whl/*.whl; do
  name=$(basename "$wheel")
  kept=0
  for prefix in "${keep[@]}"; do [[ $name == "$prefix"* ]] && kept=1; done
  [ $kept = 1 ] || rm "$wheel"
done
[ "$(ls .whl | wc -l)" = "${#keep[@]}" ] || { echo "expected ${#keep[@]} wheels:"; ls .whl; exit 1; }
python3 - .whl/mujoco_mjx-"$version"-*.whl <<'PYTHON'
import os, sys, zipfile
wheel = sys.argv[1]  # rewritten without mujoco/mjx/test_data/ and RECORD's lines for it
with zipfile.ZipFile(wheel) as source, zipfile.ZipFile(wheel + ".new", "w",
                                                      zipfile.ZIP_DEFLATED) as out:
    for info in source.infolist():
        if "/test_data/" not in info.filename:
            data = source.read(info)
            if info.filename.endswith(".dist-info/RECORD"):
                data = b"".join(line for line in data.splitlines(keepends=True)
                                if b"/test_data/" not in line)
            out.writestr(info, data)
os.replace(wheel + ".new", wheel)
PYTHON
python3 - <<'PYTHON'
import os, subprocess
listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                        capture_output=True, check=True).stdout.split(b"\0")
tree = sum(os.path.getsize(path) for path in listed if path and os.path.isfile(path))
wheels = sum(entry.stat().st_size for entry in os.scandir(".whl"))
print(f"a call carries {(tree + wheels) / 2**20:.1f} MiB of 64: tree {tree / 2**20:.1f}, "
      f".whl {wheels / 2**20:.1f}")
PYTHON
