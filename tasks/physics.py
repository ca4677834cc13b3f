"""Which MJX implementation steps a task's physics: MJX's JAX one or its Warp one.

Every task builds its model and initial data through `put`, so the choice is one switch:
`impl="jax"` runs anywhere; `impl="warp"` (the optional extra, `pip install .[warp]`) runs
MuJoCo Warp's kernels, several times faster on an NVIDIA GPU. Warp allocates contacts and
constraint rows up front: `naconmax` contacts shared by all the worlds (envs) of a batch
and `njmax` rows per world, sized here from the task's contacts per world and the number
of worlds. A world that needs more sets a bit of its overflow mask, which `overflowed`
reads, so a run can refuse to report results computed with contacts dropped. Tasks read
contact forces from `qfrc_constraint`, a public field of both implementations, so both
share one code path.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

IMPLS = ("jax", "warp")
# Capacity bits of MuJoCo Warp's OverflowType (nefc, njmax_nnz, broadphase, narrowphase,
# ccd, nvmax, epa horizon). Its ITERATIONS / LS_ITERATIONS bits only say that the solver
# used every iteration it was given, which fixed small iteration counts do by design.
CAPACITY_OVERFLOW_BITS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 7) | (1 << 8)


def warp_installed() -> bool:
    return importlib.util.find_spec("warp") is not None


def default_impl() -> str:
    """"warp" where an NVIDIA GPU and warp-lang are present, else "jax"."""
    on_nvidia = any(d.platform == "gpu" and "NVIDIA" in d.device_kind.upper()
                    for d in jax.devices())
    return "warp" if on_nvidia and warp_installed() else "jax"


def check_impl_name(impl: str) -> None:
    """A one-line error for an unknown implementation."""
    if impl not in IMPLS:
        raise ValueError(f"impl must be one of {IMPLS}, got {impl!r}")


def check_impl(impl: str) -> None:
    """A one-line error for an unknown implementation or a missing warp-lang."""
    check_impl_name(impl)
    if impl == "warp" and not warp_installed():
        raise ValueError("impl=warp needs warp-lang: pip install '.[warp]'")


def put(mj_model: mujoco.MjModel, impl: str, max_envs: int, contacts_per_world: int
        ) -> tuple[mjx.Model, mjx.Data]:
    """The device model and an initial data of `mj_model` under `impl`; for Warp, room for
    `contacts_per_world` contacts in each of `max_envs` worlds (envs stepped together) and
    their pyramidal friction rows (4 per contact of condim 3) plus one row per dof."""
    check_impl(impl)
    model = mjx.put_model(mj_model, impl=impl)
    if impl == "jax":
        return model, mjx.make_data(model)
    # Warp prints a line per world for every overflow bit it warns of: keep the capacity
    # ones (a bug to fix), not the solver's iteration limits (expected at fixed counts).
    model = model.replace(opt=model.opt.replace(
        _impl=model.opt._impl.replace(warn_overflow=CAPACITY_OVERFLOW_BITS)))
    data = mjx.make_data(mj_model, impl="warp", naconmax=max_envs * contacts_per_world,
                         njmax=4 * contacts_per_world + mj_model.nv)
    return model, data


def overflowed(data: mjx.Data, impl: str) -> jax.Array:
    """1.0 where a Warp world ran out of contact or constraint capacity since its data was
    made (the mask is sticky until reset), else 0.0; always 0.0 under JAX, which allocates
    every possible contact statically."""
    if impl == "jax":
        return jnp.float32(0.0)
    return ((data._impl.overflow & CAPACITY_OVERFLOW_BITS) != 0).astype(jnp.float32)


IMPL_FIELD = "_impl."  # config_fields' prefix for a field of the implementation's own arrays


def field_key(model: mjx.Model, name: str) -> str | None:
    """Where MJX `model` holds MuJoCo's model field `name`: the name of one of its own
    fields, `IMPL_FIELD` + the name of one of its implementation's arrays (MuJoCo Warp
    keeps `dof_length` there), or None (not held, or held as a static numpy array that no
    program can change per env: Warp's `bvh_aabb`, read by SDF collisions alone)."""
    if name in {f.name for f in dataclasses.fields(model)}:
        return name
    impl = getattr(model, "_impl", None)
    if (impl is not None and name in {f.name for f in dataclasses.fields(impl)}
            and isinstance(getattr(impl, name), jax.Array)):
        return IMPL_FIELD + name
    return None


def config_fields(mj_models, model: mjx.Model) -> dict[str, jax.Array]:
    """The arrays of MJX `model` that differ between MuJoCo models of one scene's
    configurations (a key's size, say, and the bounding volumes and dof lengths that follow
    from it), stacked with the configuration as their first axis and keyed as `field_key`
    names them: `with_config` gives each configuration's MJX model in one program. Arrays
    MJX does not hold (MuJoCo's own bounding-volume hierarchy, say) are left out."""
    first = mj_models[0]
    fields = {}
    for name in dir(first):
        value = getattr(first, name)
        if name.startswith("_") or not isinstance(value, np.ndarray):
            continue
        key = field_key(model, name)
        if key is None:
            continue
        values = [np.asarray(getattr(m, name)) for m in mj_models]
        if any(v.shape != value.shape for v in values):
            raise ValueError(f"model field {name} changes shape between configurations")
        if any(not np.array_equal(v, value) for v in values[1:]):
            # stacked in the MJX model's own layout: Warp's geom_aabb is (ngeom, 2, 3) where
            # MuJoCo's is (ngeom, 6), both (centre, half-size)
            held = getattr(model._impl if key != name else model, name)
            fields[key] = jnp.asarray(np.stack(values).reshape(len(values), *held.shape),
                                      held.dtype)
    return fields


def with_config(model: mjx.Model, fields: dict[str, jax.Array], config_id: jax.Array
                ) -> mjx.Model:
    """`model` with each of `fields` (`config_fields`) at configuration `config_id`, the
    implementation's own arrays among them."""
    own = {k: v[config_id] for k, v in fields.items() if not k.startswith(IMPL_FIELD)}
    impl = {k.removeprefix(IMPL_FIELD): v[config_id] for k, v in fields.items()
            if k.startswith(IMPL_FIELD)}
    if impl:
        own["_impl"] = model._impl.replace(**impl)
    return model.replace(**own)
