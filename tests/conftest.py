"""Test setup: the persistent compilation cache, so a re-run compiles nothing twice."""

from train.compilation_cache import enable_compilation_cache

enable_compilation_cache()
