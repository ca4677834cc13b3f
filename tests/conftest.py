"""Test setup: the persistent compilation cache, so a re-run compiles nothing twice."""

import objctrl

objctrl.enable_compilation_cache()
