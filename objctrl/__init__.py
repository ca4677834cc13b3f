"""objctrl: object-centric controllers composed by nullspace projection (Sharma, Liang et
al., CoRL 2020), as pure JAX functions that `jit`, `vmap` and `grad`."""
