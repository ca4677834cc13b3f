"""Process-wide settings that an entry point makes before JAX starts a backend.

`prepare_process()` is called once by every command-line entry (and the tests' conftest);
importing `tasks` changes nothing in the process. It turns XLA's CPU fusion emitters off
where the run is on the CPU and the installed jaxlib accepts the switch: with them, MJX's
kinematics of a kinematic tree cost grows with every level of its depth (a 7-link chain
stepped in 6.6 ms with them, 0.08 ms without). GPU programs do not read the switch, and a
jaxlib that does not know it aborts the process on an unknown XLA flag, so the answer
comes from a probe process, cached per jaxlib version and machine.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import io
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Callable

CPU_FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"

# Starts JAX's default backend under the XLA_FLAGS it is given and prints its platform; a
# jaxlib that rejects a flag aborts here instead.
_PROBE = "import jax; print(jax.default_backend())"


def probe_xla_flag(flag: str) -> str | None:
    """The platform of JAX's default backend in a fresh process started with `flag` added to
    XLA_FLAGS, or None where that process fails (the installed jaxlib rejects the flag)."""
    environment = dict(os.environ, XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} {flag}".strip())
    result = subprocess.run([sys.executable, "-c", _PROBE], env=environment, capture_output=True,
                            text=True, timeout=300)
    lines = result.stdout.split()
    return lines[-1] if result.returncode == 0 and lines else None


def _probe_cache_path() -> Path:
    """One small JSON file of probe answers beside the compilation cache."""
    root = Path(os.environ.get("OBJCTRL_CACHE_DIR", Path.home() / ".cache" / "objctrl" / "jax"))
    return root.expanduser() / "xla_flag_probes.json"


def _probe_key(flag: str) -> str:
    """What the probe's answer depends on: the flag, jaxlib, the machine and the devices
    JAX is allowed to see."""
    try:
        jaxlib = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        jaxlib = "none"
    seen = [os.environ.get(name, "") for name in ("JAX_PLATFORMS", "CUDA_VISIBLE_DEVICES")]
    return "|".join([flag, jaxlib, platform.node(), *seen])


def cached_probe(flag: str, probe: Callable[[str], str | None] = probe_xla_flag) -> str | None:
    """`probe(flag)`, remembered on disk for this jaxlib and machine."""
    path, key = _probe_cache_path(), _probe_key(flag)
    try:
        answers = json.loads(path.read_text())
    except (OSError, ValueError):
        answers = {}
    if key not in answers:
        answers[key] = probe(flag)
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(answers, indent=1))
    return answers[key]


def cpu_xla_flags(flags: str, probe: Callable[[str], str | None] = cached_probe) -> str:
    """`flags` (an XLA_FLAGS value) with the CPU fusion emitters turned off where the run's
    backend is the CPU and jaxlib accepts the switch; unchanged where it already sets it."""
    if "xla_cpu_use_fusion_emitters" in flags:
        return flags
    if probe(CPU_FUSION_FLAG) != "cpu":  # rejected, or a GPU run that does not read it
        return flags
    return f"{flags} {CPU_FUSION_FLAG}".strip()


def prepare_process() -> None:
    """Set XLA_FLAGS for this process (`cpu_xla_flags`) and import MJX, quietly where
    warp-lang is absent (MJX then prints "Failed to import warp" on import). Call it before
    JAX computes anything."""
    os.environ["XLA_FLAGS"] = cpu_xla_flags(os.environ.get("XLA_FLAGS", ""))
    if not os.environ["XLA_FLAGS"]:
        del os.environ["XLA_FLAGS"]
    quiet = importlib.util.find_spec("warp") is None
    with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
        from mujoco import mjx  # noqa: F401
