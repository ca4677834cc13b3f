"""Object-centric controllers as data (paper section 3.1 and appendix A.1).

A `ControllerBank` is a pytree of arrays with a leading axis of N controllers; a task
rebuilds it every control step from the scene's state, so state-dependent axes (error
direction, curl, "no movement") are ordinary array math here. Kinds are integers and are
dispatched with `jnp.where`, never with Python branching, so banks `vmap` over envs.

Conventions (z is up, world frame): for position and force controllers `axis` is the world
axis u; for rotation controllers `axis` is the end-effector-frame axis selector u and
`target` the world target axis r_d. A force target is a vector f_d (magnitude times
direction). Every controller has a gain (K_x, K_f or K_R), a cap (D_x, D_f or D_R, the
latter in radians) and an integral gain (K_I, used by force controllers only).
"""

from __future__ import annotations

from typing import Sequence

import flax.struct
import jax
import jax.numpy as jnp

from objctrl import geometry

NULL, POSITION, FORCE, ROTATION = 0, 1, 2, 3
KIND_NAMES = ("null", "position", "force", "rotation")


@flax.struct.dataclass
class ControllerBank:
    """N controllers, one row each (appendix A.1). All fields have leading shape (N,)."""

    kind: jnp.ndarray  # int32 (N,): NULL, POSITION, FORCE or ROTATION
    target: jnp.ndarray  # (N, 3): x_d, f_d or r_d
    axis: jnp.ndarray  # (N, 3): u (world for position/force, end-effector frame for rotation)
    gain: jnp.ndarray  # (N,): K_x, K_f or K_R
    cap: jnp.ndarray  # (N,): D_x (m), D_f (m) or D_R (rad)
    integral_gain: jnp.ndarray  # (N,): K_I of a force controller, 0 otherwise


@flax.struct.dataclass
class EndEffectorState:
    """x_c, R_c and f_c of section 3.1, in the world frame."""

    position: jnp.ndarray  # (3,)
    rotation: jnp.ndarray  # (3, 3)
    force: jnp.ndarray  # (3,) contact force on the end-effector
    # (3, 3) projector onto the world axes the robot can turn the end-effector about:
    # None for every axis (a 6-DoF arm), e_z e_z^T for the planar block.
    turnable: jnp.ndarray | None = None


def _bank(kind: int, target, axis, gain, cap, integral_gain=0.0) -> ControllerBank:
    """A bank of controllers of one kind; `target` and `axis` are (..., 3) arrays."""
    target = jnp.atleast_2d(jnp.asarray(target, jnp.float32))
    axis = jnp.broadcast_to(jnp.atleast_2d(jnp.asarray(axis, jnp.float32)), target.shape)
    n = target.shape[0]
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, jnp.float32), (n,))
    return ControllerBank(kind=jnp.full((n,), kind, jnp.int32), target=target, axis=axis,
                          gain=full(gain), cap=full(cap), integral_gain=full(integral_gain))


def position_along_axis(target, axis, gain, cap) -> ControllerBank:
    """Position attractor to x_d along a fixed axis u, e.g. a wall normal (appendix A.1)."""
    return _bank(POSITION, target, geometry.safe_normalize(jnp.asarray(axis, jnp.float32)),
                 gain, cap)


def position_along_error(target, ee_position, gain, cap) -> ControllerBank:
    """Position attractor along the error direction u = (x_d - x_c) / |x_d - x_c|."""
    target = jnp.atleast_2d(jnp.asarray(target, jnp.float32))
    return _bank(POSITION, target, geometry.safe_normalize(target - ee_position), gain, cap)


def no_movement_along_axis(axis, ee_position, gain, cap) -> ControllerBank:
    """x_d = x_c along u: zero error, useful only for its nullspace (appendix A.1, screw)."""
    axis = jnp.atleast_2d(jnp.asarray(axis, jnp.float32))
    target = jnp.broadcast_to(ee_position, axis.shape)
    return _bank(POSITION, target, geometry.safe_normalize(axis), gain, cap)


def curl(center, plane_normal, target_direction, ee_position, gain, cap) -> ControllerBank:
    """Position curl: circle about `center` in the plane normal to `plane_normal`.

    With x_e = N(n)(x_c - center): x_d = center + |x_e| target_direction and
    u = (n x x_e) / |n x x_e|. For the block (n = z, target_direction = v') this is the 2D
    form x_d = x_wc + |x_c - x_wc| v', u = R(pi/2)(x_c - x_wc)/|.|; for the door
    (n = -r_z, target_direction = -r_y) it is x_d = x_h - |x_e| r_y, u = x_e/|x_e| x r_z.
    """
    center = jnp.atleast_2d(jnp.asarray(center, jnp.float32))
    n = geometry.safe_normalize(jnp.broadcast_to(jnp.asarray(plane_normal, jnp.float32),
                                                 center.shape))
    offset = ee_position - center
    in_plane = offset - jnp.sum(offset * n, -1, keepdims=True) * n
    radius = geometry.safe_norm(in_plane, keepdims=True)
    target = center + radius * jnp.asarray(target_direction, jnp.float32)
    return _bank(POSITION, target, geometry.safe_normalize(jnp.cross(n, in_plane)), gain, cap)


def force_along_axis(magnitude, axis, gain, cap, integral_gain) -> ControllerBank:
    """Force controller: f_d = magnitude * u along the unit axis u (section 3.1)."""
    axis = geometry.safe_normalize(jnp.atleast_2d(jnp.asarray(axis, jnp.float32)))
    magnitude = jnp.asarray(magnitude, jnp.float32)[..., None]
    return _bank(FORCE, magnitude * axis, axis, gain, cap, integral_gain)


def rotation_align(target_axis, ee_axis, gain, cap) -> ControllerBank:
    """Rotation controller aligning the end-effector axis R_c u with r_d (section 3.1)."""
    return _bank(ROTATION, geometry.safe_normalize(jnp.asarray(target_axis, jnp.float32)),
                 ee_axis, gain, cap)


def null(n: int = 1) -> ControllerBank:
    """n null controllers: zero error for translation and rotation (section 3.1)."""
    return _bank(NULL, jnp.zeros((n, 3)), jnp.zeros((n, 3)), 0.0, 0.0)


def concatenate(banks: Sequence[ControllerBank]) -> ControllerBank:
    """One bank of all controllers of `banks`, in order."""
    return jax.tree.map(lambda *rows: jnp.concatenate(rows, axis=0), *banks)


def position_error(x_d, u, x_c):
    """delta_x(x_d, u, x_c) = P(u)(x_d - x_c) (section 3.1)."""
    return geometry.axis_projector(u) @ (x_d - x_c)


def force_error(f_d, u, f_c):
    """delta_f(f_d, u, f_c) = P(u)(f_d - f_c) (section 3.1)."""
    return geometry.axis_projector(u) @ (f_d - f_c)


def rotation_error(r_d, u, rotation):
    """delta_R(r_d, u, R_c): axis-angle turning R_c u onto r_d (section 3.1)."""
    return geometry.rotation_between(rotation @ u, r_d)


def translation_error(bank_row: ControllerBank, ee: EndEffectorState) -> jnp.ndarray:
    """delta_x for a position row, delta_f for a force row, 0 for any other kind."""
    error = jnp.where(bank_row.kind == FORCE,
                      force_error(bank_row.target, bank_row.axis, ee.force),
                      position_error(bank_row.target, bank_row.axis, ee.position))
    is_translation = (bank_row.kind == POSITION) | (bank_row.kind == FORCE)
    return jnp.where(is_translation, error, 0.0)


def features(bank: ControllerBank, ee: EndEffectorState, force_scale: float) -> jnp.ndarray:
    """Controller features of appendix C.3, one row per controller, (N, 13): one-hot kind
    (null, position, force, rotation), target, axis and current error (delta_x or
    delta_f for translation rows, the axis-angle delta_R for rotation rows).

    A force row's target and error are divided by `force_scale` (N; a task passes its f_d,
    the scale its observation divides forces by), so that every column reaches the network
    at about the unit axes' scale: positions in metres, forces in units of f_d, angles in
    radians."""

    def error(row: ControllerBank) -> jnp.ndarray:
        rotation = rotation_error(row.target, row.axis, ee.rotation)
        return jnp.where(row.kind == ROTATION, rotation, translation_error(row, ee))

    scale = jnp.where(bank.kind == FORCE, 1.0 / force_scale, 1.0)[:, None]
    return jnp.concatenate([jax.nn.one_hot(bank.kind, len(KIND_NAMES)), scale * bank.target,
                            bank.axis, scale * jax.vmap(error)(bank)], axis=-1)
