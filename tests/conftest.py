"""Test setup: the process's XLA flags (`tasks.runtime`) and the persistent compilation
cache, so a re-run compiles nothing twice."""

from tasks.runtime import prepare_process

prepare_process()

from train.compilation_cache import enable_compilation_cache  # noqa: E402

enable_compilation_cache()
