"""JAX's persistent compilation cache, shared by the tests and every command-line entry."""

from __future__ import annotations

import os
from pathlib import Path


def enable_compilation_cache() -> Path:
    """Cache compiled XLA programs on disk so a second run compiles nothing it compiled
    before. The directory is $OBJCTRL_CACHE_DIR, else ~/.cache/objctrl/jax."""
    import jax

    path = Path(os.environ.get("OBJCTRL_CACHE_DIR",
                               Path.home() / ".cache" / "objctrl" / "jax")).expanduser()
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
