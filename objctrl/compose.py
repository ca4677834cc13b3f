"""Priority composition of controllers by nullspace projection (paper section 3.2, A.2-A.3).

`compose(bank, order, ee, carry)` is the one function every task and action space uses:
it gathers the selected rows in priority order and returns the 6D delta target
(translation, then axis-angle rotation, world frame) that task-space impedance executes.

Translation (eqs. 1-4 with A.2-A.3): for slot i,
    Delta_x^i = N([u^0..u^{i-1}]) (clip(K delta^i, D) + K_I integral^i),
where delta^i is delta_x (position) or delta_f (force) and only position and force rows
contribute axes to the nullspaces. Each controller's own error is capped before it is
projected, as in the original implementation (shared/reference/original_setup.md); the
force integral term is bounded by its own clip instead.
Rotation (eqs. 5-7): only the two highest-priority rotation rows act. With a0 = R_c u^0,
    Delta_R^0 = clip(K delta_R(r_d^0, u^0, R_c), D),
    Delta_R^1 = clip(K delta_R(N([a0]) r_d^1, N([a0]) R_c u^1), D),
and the result applies Delta_R^1 first, then Delta_R^0. Delta_R^1 turns about a0 itself,
so the higher-priority axis ends exactly where Delta_R^0 alone would take it.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from objctrl import geometry
from objctrl.controllers import FORCE, NULL, POSITION, ROTATION, ControllerBank, \
    EndEffectorState, rotation_error, translation_error

NUM_SLOTS = 3  # N_c of the paper: at most 3 translation and 2 rotation controllers
MAX_ROTATION_SLOTS = 2
INTEGRAL_LIMIT = 1000.0  # clip of the accumulated force error (original implementation)


@flax.struct.dataclass
class CompositionCarry:
    """State carried between control steps: the force integral of each priority slot.

    A slot's integral belongs to the controller that filled it; it restarts from zero when
    a different controller takes the slot (appendix A.2).
    """

    force_integral: jnp.ndarray  # (num_slots, 3)
    slot_controller: jnp.ndarray  # (num_slots,) int32, -1 before the first step


@flax.struct.dataclass
class CompositionInfo:
    """Per-slot terms of the composition, for tests, rewards and visualisation."""

    translation_terms: jnp.ndarray  # (num_slots, 3): Delta_x^i after projection
    rotation_terms: jnp.ndarray  # (2, 3): Delta_R^0 and Delta_R^1
    repeated_selection: jnp.ndarray  # bool: a non-null controller was selected twice


def init_carry(num_slots: int = NUM_SLOTS) -> CompositionCarry:
    """Zero integrals, no controller in any slot."""
    return CompositionCarry(force_integral=jnp.zeros((num_slots, 3), jnp.float32),
                            slot_controller=jnp.full((num_slots,), -1, jnp.int32))


def is_repeated_selection(bank: ControllerBank, order: jnp.ndarray) -> jnp.ndarray:
    """True if a non-null controller occurs more than once in `order` (section 3.1)."""
    same = order[:, None] == order[None, :]
    later = jnp.triu(jnp.ones_like(same), k=1)
    non_null = bank.kind[order] != NULL
    return jnp.any(same & later & non_null[:, None])


def _row(bank: ControllerBank, index: jnp.ndarray) -> ControllerBank:
    return jax.tree.map(lambda field: field[index], bank)


def compose_translation(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState,
                        carry: CompositionCarry, integral_limit: float = INTEGRAL_LIMIT):
    """Eqs. 1-4 with the integral term and caps; returns (Delta_x, terms, new carry)."""
    basis = jnp.zeros((order.shape[0], 3), jnp.float32)  # orthonormal higher-priority axes
    terms, integrals = [], []
    for slot in range(order.shape[0]):
        row = _row(bank, order[slot])
        is_force = row.kind == FORCE
        error = translation_error(row, ee)
        kept = carry.slot_controller[slot] == order[slot]
        integral = jnp.where(is_force & kept, carry.force_integral[slot], 0.0)
        integral = jnp.where(is_force, jnp.clip(integral + error, -integral_limit,
                                                integral_limit), 0.0)
        raw = geometry.clip_norm(row.gain * error, row.cap) + row.integral_gain * integral
        terms.append(raw - basis.T @ (basis @ raw))  # N([u^0..u^{i-1}]) raw
        is_translation = (row.kind == POSITION) | is_force
        basis = basis.at[slot].set(geometry.next_basis_vector(basis, row.axis, is_translation))
        integrals.append(integral)
    terms = jnp.stack(terms)
    new_carry = CompositionCarry(force_integral=jnp.stack(integrals),
                                 slot_controller=order.astype(jnp.int32))
    return terms.sum(0), terms, new_carry


def compose_rotation(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState):
    """Eqs. 5-7 over the two highest-priority rotation rows; returns (Delta_R, terms)."""
    first = jnp.zeros(3, jnp.float32)
    second = jnp.zeros(3, jnp.float32)
    first_axis = jnp.zeros(3, jnp.float32)  # a0 = R_c u^0 of the first rotation row
    have_first = jnp.bool_(False)
    have_second = jnp.bool_(False)
    for slot in range(order.shape[0]):
        row = _row(bank, order[slot])
        is_rotation = row.kind == ROTATION
        as_first = is_rotation & ~have_first
        as_second = is_rotation & have_first & ~have_second
        alone = geometry.clip_norm(row.gain * rotation_error(row.target, row.axis, ee.rotation),
                                   row.cap)
        nullspace = jnp.eye(3) - jnp.outer(first_axis, first_axis)
        projected = geometry.rotation_between(nullspace @ (ee.rotation @ row.axis),
                                              nullspace @ row.target)
        projected = geometry.clip_norm(row.gain * projected, row.cap)
        first = jnp.where(as_first, alone, first)
        first_axis = jnp.where(as_first, ee.rotation @ row.axis, first_axis)
        second = jnp.where(as_second, projected, second)
        have_first = have_first | as_first
        have_second = have_second | as_second
    return geometry.compose_axis_angles(first=second, then=first), jnp.stack([first, second])


def compose(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState,
            carry: CompositionCarry, integral_limit: float = INTEGRAL_LIMIT):
    """The composed 6D delta target (Delta_x, Delta_R) of the controllers `order`.

    `order` holds N_c bank indices, highest priority first; null controllers may repeat.
    Returns (delta (6,), new carry, CompositionInfo).
    """
    order = jnp.asarray(order, jnp.int32)
    delta_x, translation_terms, carry = compose_translation(bank, order, ee, carry,
                                                            integral_limit)
    delta_r, rotation_terms = compose_rotation(bank, order, ee)
    info = CompositionInfo(translation_terms=translation_terms, rotation_terms=rotation_terms,
                           repeated_selection=is_repeated_selection(bank, order))
    return jnp.concatenate([delta_x, delta_r]), carry, info
