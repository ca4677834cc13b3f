"""objctrl: object-centric controllers composed by nullspace projection (Sharma, Liang et
al., CoRL 2020), as pure JAX functions that `jit`, `vmap` and `grad`."""

from objctrl.compilation_cache import enable_compilation_cache

__all__ = ["enable_compilation_cache"]
