"""The process setup of `tasks.runtime`: XLA's CPU flag decided by what jaxlib accepts."""

import os
import subprocess
import sys

import pytest

from tasks import runtime

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first


def test_cpu_flag_added_only_for_a_cpu_backend_that_accepts_it():
    asked = []

    def probe(answer):
        return lambda flag: asked.append(flag) or answer

    assert runtime.cpu_xla_flags("", probe("cpu")) == runtime.CPU_FUSION_FLAG
    assert runtime.cpu_xla_flags("--a=1", probe("cpu")) == f"--a=1 {runtime.CPU_FUSION_FLAG}"
    assert runtime.cpu_xla_flags("--a=1", probe(None)) == "--a=1"  # jaxlib rejects it
    assert runtime.cpu_xla_flags("--a=1", probe("gpu")) == "--a=1"  # not a CPU run
    assert asked == [runtime.CPU_FUSION_FLAG] * 4
    mine = "--xla_cpu_use_fusion_emitters=true"
    assert runtime.cpu_xla_flags(mine, probe("cpu")) == mine  # the user's own choice stands
    assert len(asked) == 4


def test_probe_tells_a_rejected_flag_from_an_accepted_one():
    assert runtime.probe_xla_flag("--xla_objctrl_no_such_flag=true") is None
    assert runtime.probe_xla_flag("--xla_force_host_platform_device_count=1") == "cpu"


def test_probe_answer_is_cached_per_jaxlib_and_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("OBJCTRL_CACHE_DIR", str(tmp_path))
    calls = []

    def probe(flag):
        calls.append(flag)
        return "cpu"

    assert runtime.cached_probe("--x", probe) == "cpu"
    assert runtime.cached_probe("--x", probe) == "cpu"
    assert runtime.cached_probe("--y", probe) == "cpu"
    assert calls == ["--x", "--y"]
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")  # another set of visible devices: asked again
    runtime.cached_probe("--x", probe)
    assert calls == ["--x", "--y", "--x"]


def test_importing_tasks_changes_nothing_in_the_process():
    """Every task module imported: no XLA flag, stdout not replaced, and nothing printed
    beyond what importing MJX alone prints (its note where warp-lang is absent)."""
    environment = {key: value for key, value in os.environ.items() if key != "XLA_FLAGS"}

    def output(script):
        return subprocess.run([sys.executable, "-c", script], env=environment,
                              capture_output=True, text=True, check=True).stdout

    ours = output("import os, sys; stdout = sys.stdout; import tasks; tasks.names(); "
                  "print(os.environ.get('XLA_FLAGS'), sys.stdout is stdout)")
    mjx_alone = output("from mujoco import mjx")
    assert ours == mjx_alone + "None True\n"
